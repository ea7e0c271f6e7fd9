#include <kmps/CoarseSolver.hpp>

#include <Eigen/OrderingMethods>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include <algorithm>

namespace kmps
{

struct CoarseSolver::Impl
{
    // E's rows in CRS are the columns of its transpose in Eigen's (column-major) storage: the upper triangle of
    // that matrix is E's lower one, summed as given.
    Eigen::SparseMatrix<double> E;
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Upper, Eigen::NaturalOrdering<int>> ldlt;
    bool analysed = false;
    int kept = 0;
    Eigen::VectorXd diag; // D of the last factorization (vectorD() returns a copy)
    mutable Eigen::VectorXd rhs, solution;
};

CoarseSolver::CoarseSolver()
    : _impl( std::make_unique<Impl>() )
{
}
CoarseSolver::~CoarseSolver() = default;
CoarseSolver::CoarseSolver( CoarseSolver&& ) noexcept = default;
CoarseSolver& CoarseSolver::operator=( CoarseSolver&& ) noexcept = default;

bool CoarseSolver::factor( const int k, const std::vector<int>& start, const std::vector<int>& columns,
                           const std::vector<double>& values )
{
    Impl& m = *_impl;
    const int nnz = start[k];
    const bool same = m.analysed && m.E.rows() == k && m.E.nonZeros() == nnz &&
                      std::equal( start.begin(), start.begin() + k + 1, m.E.outerIndexPtr() ) &&
                      std::equal( columns.begin(), columns.begin() + nnz, m.E.innerIndexPtr() );
    if ( !same )
    {
        m.E.resize( k, k );
        m.E.resizeNonZeros( nnz );
        std::copy( start.begin(), start.begin() + k + 1, m.E.outerIndexPtr() );
        std::copy( columns.begin(), columns.begin() + nnz, m.E.innerIndexPtr() );
    }
    std::copy( values.begin(), values.begin() + nnz, m.E.valuePtr() );
    if ( same )
        ++m.kept;
    else
    {
        m.ldlt.analyzePattern( m.E );
        m.analysed = true;
    }
    m.ldlt.factorize( m.E );
    m.rhs.resize( k );
    m.solution.resize( k );
    if ( m.ldlt.info() != Eigen::Success )
        return false;
    m.diag = m.ldlt.vectorD();
    for ( int a = 0; a < k; ++a )
        if ( !( m.diag( a ) > 0.0 ) )
            return false;
    return true;
}

CoarseFactor CoarseSolver::factorization() const
{
    const Impl& m = *_impl;
    const auto& L = m.ldlt.matrixL().nestedExpression(); // compressed, by columns, the diagonal (1) not stored
    CoarseFactor f;
    f.k = static_cast<int>( L.cols() );
    f.start = L.outerIndexPtr();
    f.rows = L.innerIndexPtr();
    f.values = L.valuePtr();
    f.diag = m.diag.data();
    return f;
}

int CoarseSolver::patternsKept() const { return _impl->kept; }

void CoarseSolver::solve( const double* c, double* e ) const
{
    Impl& m = *_impl;
    m.rhs = Eigen::Map<const Eigen::VectorXd>( c, m.rhs.size() );
    m.solution = m.ldlt.solve( m.rhs );
    Eigen::Map<Eigen::VectorXd>( e, m.solution.size() ) = m.solution;
}

} // namespace kmps
