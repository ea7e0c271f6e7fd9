#pragma once
// Stage 3, the pressure Poisson equation. With A = -(1/rho0) <lap>  (Eq. 6 at the pressure radius), each
// pressure unknown i (fluid or wall, not on the free surface) has the row
//     (2d / (n0 lambda rho0)) sum_j w_ij (p_i - p_j) + (alpha / dt^2) p_i = S_i
// where S_i is the source below, alpha the optional compressibility, and the sum runs over the neighbors that
// carry a pressure (fluid and wall); a surface neighbor has p_j = 0. Surface particles (n* < beta_s n0) and dummy
// particles get the row p_i = 0. The matrix is symmetric positive definite.
#include <kmps/Case.hpp>
#include <kmps/Lattice.hpp>
#include <kmps/NeighborList.hpp>
#include <kmps/Particles.hpp>

#include <KokkosSparse_CrsMatrix.hpp>

namespace kmps
{

// The standard source: (1/rho0) <lap p>_i = -(n*_i - n0) / (dt^2 n0), i.e. S_i = (n*_i - n0) / (dt^2 n0).
KOKKOS_INLINE_FUNCTION
double standardSource( const double n_star, const double n0, const double dt )
{
    return ( n_star - n0 ) / ( dt * dt * n0 );
}

// Eq. 7 (Kondo & Koshizuka 2011), as three terms blended with weights that sum to one:
//   S_i = [ (1-beta)(n* - 2 n^k + n^{k-1}) + (beta-gamma)(n* - n^k) + gamma (n* - n0) ] / (dt^2 n0).
// beta = gamma = 1 is the standard source exactly.
KOKKOS_INLINE_FUNCTION
double improvedSource( const double n_star, const double n_k, const double n_prev, const double n0,
                       const double beta, const double gamma, const double dt )
{
    const double numerator = ( 1.0 - beta ) * ( n_star - 2.0 * n_k + n_prev ) + ( beta - gamma ) * ( n_star - n_k ) +
                             gamma * ( n_star - n0 );
    return numerator / ( dt * dt * n0 );
}

struct PressureParameters
{
    SourceKind source;
    double beta, gamma;
    double surface_threshold; // beta_s
    double density;           // rho0
    double compressibility;   // alpha [1/Pa]
};

template <class ExecutionSpace, class MemorySpace>
struct PressureSystem
{
    using device = Kokkos::Device<ExecutionSpace, typename MemorySpace::memory_space>;
    using matrix = KokkosSparse::CrsMatrix<double, int, device, void, int>;
    matrix A;
    Kokkos::View<double*, MemorySpace> b;
    Kokkos::View<int*, MemorySpace> unknown; // 1: a pressure unknown; 0: p = 0 (surface or dummy)
};

// Assembles the PPE at the predicted positions x* with their neighbor list (pressure radius). Row i holds the
// diagonal and the neighbors of i in index order, the entries to particles that are not unknowns being zero, so
// that the row structure is the neighbor list's.
template <class ExecutionSpace, class MemorySpace>
PressureSystem<ExecutionSpace, MemorySpace>
assemblePressure( const ExecutionSpace& space, const Operator& op, const PressureParameters& par, const double dt,
                  const Kokkos::View<double* [3], MemorySpace>& x, const Kokkos::View<int*, MemorySpace>& type,
                  const NeighborList<MemorySpace>& list, const Kokkos::View<double*, MemorySpace>& n_star,
                  const Kokkos::View<double*, MemorySpace>& n_k, const Kokkos::View<double*, MemorySpace>& n_prev,
                  const int n )
{
    ScopedRegion region( "kmps::ppe::assemble" );
    using system = PressureSystem<ExecutionSpace, MemorySpace>;
    const auto offsets = list.offsets;
    const auto neighbors = list.neighbors;
    int nnz = 0;
    Kokkos::deep_copy( nnz, Kokkos::subview( offsets, n ) );
    nnz += n;

    Kokkos::View<int*, MemorySpace> unknown( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::unknown" ),
                                             n );
    Kokkos::View<int*, MemorySpace> row_map( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::row_map" ),
                                             n + 1 );
    Kokkos::View<int*, MemorySpace> entries( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::entries" ),
                                             nnz );
    Kokkos::View<double*, MemorySpace> values( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::values" ),
                                               nnz );
    Kokkos::View<double*, MemorySpace> b( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::source" ), n );

    const double n0 = op.n0;
    const double threshold = par.surface_threshold * n0;
    Kokkos::parallel_for(
        "kmps::ppe::free_surface", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n + 1 ),
        KOKKOS_LAMBDA( const int i ) {
            row_map( i ) = offsets( i ) + i;
            if ( i < n )
                unknown( i ) = type( i ) != Dummy && n_star( i ) >= threshold ? 1 : 0;
        } );

    const WeightKind kind = op.weight;
    const double re = op.re;
    const double coef = 2.0 * op.dim / ( op.n0 * op.lambda * par.density );
    const double diag_shift = par.compressibility / ( dt * dt );
    const SourceKind source = par.source;
    const double beta = par.beta, gamma = par.gamma;
    Kokkos::parallel_for(
        "kmps::ppe::assemble", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ), KOKKOS_LAMBDA( const int i ) {
            const bool row_unknown = unknown( i ) == 1;
            int e = row_map( i );
            double diag = 0.0;
            int diag_slot = -1;
            for ( int k = offsets( i ); k < offsets( i + 1 ); ++k )
            {
                const int j = neighbors( k );
                if ( diag_slot < 0 && j > i )
                    diag_slot = e++;
                double a = 0.0;
                if ( row_unknown && type( j ) != Dummy )
                {
                    const double dx = x( j, 0 ) - x( i, 0 ), dy = x( j, 1 ) - x( i, 1 ), dz = x( j, 2 ) - x( i, 2 );
                    const double w = coef * weight( kind, math::sqrt( dx * dx + dy * dy + dz * dz ), re );
                    diag += w;
                    if ( unknown( j ) == 1 )
                        a = -w;
                }
                entries( e ) = j;
                values( e ) = a;
                ++e;
            }
            if ( diag_slot < 0 )
                diag_slot = e;
            entries( diag_slot ) = i;
            if ( row_unknown )
            {
                values( diag_slot ) = diag + diag_shift;
                b( i ) = source == SourceKind::Standard
                             ? standardSource( n_star( i ), n0, dt )
                             : improvedSource( n_star( i ), n_k( i ), n_prev( i ), n0, beta, gamma, dt );
            }
            else
            {
                values( diag_slot ) = 1.0;
                b( i ) = 0.0;
            }
        } );
    typename system::matrix A( "kmps::ppe::matrix", n, n, nnz, values, row_map, entries );
    return { A, b, unknown };
}

} // namespace kmps
