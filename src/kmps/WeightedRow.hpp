#pragma once
// A row of a neighbor list with its weights: the loop every particle sum of MPS (Eqs. 4-7) runs over.
#include <kmps/NeighborList.hpp>
#include <kmps/Weight.hpp>

namespace kmps
{

// The chunks of row i: g(k0, len, r2, w) for the list entries [k0, k0 + len) of the row in list order, with
// r2[q] = |r_j - r_i|^2 and w[q] = w(r2[q]) of entry k0 + q (zero beyond re: the list may have been built with a
// larger radius). On a CPU a chunk holds 16 entries, whose distances and weights are each computed in a loop of
// their own, which the compiler vectorizes (the log weight's log is most of the cost of a 4 l0 row); the caller's
// own loops over a chunk can be vectorized the same way, its sums kept in list order (the same bits as the plain
// loop). On a GPU a chunk is one entry. The distances are read through the arrays' data pointers, which the
// compiler keeps in registers (through the Views it loads them again for each entry, and does not vectorize). In
// 2D (Dim = 2) the z coordinates, zero on every particle, are not read: r2 is the same sum (dz^2 = +0 adds no bit).
template <int Dim, class Offsets, class Neighbors, class Positions, class G>
KOKKOS_FORCEINLINE_FUNCTION void forEachWeightChunk( const WeightKind kind, const double re, const Offsets& offsets,
                                                     const Neighbors& neighbors, const Positions& x, const int i,
                                                     G&& g )
{
#if defined( __CUDA_ARCH__ )
    constexpr int chunk = 1;
#else
    constexpr int chunk = 16;
#endif
    const int begin = offsets( i ), end = offsets( i + 1 );
    const double re2 = re * re;
    const double floor2 = min_weight_distance_fraction * min_weight_distance_fraction * re2;
    const int* const nb = neighbors.data();
    const double* const xd = x.data();
    const int s0 = static_cast<int>( x.stride( 0 ) ), s1 = static_cast<int>( x.stride( 1 ) );
    const double xi = xd[i * s0], yi = xd[i * s0 + s1], zi = Dim == 3 ? xd[i * s0 + 2 * s1] : 0.0;
    for ( int k0 = begin; k0 < end; k0 += chunk )
    {
        const int len = end - k0 < chunk ? end - k0 : chunk;
        double r2[chunk], w[chunk];
        for ( int q = 0; q < len; ++q )
        {
            const int at = nb[k0 + q] * s0;
            const double dx = xd[at] - xi, dy = xd[at + s1] - yi;
            if ( Dim == 3 )
            {
                const double dz = xd[at + 2 * s1] - zi;
                r2[q] = dx * dx + dy * dy + dz * dz;
            }
            else
                r2[q] = dx * dx + dy * dy;
        }
        for ( int q = len; q < chunk; ++q )
            r2[q] = re2;
        if ( kind == WeightKind::Logarithmic )
        {
#if KMPS_LOG_WEIGHT_AVX2
            logWeightsOfSquared( r2, w, chunk / 4, re2, floor2 );
#else
            for ( int q = 0; q < chunk; ++q )
                w[q] = logWeightOfSquared( r2[q], re2, floor2 );
#endif
        }
        else
            for ( int q = 0; q < chunk; ++q )
                w[q] = weightOfSquared( kind, r2[q], re );
        g( k0, len, r2, w );
    }
}

// Calls f(j, d, r2, w) for each neighbor j of row i in list order, with d = r_j - r_i, r2 = |d|^2 and
// w = w(r2), by the chunks above (d[2] = +0 in 2D).
// forEachWeightedEntry is the same with the list entry k of each neighbor first: f(k, j, d, r2, w).
namespace impl
{
template <int Dim, class Offsets, class Neighbors, class Positions, class F>
KOKKOS_FORCEINLINE_FUNCTION void forEachWeightedEntryIn( const WeightKind kind, const double re, const Offsets& offsets,
                                                         const Neighbors& neighbors, const Positions& x, const int i,
                                                         F&& f )
{
    const double xi = x( i, 0 ), yi = x( i, 1 ), zi = Dim == 3 ? x( i, 2 ) : 0.0;
    forEachWeightChunk<Dim>( kind, re, offsets, neighbors, x, i,
                             [&]( const int k0, const int len, const double* r2, const double* w ) {
                                 for ( int q = 0; q < len; ++q )
                                 {
                                     const int j = neighbors( k0 + q );
                                     const double d[3] = { x( j, 0 ) - xi, x( j, 1 ) - yi,
                                                           Dim == 3 ? x( j, 2 ) - zi : 0.0 };
                                     f( k0 + q, j, d, r2[q], w[q] );
                                 }
                             } );
}
} // namespace impl

template <class Offsets, class Neighbors, class Positions, class F>
KOKKOS_FORCEINLINE_FUNCTION void forEachWeightedEntry( const WeightKind kind, const double re, const int dim,
                                                       const Offsets& offsets, const Neighbors& neighbors,
                                                       const Positions& x, const int i, F&& f )
{
    if ( dim == 2 )
        impl::forEachWeightedEntryIn<2>( kind, re, offsets, neighbors, x, i, f );
    else
        impl::forEachWeightedEntryIn<3>( kind, re, offsets, neighbors, x, i, f );
}

template <class Offsets, class Neighbors, class Positions, class F>
KOKKOS_FORCEINLINE_FUNCTION void forEachWeightedNeighbor( const WeightKind kind, const double re, const int dim,
                                                          const Offsets& offsets, const Neighbors& neighbors,
                                                          const Positions& x, const int i, F&& f )
{
    forEachWeightedEntry( kind, re, dim, offsets, neighbors, x, i,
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
