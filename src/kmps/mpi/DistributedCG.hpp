#pragma once
// The paper's scaled CG (ScaledCG.hpp: diagonal scaling, z = D^-1 r) across ranks: each rank iterates on its
// owned rows; the search direction's ghost columns come from their owners before each product (multiply), and
// every dot product is a local sum completed by MPI_Allreduce. The iteration is ScaledCG's three-kernel form, so a
// single rank takes the same steps as the single-node solver (up to the order of the sums).
#include <kmps/ScaledCG.hpp>
#include <kmps/mpi/DistributedPressure.hpp>

#include <mpi.h>

#include <cmath>

namespace kmps::mpi
{

template <class ExecutionSpace, class MemorySpace>
class DistributedCG
{
  public:
    using system_type = DistributedPressureSystem<ExecutionSpace, MemorySpace>;
    using vector = Kokkos::View<double*, MemorySpace>;

    DistributedCG( const double tolerance, const int max_iterations )
        : _tolerance( tolerance )
        , _max_iterations( max_iterations )
    {
    }

    // Solves A x = b from the initial guess in x (warm start). b has the system's rows, x its columns() (the ghost
    // columns are overwritten). Collective; every rank returns the same SolveInfo.
    SolveInfo solve( const system_type& s, const vector& b, const vector& x )
    {
        ScopedRegion region( "kmps::mpi::ppe::solve" );
        const int n = s.rows;
        const vector r( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::mpi::cg::r" ), n );
        const vector q( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::mpi::cg::Ap" ), n );
        const vector dinv( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::mpi::cg::inverse_diagonal" ), n );
        const vector p = s.columnVector( "kmps::mpi::cg::p" );
        const auto row_map = s.A.graph.row_map;
        const auto entries = s.A.graph.entries;
        const auto values = s.A.values;

        // D^-1; r = b - A x; p = D^-1 r; r.z, r.r and b.b.
        multiply( s, x, q );
        double sums[3] = { 0.0, 0.0, 0.0 }; // r.z, r.r, b.b
        {
            SumPair rz_rr;
            double bb = 0.0;
            Kokkos::parallel_reduce(
                "kmps::mpi::cg::start", Kokkos::RangePolicy<ExecutionSpace>( 0, n ),
                KOKKOS_LAMBDA( const int i, SumPair& sum ) {
                    double d = 0.0;
                    for ( int k = row_map( i ); k < row_map( i + 1 ); ++k )
                        if ( entries( k ) == i )
                            d += values( k );
                    dinv( i ) = 1.0 / d;
                    const double ri = b( i ) - q( i );
                    r( i ) = ri;
                    p( i ) = ri / d;
                    sum.first += ri * ( ri / d );
                    sum.second += ri * ri;
                },
                Kokkos::Sum<SumPair>( rz_rr ) );
            Kokkos::parallel_reduce(
                "kmps::mpi::cg::bb", Kokkos::RangePolicy<ExecutionSpace>( 0, n ),
                KOKKOS_LAMBDA( const int i, double& sum ) { sum += b( i ) * b( i ); }, Kokkos::Sum<double>( bb ) );
            sums[0] = rz_rr.first;
            sums[1] = rz_rr.second;
            sums[2] = bb;
        }
        allreduce( sums, 3, s.comm );

        SolveInfo info;
        const double bnorm = std::sqrt( sums[2] );
        if ( bnorm == 0.0 )
        {
            Kokkos::deep_copy( x, 0.0 );
            info.converged = true;
            return info;
        }
        double rz = sums[0];
        info.residual = std::sqrt( sums[1] ) / bnorm;
        while ( info.residual > _tolerance && info.iterations < _max_iterations )
        {
            // q = A p (after the halo update of p), p.q.
            multiply( s, p, q );
            double pAp = 0.0;
            Kokkos::parallel_reduce(
                "kmps::mpi::cg::dot", Kokkos::RangePolicy<ExecutionSpace>( 0, n ),
                KOKKOS_LAMBDA( const int i, double& sum ) { sum += p( i ) * q( i ); }, Kokkos::Sum<double>( pAp ) );
            allreduce( &pAp, 1, s.comm );
            if ( !( pAp > 0.0 ) ) // breakdown (or NaN) on every rank alike: stop and report the residual reached
                break;
            const double alpha = rz / pAp;
            SumPair next;
            Kokkos::parallel_reduce(
                "kmps::mpi::cg::update", Kokkos::RangePolicy<ExecutionSpace>( 0, n ),
                KOKKOS_LAMBDA( const int i, SumPair& sum ) { cgUpdateRow( x, r, p, q, dinv, alpha, i, sum ); },
                Kokkos::Sum<SumPair>( next ) );
            double dots[2] = { next.first, next.second };
            allreduce( dots, 2, s.comm );
            const double beta = dots[0] / rz;
            Kokkos::parallel_for(
                "kmps::mpi::cg::direction", Kokkos::RangePolicy<ExecutionSpace>( 0, n ),
                KOKKOS_LAMBDA( const int i ) { cgDirectionRow( p, r, dinv, beta, i ); } );
            rz = dots[0];
            ++info.iterations;
            info.residual = std::sqrt( dots[1] ) / bnorm;
        }
        info.converged = info.residual <= _tolerance;
        return info;
    }

  private:
    static void allreduce( double* v, const int count, MPI_Comm comm )
    {
        ScopedRegion region( "kmps::mpi::cg::allreduce" );
        Kokkos::fence( "kmps::mpi::cg::allreduce" );
        MPI_Allreduce( MPI_IN_PLACE, v, count, MPI_DOUBLE, MPI_SUM, comm );
    }

    double _tolerance;
    int _max_iterations;
};

} // namespace kmps::mpi
