#pragma once
// Stage 2, particle number density, Eq. 4:  <n>_i = sum_{j != i} w(|r_j - r_i|).
#include <kmps/Lattice.hpp>
#include <kmps/NeighborList.hpp>

namespace kmps
{

// The list may have been built with a larger radius than op.re: w is zero beyond re.
template <class ExecutionSpace, class MemorySpace>
void numberDensity( const ExecutionSpace& space, const Operator& op, const Kokkos::View<double* [3], MemorySpace>& x,
                    const NeighborList<MemorySpace>& list, const Kokkos::View<double*, MemorySpace>& density,
                    const int n )
{
    ScopedRegion region( "kmps::density" );
    const auto offsets = list.offsets;
    const auto neighbors = list.neighbors;
    const WeightKind kind = op.weight;
    const double re = op.re;
    Kokkos::parallel_for(
        "kmps::density::number_density", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
        KOKKOS_LAMBDA( const int i ) {
            double sum = 0.0;
            for ( int k = offsets( i ); k < offsets( i + 1 ); ++k )
            {
                const int j = neighbors( k );
                const double dx = x( j, 0 ) - x( i, 0 ), dy = x( j, 1 ) - x( i, 1 ), dz = x( j, 2 ) - x( i, 2 );
                sum += weightOfSquared( kind, dx * dx + dy * dy + dz * dz, re );
            }
            density( i ) = sum;
        } );
}

} // namespace kmps
