#pragma once
// Stage 2, particle number density, Eq. 4:  <n>_i = sum_{j != i} w(|r_j - r_i|).
#include <kmps/Lattice.hpp>
#include <kmps/NeighborList.hpp>
#include <kmps/WeightedRow.hpp>

namespace kmps
{

// The list may have been built with a larger radius than op.re: w is zero beyond re. With `weights` (as long as the
// list's neighbors), each entry's w_ij is kept there for the PPE assembly at the same positions, -1 for the pairs at
// re or beyond: the assembly then takes no logarithm of its own.
template <class ExecutionSpace, class MemorySpace>
void numberDensity( const ExecutionSpace& space, const Operator& op, const Kokkos::View<double* [3], MemorySpace>& x,
                    const NeighborList<MemorySpace>& list, const Kokkos::View<double*, MemorySpace>& density,
                    const int n, const Kokkos::View<double*, MemorySpace>& weights = {} )
{
    ScopedRegion region( "kmps::density" );
    const auto offsets = list.offsets;
    const auto neighbors = list.neighbors;
    const WeightKind kind = op.weight;
    const double re = op.re;
    const int dim = op.dim;
    if ( weights.extent( 0 ) > 0 )
    {
        const double re2 = re * re;
        Kokkos::parallel_for(
            "kmps::density::number_density_weights", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
            KOKKOS_LAMBDA( const int i ) {
                double sum = 0.0;
                forEachWeightedEntry( kind, re, dim, offsets, neighbors, x, i,
                                      [&]( const int k, const int, const double*, const double r2, const double w ) {
                                          sum += w;
                                          weights( k ) = r2 < re2 ? w : -1.0;
                                      } );
                density( i ) = sum;
            } );
        return;
    }
    Kokkos::parallel_for(
        "kmps::density::number_density", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
        KOKKOS_LAMBDA( const int i ) {
            double sum = 0.0;
            forEachWeightedNeighbor( kind, re, dim, offsets, neighbors, x, i,
                                     [&]( const int, const double*, const double, const double w ) { sum += w; } );
            density( i ) = sum;
        } );
}

// The source's number density of method.source_density = "compatible" (not in the paper): n~_i = sum_{j != i}
// w~(|r_j - r_i|), w~ the weight whose slope is -w / r (Weight.hpp, sourceWeight). With `kept` (numberDensity's
// weights at the same positions) the log weight's w~ = w^2 / 2 takes no logarithm of its own (without, its w
// comes from the same table as n's: the same bits either way).
template <class ExecutionSpace, class MemorySpace>
void sourceNumberDensity( const ExecutionSpace& space, const Operator& op,
                          const Kokkos::View<double* [3], MemorySpace>& x, const NeighborList<MemorySpace>& list,
                          const Kokkos::View<double*, MemorySpace>& density, const int n,
                          const Kokkos::View<double*, MemorySpace>& kept = {} )
{
    ScopedRegion region( "kmps::density::source" );
    const auto offsets = list.offsets;
    const auto neighbors = list.neighbors;
    const WeightKind kind = op.weight;
    const double re = op.re;
    const int dim = op.dim;
    if ( kept.extent( 0 ) > 0 && kind == WeightKind::Logarithmic )
    {
        Kokkos::parallel_for(
            "kmps::density::source_kept", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
            KOKKOS_LAMBDA( const int i ) {
                double sum = 0.0;
                for ( int k = offsets( i ); k < offsets( i + 1 ); ++k )
                    if ( kept( k ) >= 0.0 )
                        sum += 0.5 * kept( k ) * kept( k );
                density( i ) = sum;
            } );
        return;
    }
    Kokkos::parallel_for(
        "kmps::density::source", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ), KOKKOS_LAMBDA( const int i ) {
            double sum = 0.0;
            forEachWeightedNeighbor( kind, re, dim, offsets, neighbors, x, i,
                                     [&]( const int, const double*, const double r2, const double w ) {
                                         sum += kind == WeightKind::Logarithmic ? 0.5 * w * w
                                                                                : sourceWeight( kind, math::sqrt( r2 ), re );
                                     } );
            density( i ) = sum;
        } );
}

} // namespace kmps
