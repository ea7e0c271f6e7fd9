#include <kmps/CoarseSolver.hpp>

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include <algorithm>

namespace kmps
{

struct CoarseSolver::Impl
{
    Eigen::SparseMatrix<double> E;
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
    std::vector<Eigen::Triplet<double>> triplets;
    std::vector<int> outer, inner; // the pattern analysed last (ordering and symbolic factorization kept for it)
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
    // The fill-reducing ordering and the symbolic factorization depend on the pattern only: kept while it stays
    // the same from solve to solve (the aggregates are fixed cells; their coupling changes rarely).
    m.E.makeCompressed();
    const int* outer = m.E.outerIndexPtr();
    const int* inner = m.E.innerIndexPtr();
    const int nnz = static_cast<int>( m.E.nonZeros() );
    const bool same = static_cast<int>( m.outer.size() ) == k + 1 && static_cast<int>( m.inner.size() ) == nnz &&
                      std::equal( outer, outer + k + 1, m.outer.begin() ) &&
                      std::equal( inner, inner + nnz, m.inner.begin() );
    if ( !same )
    {
        m.ldlt.analyzePattern( m.E );
        m.outer.assign( outer, outer + k + 1 );
        m.inner.assign( inner, inner + nnz );
    }
    m.ldlt.factorize( m.E );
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
