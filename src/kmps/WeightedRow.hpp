#pragma once
// A row of a neighbor list with its weights: the loop every particle sum of MPS (Eqs. 4-7) runs over.
#include <kmps/NeighborList.hpp>
#include <kmps/Weight.hpp>

namespace kmps
{

// Calls f(j, d, r2, w) for each neighbor j of row i in list order, with d = r_j - r_i, r2 = |d|^2 and
// w = w(r2) (zero beyond re: the list may have been built with a larger radius). On a CPU the row is taken in
// chunks whose weights are computed in one loop of their own, which the compiler vectorizes (the log weight's log
// is most of the cost of a 4 l0 row in 3D); the sums that f forms keep the list order, so the result is that of
// the plain loop, which GPUs run.
// forEachWeightedEntry is the same with the list entry k of each neighbor first: f(k, j, d, r2, w).
template <class Offsets, class Neighbors, class Positions, class F>
KOKKOS_INLINE_FUNCTION void forEachWeightedEntry( const WeightKind kind, const double re, const Offsets& offsets,
                                                  const Neighbors& neighbors, const Positions& x, const int i, F&& f )
{
    const double xi = x( i, 0 ), yi = x( i, 1 ), zi = x( i, 2 );
    const int begin = offsets( i ), end = offsets( i + 1 );
#if defined( __CUDA_ARCH__ )
    for ( int k = begin; k < end; ++k )
    {
        const int j = neighbors( k );
        const double d[3] = { x( j, 0 ) - xi, x( j, 1 ) - yi, x( j, 2 ) - zi };
        const double r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        f( k, j, d, r2, weightOfSquared( kind, r2, re ) );
    }
#else
    constexpr int chunk = 16;
    const double re2 = re * re;
    const double floor2 = min_weight_distance_fraction * min_weight_distance_fraction * re2;
    for ( int k0 = begin; k0 < end; k0 += chunk )
    {
        const int len = end - k0 < chunk ? end - k0 : chunk;
        double r2[chunk], w[chunk];
        for ( int q = 0; q < len; ++q )
        {
            const int j = neighbors( k0 + q );
            const double dx = x( j, 0 ) - xi, dy = x( j, 1 ) - yi, dz = x( j, 2 ) - zi;
            r2[q] = dx * dx + dy * dy + dz * dz;
        }
        for ( int q = len; q < chunk; ++q )
            r2[q] = re2;
        if ( kind == WeightKind::Logarithmic )
            for ( int q = 0; q < chunk; ++q )
                w[q] = logWeightOfSquared( r2[q], re2, floor2 );
        else
            for ( int q = 0; q < chunk; ++q )
                w[q] = weightOfSquared( kind, r2[q], re );
        for ( int q = 0; q < len; ++q )
        {
            const int j = neighbors( k0 + q );
            const double d[3] = { x( j, 0 ) - xi, x( j, 1 ) - yi, x( j, 2 ) - zi };
            f( k0 + q, j, d, r2[q], w[q] );
        }
    }
#endif
}

template <class Offsets, class Neighbors, class Positions, class F>
KOKKOS_INLINE_FUNCTION void forEachWeightedNeighbor( const WeightKind kind, const double re, const Offsets& offsets,
                                                     const Neighbors& neighbors, const Positions& x, const int i,
                                                     F&& f )
{
    forEachWeightedEntry( kind, re, offsets, neighbors, x, i,
                          [&]( const int, const int j, const double* d, const double r2, const double w ) {
                              f( j, d, r2, w );
                          } );
}

// The same row with the weights an earlier pass kept at the same positions (numberDensity's `weights`: w_ij, or -1
// for a pair at re or beyond): f(j, d, r2, w), w = 0 for those. No weight is computed again, and since d, r2 and w
// are those of forEachWeightedNeighbor, so is every sum f forms.
template <class Offsets, class Neighbors, class Positions, class Weights, class F>
KOKKOS_INLINE_FUNCTION void forEachKeptWeight( const Offsets& offsets, const Neighbors& neighbors, const Positions& x,
                                               const Weights& kept, const int i, F&& f )
{
    const double xi = x( i, 0 ), yi = x( i, 1 ), zi = x( i, 2 );
    for ( int k = offsets( i ); k < offsets( i + 1 ); ++k )
    {
        const int j = neighbors( k );
        const double d[3] = { x( j, 0 ) - xi, x( j, 1 ) - yi, x( j, 2 ) - zi };
        const double w = kept( k );
        f( j, d, d[0] * d[0] + d[1] * d[1] + d[2] * d[2], w > 0.0 ? w : 0.0 );
    }
}

} // namespace kmps
