#pragma once
// The scaled (diagonally preconditioned) conjugate gradient of Kakuda et al., on Kokkos Kernels: spmv, dot,
// axpby and the element-wise mult that applies the inverse diagonal.
#include <kmps/KokkosCompat.hpp>

#include <KokkosBlas1_axpby.hpp>
#include <KokkosBlas1_dot.hpp>
#include <KokkosBlas1_mult.hpp>
#include <KokkosSparse_CrsMatrix.hpp>
#include <KokkosSparse_spmv.hpp>

#include <cmath>

namespace kmps
{

struct SolveInfo
{
    int iterations = 0;
    double residual = 0.0; // ||b - A x|| / ||b||
    bool converged = false;
};

template <class ExecutionSpace, class MemorySpace>
class ScaledCG
{
  public:
    using vector = Kokkos::View<double*, MemorySpace>;
    using matrix = KokkosSparse::CrsMatrix<double, int, Kokkos::Device<ExecutionSpace, typename MemorySpace::memory_space>,
                                           void, int>;

    ScaledCG( const double tolerance, const int max_iterations )
        : _tolerance( tolerance )
        , _max_iterations( max_iterations )
    {
    }

    // Solves A x = b from the initial guess in x (warm start).
    SolveInfo solve( const matrix& A, const vector& b, const vector& x )
    {
        ScopedRegion region( "kmps::ppe::solve" );
        const int n = A.numRows();
        resize( n );
        auto dinv = _dinv;
        const auto row_map = A.graph.row_map;
        const auto entries = A.graph.entries;
        const auto values = A.values;
        Kokkos::parallel_for(
            "kmps::ppe::cg::inverse_diagonal", Kokkos::RangePolicy<ExecutionSpace>( 0, n ),
            KOKKOS_LAMBDA( const int i ) {
                double d = 0.0;
                for ( int k = row_map( i ); k < row_map( i + 1 ); ++k )
                    if ( entries( k ) == i )
                        d += values( k );
                dinv( i ) = 1.0 / d;
            } );

        SolveInfo info;
        const double bnorm = std::sqrt( KokkosBlas::dot( b, b ) );
        if ( bnorm == 0.0 )
        {
            Kokkos::deep_copy( x, 0.0 );
            info.converged = true;
            return info;
        }
        // r = b - A x; z = D^-1 r; p = z
        Kokkos::deep_copy( _r, b );
        KokkosSparse::spmv( "N", -1.0, A, x, 1.0, _r );
        KokkosBlas::mult( 0.0, _z, 1.0, _dinv, _r );
        Kokkos::deep_copy( _p, _z );
        double rz = KokkosBlas::dot( _r, _z );
        info.residual = std::sqrt( KokkosBlas::dot( _r, _r ) ) / bnorm;
        while ( info.residual > _tolerance && info.iterations < _max_iterations )
        {
            KokkosSparse::spmv( "N", 1.0, A, _p, 0.0, _Ap );
            const double pAp = KokkosBlas::dot( _p, _Ap );
            if ( !( pAp > 0.0 ) ) // breakdown (or NaN): stop and report the residual reached
                break;
            const double alpha = rz / pAp;
            KokkosBlas::axpby( alpha, _p, 1.0, x );
            KokkosBlas::axpby( -alpha, _Ap, 1.0, _r );
            KokkosBlas::mult( 0.0, _z, 1.0, _dinv, _r );
            const double rz_next = KokkosBlas::dot( _r, _z );
            KokkosBlas::axpby( 1.0, _z, rz_next / rz, _p );
            rz = rz_next;
            ++info.iterations;
            info.residual = std::sqrt( KokkosBlas::dot( _r, _r ) ) / bnorm;
        }
        info.converged = info.residual <= _tolerance;
        return info;
    }

  private:
    void resize( const int n )
    {
        if ( static_cast<int>( _r.extent( 0 ) ) == n )
            return;
        auto alloc = [n]( const char* label ) {
            return vector( Kokkos::view_alloc( Kokkos::WithoutInitializing, std::string( label ) ), n );
        };
        _r = alloc( "kmps::ppe::cg::r" );
        _z = alloc( "kmps::ppe::cg::z" );
        _p = alloc( "kmps::ppe::cg::p" );
        _Ap = alloc( "kmps::ppe::cg::Ap" );
        _dinv = alloc( "kmps::ppe::cg::inverse_diagonal" );
    }

    double _tolerance;
    int _max_iterations;
    vector _r, _z, _p, _Ap, _dinv;
};

} // namespace kmps
