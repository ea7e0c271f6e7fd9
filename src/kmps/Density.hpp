#pragma once
// Stage 2, particle number density, Eq. 4:  <n>_i = sum_{j != i} w(|r_j - r_i|).
#include <kmps/Lattice.hpp>
#include <kmps/NeighborList.hpp>
#include <kmps/WeightedRow.hpp>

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
            forEachWeightedNeighbor( kind, re, offsets, neighbors, x, i,
                                     [&]( const int, const double*, const double, const double w ) { sum += w; } );
            density( i ) = sum;
        } );
}

} // namespace kmps
