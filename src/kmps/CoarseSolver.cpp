#include <kmps/CoarseSolver.hpp>

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

namespace kmps
{

struct CoarseSolver::Impl
{
    Eigen::SparseMatrix<double> E;
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
    std::vector<Eigen::Triplet<double>> triplets;
    mutable Eigen::VectorXd rhs, solution;
};

CoarseSolver::CoarseSolver()
    : _impl( std::make_unique<Impl>() )
{
}
CoarseSolver::~CoarseSolver() = default;
CoarseSolver::CoarseSolver( CoarseSolver&& ) noexcept = default;
CoarseSolver& CoarseSolver::operator=( CoarseSolver&& ) noexcept = default;

bool CoarseSolver::factor( const int k, const std::vector<int>& rows, const std::vector<int>& columns,
                           const std::vector<double>& values )
{
    Impl& m = *_impl;
    m.triplets.clear();
    m.triplets.reserve( values.size() );
    for ( std::size_t e = 0; e < values.size(); ++e )
        m.triplets.emplace_back( rows[e], columns[e], values[e] );
    m.E.resize( k, k );
    m.E.setFromTriplets( m.triplets.begin(), m.triplets.end() );
    m.ldlt.compute( m.E );
    m.rhs.resize( k );
    m.solution.resize( k );
    if ( m.ldlt.info() != Eigen::Success )
        return false;
    for ( int a = 0; a < k; ++a )
        if ( !( m.ldlt.vectorD()( a ) > 0.0 ) )
            return false;
    return true;
}

void CoarseSolver::solve( const double* c, double* e ) const
{
    Impl& m = *_impl;
    m.rhs = Eigen::Map<const Eigen::VectorXd>( c, m.rhs.size() );
    m.solution = m.ldlt.solve( m.rhs );
    Eigen::Map<Eigen::VectorXd>( e, m.solution.size() ) = m.solution;
}

} // namespace kmps
