#pragma once
// The colour field: the fluid indicator spread onto a regular grid by a smoothing kernel,
//   c(x) = l0^d / (integral of W) * sum over fluid particles j of W(|x - x_j| / R),
// with Wendland's C2 kernel W(s) = (1 - s)^4 (1 + 4 s) of radius R, so that c is about 1 inside the water (within
// 2 % on a lattice of spacing l0 for R = 2 l0) and 0 a kernel radius away from it. Each grid node gathers over a
// bin grid of the fluid particles (no atomics in the sum; each bin sorted, so that every node sums in one order on
// every backend).
#include <kmps/KokkosCompat.hpp>

#include <Kokkos_Core.hpp>

#include <cmath>

namespace kmps::surface
{

// A regular grid of n[0] x n[1] x n[2] nodes (n[2] = 1 in 2D) with spacing h from `origin`; node (i, j, k) has
// index i + n0 (j + n1 k).
struct Grid
{
    int dim = 3;
    double origin[3] = { 0.0, 0.0, 0.0 };
    double h = 0.0;
    int n[3] = { 1, 1, 1 };
    long nodes() const { return long( n[0] ) * n[1] * n[2]; }
    long cells() const { return long( n[0] - 1 ) * ( n[1] - 1 ) * ( dim == 3 ? n[2] - 1 : 1 ); }
};

KOKKOS_INLINE_FUNCTION double wendlandC2( const double s )
{
    if ( s >= 1.0 )
        return 0.0;
    const double a = 1.0 - s;
    return a * a * a * a * ( 1.0 + 4.0 * s );
}

// The factor that makes a full lattice of spacing l0 sum to 1: l0^d over the integral of W(r / R) in d dimensions
// (2 pi R^2 / 14 in 2D, 4 pi R^3 / 42 in 3D, the moments of (1 - s)^4 (1 + 4 s)).
inline double colorNormalization( const int dim, const double l0, const double radius )
{
    const double pi = 3.14159265358979323846;
    return dim == 3 ? l0 * l0 * l0 / ( 4.0 * pi * radius * radius * radius / 42.0 )
                    : l0 * l0 / ( 2.0 * pi * radius * radius / 14.0 );
}

// Fluid particles binned on a grid of cubes of side `size` from `origin`: bin b holds particles
// index(offsets(b)) .. index(offsets(b + 1) - 1), in increasing order. Bins are numbered x fastest, so that a row
// of bins along x is one contiguous range.
template <class MemorySpace>
struct Bins
{
    double origin[3] = { 0.0, 0.0, 0.0 };
    double size = 0.0;
    int n[3] = { 1, 1, 1 };
    Kokkos::View<int*, MemorySpace> offsets;
    Kokkos::View<int*, MemorySpace> index;
};

template <class ExecutionSpace, class MemorySpace>
void binParticles( const ExecutionSpace& space, const Kokkos::View<double* [3], MemorySpace>& x, const int count,
                   Bins<MemorySpace>& bins )
{
    ScopedRegion region( "kmps::surface::bin" );
    const int nb = bins.n[0] * bins.n[1] * bins.n[2];
    Kokkos::View<int*, MemorySpace> bin_of( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::surface::bin_of" ),
                                            count );
    Kokkos::View<int*, MemorySpace> fill( "kmps::surface::bin_fill", nb + 1 );
    bins.offsets = Kokkos::View<int*, MemorySpace>( "kmps::surface::bin_offsets", nb + 1 );
    bins.index = Kokkos::View<int*, MemorySpace>(
        Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::surface::bin_index" ), count );
    const auto offsets = bins.offsets;
    const auto index = bins.index;
    const double o0 = bins.origin[0], o1 = bins.origin[1], o2 = bins.origin[2], inv = 1.0 / bins.size;
    const int n0 = bins.n[0], n1 = bins.n[1], n2 = bins.n[2];
    Kokkos::parallel_for(
        "kmps::surface::bin::count", Kokkos::RangePolicy<ExecutionSpace>( space, 0, count ),
        KOKKOS_LAMBDA( const int p ) {
            auto cell = [&]( double v, double o, int m ) {
                const int c = static_cast<int>( ( v - o ) * inv );
                return c < 0 ? 0 : c >= m ? m - 1 : c;
            };
            const int b = cell( x( p, 0 ), o0, n0 ) + n0 * ( cell( x( p, 1 ), o1, n1 ) + n1 * cell( x( p, 2 ), o2, n2 ) );
            bin_of( p ) = b;
            Kokkos::atomic_add( &offsets( b + 1 ), 1 );
        } );
    Kokkos::parallel_scan(
        "kmps::surface::bin::scan", Kokkos::RangePolicy<ExecutionSpace>( space, 0, nb + 1 ),
        KOKKOS_LAMBDA( const int b, int& sum, const bool final ) {
            sum += offsets( b );
            if ( final )
                offsets( b ) = sum;
        } );
    Kokkos::parallel_for(
        "kmps::surface::bin::fill", Kokkos::RangePolicy<ExecutionSpace>( space, 0, count ),
        KOKKOS_LAMBDA( const int p ) {
            const int b = bin_of( p );
            index( offsets( b ) + Kokkos::atomic_fetch_add( &fill( b ), 1 ) ) = p;
        } );
    // The fill order depends on the threads: sort each bin (a few particles) so that sums do not.
    Kokkos::parallel_for(
        "kmps::surface::bin::sort", Kokkos::RangePolicy<ExecutionSpace>( space, 0, nb ), KOKKOS_LAMBDA( const int b ) {
            for ( int k = offsets( b ) + 1; k < offsets( b + 1 ); ++k )
            {
                const int v = index( k );
                int m = k - 1;
                for ( ; m >= offsets( b ) && index( m ) > v; --m )
                    index( m + 1 ) = index( m );
                index( m + 1 ) = v;
            }
        } );
}

// c at every node of `grid` from the binned particles: each node visits the bins its kernel's bounding box overlaps,
// one contiguous x-row of bins at a time, and sums over their particles in bin order. The kernel runs over rows of
// nodes along x (the bin rows a node visits are its row's), reading the particles' coordinates copied in bin order
// (contiguous for a row of bins), so every node sums in one order on every backend and thread count. The rows are
// handed out dynamically: the water fills the lower rows of its box, so an even split left one thread the work.
template <class ExecutionSpace, class MemorySpace>
void colorField( const ExecutionSpace& space, const Grid& grid, const Kokkos::View<double* [3], MemorySpace>& x,
                 const Bins<MemorySpace>& bins, const double radius, const double normalization,
                 const Kokkos::View<double*, MemorySpace>& c )
{
    ScopedRegion region( "kmps::surface::color_field" );
    const auto offsets = bins.offsets;
    const auto index = bins.index;
    const int count = static_cast<int>( index.extent( 0 ) );
    // The coordinates in bin order.
    Kokkos::View<double* [3], Kokkos::LayoutLeft, MemorySpace> xs(
        Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::surface::binned_position" ), count );
    Kokkos::parallel_for(
        "kmps::surface::color_field::gather", Kokkos::RangePolicy<ExecutionSpace>( space, 0, count ),
        KOKKOS_LAMBDA( const int q ) {
            const int p = index( q );
            for ( int d = 0; d < 3; ++d )
                xs( q, d ) = x( p, d );
        } );
    const double b0 = bins.origin[0], b1 = bins.origin[1], b2 = bins.origin[2], inv = 1.0 / bins.size;
    const int m0 = bins.n[0], m1 = bins.n[1], m2 = bins.n[2];
    const double g0 = grid.origin[0], g1 = grid.origin[1], g2 = grid.origin[2], h = grid.h;
    const int n0 = grid.n[0], n1 = grid.n[1];
    const int rows = grid.n[1] * grid.n[2];
    const bool three = grid.dim == 3;
    const double R = radius, R2 = radius * radius, invR = 1.0 / radius, norm = normalization;
    Kokkos::parallel_for(
        "kmps::surface::color_field",
        Kokkos::RangePolicy<ExecutionSpace, Kokkos::Schedule<Kokkos::Dynamic>>( space, 0, rows ).set_chunk_size( 1 ),
        KOKKOS_LAMBDA( const int row ) {
            const int j = row % n1, k = row / n1;
            const double py = g1 + j * h, pz = three ? g2 + k * h : 0.0;
            // Bins overlapped by [p - R, p + R] on one axis, clipped to the bin grid (empty when outside).
            auto range = [&]( double v, double o, int m, int& lo, int& hi ) {
                const double a = ( v - R - o ) * inv, b = ( v + R - o ) * inv;
                lo = a < 0.0 ? 0 : static_cast<int>( a );
                hi = b >= m ? m - 1 : static_cast<int>( b );
                if ( b < 0.0 )
                    hi = -1;
            };
            int j0, j1, k0 = 0, k1 = 0;
            range( py, b1, m1, j0, j1 );
            if ( three )
                range( pz, b2, m2, k0, k1 );
            const double* const xs0 = &xs( 0, 0 );
            const double* const xs1 = &xs( 0, 1 );
            const double* const xs2 = &xs( 0, 2 );
            for ( int i = 0; i < n0; ++i )
            {
                const double px = g0 + i * h;
                int i0, i1;
                range( px, b0, m0, i0, i1 );
                double sum = 0.0;
                for ( int bk = k0; bk <= k1; ++bk )
                    for ( int bj = j0; bj <= j1; ++bj )
                    {
                        const int brow = m0 * ( bj + m1 * bk );
                        const int end = i1 >= i0 ? offsets( brow + i1 + 1 ) : 0;
                        for ( int q = i1 >= i0 ? offsets( brow + i0 ) : 0; q < end; ++q )
                        {
                            const double dx = xs0[q] - px, dy = xs1[q] - py, dz = xs2[q] - pz;
                            const double r2 = dx * dx + dy * dy + dz * dz;
                            if ( r2 < R2 )
                                sum += wendlandC2( math::sqrt( r2 ) * invR );
                        }
                    }
                c( i + n0 * static_cast<long>( row ) ) = norm * sum;
            }
        } );
}

} // namespace kmps::surface
