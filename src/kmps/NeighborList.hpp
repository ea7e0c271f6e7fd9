#pragma once
// Stage 1, neighbor search: a cell list (count -> scan -> fill) and from it a CSR list of the neighbors j != i
// with |r_j - r_i| < radius. Each cell is sorted by index and a row visits the cells in a fixed order, so a row
// (and every sum over it) comes in one order on every backend and thread count; rows are not sorted further
// (sorting 300-400 neighbors per row in 3D cost a fifth of the step). The list is filled in one pass over the
// cells, into rows of a fixed capacity that are then packed into the CSR list (a count pass first would visit
// every candidate twice). Rows are built for the first `rows`
// particles only (the solver keeps fluid, then wall, then dummy particles, so that a stage asks for exactly the
// rows it needs); every particle is a candidate neighbor.
//
// A list built with a radius re + skin serves every use at radius re while no particle has moved by half the skin
// since it was built (verletListValid below): the extra pairs carry a zero weight, so the sums are those of an
// exact list (up to the order of the terms, which follows the cells at the time of the build).
#include <kmps/HugePages.hpp>
#include <kmps/io/Case.hpp>
#include <kmps/KokkosCompat.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

// The list fill by AVX-512 or by AVX2 where the build targets them (CPU builds for this machine: -march=native);
// elsewhere, and in device code, the scalar loop. All give the same rows.
#if defined( __AVX512F__ ) && defined( __AVX512VL__ ) && defined( __POPCNT__ ) && !defined( __CUDA_ARCH__ ) && \
    !defined( KMPS_NO_AVX512_FILL )
#define KMPS_FILL_AVX512 1
#else
#define KMPS_FILL_AVX512 0
#endif
#if !KMPS_FILL_AVX512 && defined( __AVX2__ ) && defined( __POPCNT__ ) && !defined( __CUDA_ARCH__ ) && \
    !defined( KMPS_NO_AVX2_FILL )
#define KMPS_FILL_AVX2 1
#else
#define KMPS_FILL_AVX2 0
#endif
#if KMPS_FILL_AVX512 || KMPS_FILL_AVX2
#include <immintrin.h>
#endif

namespace kmps
{

#if KMPS_FILL_AVX2
// For each 4-bit mask of candidates kept, their lanes (0-3) packed to the front, one per byte: the AVX2 fill's
// compress (AVX2 has no compress instruction).
inline constexpr unsigned int fill_lanes[16] = { 0x00000000u, 0x00000000u, 0x00000001u, 0x00000100u,
                                                 0x00000002u, 0x00000200u, 0x00000201u, 0x00020100u,
                                                 0x00000003u, 0x00000300u, 0x00000301u, 0x00030100u,
                                                 0x00000302u, 0x00030200u, 0x00030201u, 0x03020100u };
#endif

// The cell side a list is built from, for a list of radius R over particles of spacing l0. Where the fill takes
// candidates eight or four at a time (CPUs with AVX-512 or AVX2), cells as wide as the radius: a row then visits
// 3 (2D) or 9 (3D) long ranges of candidates, whose count (27 R^3 in 3D against 9.6 R^3 with cells of R / 4)
// costs less than the many short ranges of finer cells (3D dam break, both lists built every step: neighbor search
// 32 ms with cells of R / 4, 27 with R / 2, 20 with R; 2D paper case 0.40, 0.36, 0.31 ms; README, Performance).
// Elsewhere (GPUs: a thread a row, every candidate a load) cells of about l0 (up to R / 4), as before.
template <class MemorySpace>
double listCellSide( const double radius, const double l0 )
{
    constexpr bool vector_fill = ( KMPS_FILL_AVX512 || KMPS_FILL_AVX2 ) &&
                                 Kokkos::SpaceAccessibility<Kokkos::HostSpace, MemorySpace>::accessible;
    return vector_fill ? radius : l0;
}

template <class MemorySpace>
struct NeighborList
{
    Kokkos::View<int*, MemorySpace> offsets;   // row i is neighbors(offsets(i) .. offsets(i+1)-1)
    Kokkos::View<int*, MemorySpace> neighbors;
    double radius = 0.0;
    int rows = 0;
};

// Sorts a[begin, end) in place (the particles of one cell, a handful, nearly sorted: insertion sort is linear).
template <class View>
KOKKOS_INLINE_FUNCTION void insertionSort( const View& a, const int begin, const int end )
{
    for ( int k = begin + 1; k < end; ++k )
    {
        const auto v = a( k );
        int m = k - 1;
        while ( m >= begin && a( m ) > v )
        {
            a( m + 1 ) = a( m );
            --m;
        }
        a( m + 1 ) = v;
    }
}

template <class ExecutionSpace, class MemorySpace>
class NeighborSearch
{
  public:
    using int_view = Kokkos::View<int*, MemorySpace>;
    using position_view = Kokkos::View<double* [3], MemorySpace>;
    using double_view = Kokkos::View<double*, MemorySpace>;

    // Cells of side h = radius / m, m = cells_per_radius() from 1 to max_cells_per_radius. A row visits the cells
    // that can hold a point within the radius of some point of its own cell: in 3D 9.6 radius^3 of candidates at
    // m = 4, 15.6 at m = 2 and 27 at m = 1. Finer cells cost a fixed amount per cell and per row of cells, so m is
    // the largest that keeps the cells at least `min_cell` wide (the spacing: about one particle a cell); without
    // it m = 2. Particles outside `domain` are put into the nearest border cell, which keeps the list exact (the
    // clamp only moves a particle away from the cells it is compared with) at some cost.
    static constexpr int max_cells_per_radius = 4;
    static constexpr int stencil_width = 2 * max_cells_per_radius + 1;
    NeighborSearch( const Box& domain, const int dim, const double radius, const double min_cell = 0.0 )
        : _dim( dim )
        , _radius( radius )
        , _m( min_cell > 0.0 ? std::max( 1, std::min( max_cells_per_radius,
                                                     static_cast<int>( std::floor( radius / min_cell ) ) ) )
                             : 2 )
    {
        findReach( _m, _reach );
        _block_end[0] = _block_end[1] = _block_end[2] = std::numeric_limits<int>::max();
        for ( int d = 0; d < 3; ++d )
        {
            _lo[d] = domain.lo[d];
            _ncell[d] = d < dim ? std::max( 1, static_cast<int>( std::ceil( ( domain.hi[d] - domain.lo[d] ) *
                                                                           _m / radius ) ) )
                                : 1;
        }
        allocateCells();
    }

    // The particles fall into up to three blocks of consecutive indices, [0, ends[0]), [ends[0], ends[1]), ...,
    // each kept in cell order by the solver (fluid, wall, dummy). Each block has its own cells and a row visits
    // the blocks one after the other: its candidates then arrive in (nearly) increasing index order.
    // With `fixed_tail`, the caller promises that the particles after the first block never move (walls and
    // dummies): their cells are then built once, and later builds redo the first block's only.
    // With `same_fixed_positions`, the fixed blocks hold the particles they held at the positions they had (only
    // their indices moved, as when fluid particles are taken out): which cells they are near is kept.
    void setBlocks( const std::vector<int>& ends, const bool fixed_tail = false, const bool same_fixed_positions = false )
    {
        const int nblocks = std::max( 1, std::min( 3, static_cast<int>( ends.size() ) ) );
        _keep_near = same_fixed_positions && fixed_tail && _fixed_tail && _near_valid && nblocks == _nblocks;
        for ( int b = 0; b < 3; ++b )
            _block_end[b] = b < static_cast<int>( ends.size() ) ? ends[b] : std::numeric_limits<int>::max();
        _nblocks = nblocks;
        _fixed_tail = fixed_tail && _nblocks > 1;
        _tail_built_for = -1;
        allocateCells();
    }

    double radius() const { return _radius; }
    int cellsPerRadius() const { return _m; }
    std::size_t bytes() const
    {
        return sizeof( int ) * ( _cell_offsets.span() + _cell_cursor.span() + _cell_of.span() + _cell_particles.span() +
                                 _row_count.span() + _row_slots.span() ) +
               sizeof( double ) * _cell_x.span();
    }
    int numCells() const { return _nblocks * _ncell[0] * _ncell[1] * _ncell[2]; }

    // The cell of a point in one block, on the host (the order the solver keeps each block in).
    int cellOf( const double x, const double y, const double z ) const
    {
        const double h = _radius / _m;
        return cellIndex( x, _lo[0], h, _ncell[0] ) +
               _ncell[0] * ( cellIndex( y, _lo[1], h, _ncell[1] ) + _ncell[1] * cellIndex( z, _lo[2], h, _ncell[2] ) );
    }

    // The particles of cell c are cellParticles()(cellOffsets()(c) .. cellOffsets()(c+1)-1), in index order.
    const int_view& cellOffsets() const { return _cell_offsets; }
    const int_view& cellParticles() const { return _cell_particles; }

    // Rows for all n particles.
    void build( const ExecutionSpace& space, const position_view& x, const int n, NeighborList<MemorySpace>& list )
    {
        build( space, x, n, n, list );
    }

    // Rows for particles [0, rows), against all n, of the neighbors within `cutoff` (at most the radius the cells
    // were made for: the same cells, so a row holds the pairs of the full-radius row that are within the cutoff, in
    // the same order).
    void build( const ExecutionSpace& space, const position_view& x, const int n, const int rows,
                NeighborList<MemorySpace>& list, const double cutoff = 0.0 )
    {
        ScopedRegion region( "kmps::neighbors" );
        buildCells( space, x, n );
        buildList( space, x, rows, list, cutoff );
    }

    // The cell list alone, count -> scan -> fill, each cell sorted by particle index.
    void buildCells( const ExecutionSpace& space, const position_view& x, const int n )
    {
        if ( static_cast<int>( _cell_of.extent( 0 ) ) < n )
        {
            _cell_of = int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::neighbors::cell_of" ), n );
            _cell_particles =
                int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::neighbors::cell_particles" ), n );
            _cell_x = double_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::neighbors::cell_x" ), 3 * n );
            _tail_built_for = -1;
        }
        const int block_cells = _ncell[0] * _ncell[1] * _ncell[2];
        const int end0 = _block_end[0], end1 = _block_end[1];
        // Only the first block when the others are fixed and in place: it holds particles [0, end0) in offsets
        // [0, end0) of its cells, and the other blocks' offsets start after it, unchanged. That is also a build
        // for the first block's particles alone (the reordering's), which leaves the others' cells as they were.
        const bool first_only = _fixed_tail && _tail_built_for >= 0 && ( n == _tail_built_for || n == end0 );
        const int ncells = first_only ? block_cells : numCells();
        const int count_n = first_only ? end0 : n;
        if ( !first_only )
            _tail_built_for = _fixed_tail ? n : -1;
        auto cell_of = _cell_of;
        auto cursor = _cell_cursor;
        auto offsets = _cell_offsets;
        auto particles = _cell_particles;
        const double lo0 = _lo[0], lo1 = _lo[1], lo2 = _lo[2], h = _radius / _m;
        const int n0 = _ncell[0], n1 = _ncell[1], n2 = _ncell[2];

        const auto cursor_range = Kokkos::make_pair( 0, ncells );
        Kokkos::deep_copy( space, Kokkos::subview( cursor, cursor_range ), 0 );
        Kokkos::parallel_for(
            "kmps::neighbors::cell_count", Kokkos::RangePolicy<ExecutionSpace>( space, 0, count_n ),
            KOKKOS_LAMBDA( const int i ) {
                const int block = i < end0 ? 0 : ( i < end1 ? 1 : 2 );
                const int c = cellIndex( x( i, 0 ), lo0, h, n0 ) +
                              n0 * ( cellIndex( x( i, 1 ), lo1, h, n1 ) + n1 * cellIndex( x( i, 2 ), lo2, h, n2 ) ) +
                              block * block_cells;
                cell_of( i ) = c;
                Kokkos::atomic_add( &cursor( c ), 1 );
            } );
        Kokkos::parallel_scan(
            "kmps::neighbors::cell_scan", Kokkos::RangePolicy<ExecutionSpace>( space, 0, ncells + 1 ),
            KOKKOS_LAMBDA( const int c, int& sum, const bool final ) {
                const int count = c < ncells ? cursor( c ) : 0;
                if ( final )
                    offsets( c ) = sum;
                sum += count;
            } );
        Kokkos::deep_copy( space, Kokkos::subview( cursor, cursor_range ), 0 );
        Kokkos::parallel_for(
            "kmps::neighbors::cell_fill", Kokkos::RangePolicy<ExecutionSpace>( space, 0, count_n ),
            KOKKOS_LAMBDA( const int i ) {
                const int c = cell_of( i );
                particles( offsets( c ) + Kokkos::atomic_fetch_add( &cursor( c ), 1 ) ) = i;
            } );
        // The atomic fill leaves each cell in a thread-dependent order; sorted, the cell list (and the reordering
        // taken from it) is the same on every run and every backend.
        Kokkos::parallel_for(
            "kmps::neighbors::cell_sort", Kokkos::RangePolicy<ExecutionSpace>( space, 0, ncells ),
            KOKKOS_LAMBDA( const int c ) { insertionSort( particles, offsets( c ), offsets( c + 1 ) ); } );
        // The positions in cell order: a row then reads its candidates' positions as consecutive memory, one
        // range per row of cells, instead of gathering them through the particle indices.
        auto cell_x = _cell_x;
        const int stride = static_cast<int>( _cell_x.extent( 0 ) / 3 );
        Kokkos::parallel_for(
            "kmps::neighbors::cell_positions", Kokkos::RangePolicy<ExecutionSpace>( space, 0, count_n ),
            KOKKOS_LAMBDA( const int k ) {
                const int j = particles( k );
                for ( int a = 0; a < 3; ++a )
                    cell_x( a * stride + k ) = x( j, a );
            } );
        if ( !_fixed_tail )
            _near_valid = false;
        else if ( !first_only && !_keep_near )
            findNearFixed( space, x );
        _keep_near = false;
    }

    // The cell list as a kernel sees it.
    struct CellGrid
    {
        int_view cell_of, cell_offsets, particles;
        position_view x;      // by particle
        double_view cell_x;   // the same positions in cell order, by axis: x(particles(s), a) = cell_x(a * stride + s)
        int stride;
        int_view near; // near(b * block_cells + c): block b (> 0, fixed) has a particle in the stencil of cell c
        bool skip_far; // near is valid
        int ncell[3];
        int nblocks;
        double r2max;
        int m;
        int reach[stencil_width * stencil_width];

        // Visits the cells of block `block` in the stencil around cell c of a block (0 <= c < the cells of a block),
        // in increasing cell index, and calls range(first, last) for each non-empty row of cells: the candidates
        // are particles(first .. last-1), at cell_x(first .. last-1).
        template <class F>
        KOKKOS_INLINE_FUNCTION void forEachRangeInBlock( const int c, const int block, F&& range ) const
        {
            const int n0 = ncell[0], n1 = ncell[1], n2 = ncell[2];
            const int block_cells = n0 * n1 * n2;
            const int cx = c % n0, cy = ( c / n0 ) % n1, cz = c / ( n0 * n1 );
            for ( int kz = cz > m ? cz - m : 0; kz <= ( cz + m < n2 ? cz + m : n2 - 1 ); ++kz )
                for ( int ky = cy > m ? cy - m : 0; ky <= ( cy + m < n1 ? cy + m : n1 - 1 ); ++ky )
                {
                    const int mx = reach[( ky - cy + m ) + stencil_width * ( kz - cz + m )];
                    if ( mx < 0 )
                        continue;
                    // Cells cx-mx..cx+mx of one row are contiguous: one range of the cell list.
                    const int row = n0 * ( ky + n1 * kz ) + block * block_cells;
                    const int first = cell_offsets( row + ( cx > mx ? cx - mx : 0 ) );
                    const int last = cell_offsets( row + ( cx + mx < n0 ? cx + mx : n0 - 1 ) + 1 );
                    if ( first < last )
                        range( first, last );
                }
        }

        // The rows of cells around particle i's, block after block. A block of particles that never move (walls,
        // dummies) is skipped where none of its particles is in the stencil (`near`, found once): the same
        // candidates in the same order, without the empty rows that make up most of an interior particle's.
        template <class F>
        KOKKOS_INLINE_FUNCTION void forEachRange( const int i, F&& range ) const
        {
            const int block_cells = ncell[0] * ncell[1] * ncell[2];
            const int c = cell_of( i ) % block_cells;
            for ( int block = 0; block < nblocks; ++block )
                if ( block == 0 || !skip_far || near( block * block_cells + c ) )
                    forEachRangeInBlock( c, block, range );
        }

        // The number of j != i with |r_j - r_i| < radius.
        KOKKOS_INLINE_FUNCTION int countNeighbors( const int i ) const
        {
            const double xi = x( i, 0 ), yi = x( i, 1 ), zi = x( i, 2 );
            const double r2 = r2max;
            int count = 0;
            forEachRange( i, [&]( const int first, const int last ) {
                const double* const px = cell_x.data();
                const double* const py = px + stride;
                const double* const pz = py + stride;
                int c = 0;
                for ( int s = first; s < last; ++s )
                {
                    const double dx = px[s] - xi, dy = py[s] - yi, dz = pz[s] - zi;
                    c += ( particles( s ) != i ) & ( dx * dx + dy * dy + dz * dz < r2 );
                }
                count += c;
            } );
            return count;
        }

        // Writes the neighbors of i, in the order the ranges and cells come, into row[0 .. capacity-1] and returns
        // their number (also when it exceeds the capacity: the row is then incomplete). Branch-free: every
        // candidate is written at the next free slot (the last one once the row is full), and the slot advances
        // only for a neighbor. The counter is a local of the range loop, so that it stays in a register.
        KOKKOS_INLINE_FUNCTION int fillRow( const int i, int* const row, const int capacity ) const
        {
            const double xi = x( i, 0 ), yi = x( i, 1 ), zi = x( i, 2 );
            const double r2 = r2max;
            const int* const cell_particles = particles.data();
            const double* const px = cell_x.data();
            const double* const py = px + stride;
            const double* const pz = py + stride;
            int count = 0;
            forEachRange( i, [&]( const int first, const int last ) {
                int c = count;
                int s = first;
#if KMPS_FILL_AVX512
                // Eight candidates at a time: their distances as the scalar loop forms them (the same products and
                // sums, so the same tests), the neighbors compressed to the front and stored at the next free
                // slot, while eight slots are left in the row (the store writes all eight).
                const __m512d vxi = _mm512_set1_pd( xi ), vyi = _mm512_set1_pd( yi ), vzi = _mm512_set1_pd( zi );
                const __m512d vr2 = _mm512_set1_pd( r2 );
                const __m256i vi = _mm256_set1_epi32( i );
                while ( s < last && c + 8 <= capacity )
                {
                    const int len = last - s < 8 ? last - s : 8;
                    const __mmask8 valid = static_cast<__mmask8>( ( 1u << len ) - 1u );
                    const __m512d dx = _mm512_sub_pd( _mm512_maskz_loadu_pd( valid, px + s ), vxi );
                    const __m512d dy = _mm512_sub_pd( _mm512_maskz_loadu_pd( valid, py + s ), vyi );
                    const __m512d dz = _mm512_sub_pd( _mm512_maskz_loadu_pd( valid, pz + s ), vzi );
                    const __m512d d2 = _mm512_add_pd( _mm512_add_pd( _mm512_mul_pd( dx, dx ), _mm512_mul_pd( dy, dy ) ),
                                                      _mm512_mul_pd( dz, dz ) );
                    const __m256i j = _mm256_maskz_loadu_epi32( valid, cell_particles + s );
                    const __mmask8 within = _mm512_mask_cmp_pd_mask( valid, d2, vr2, _CMP_LT_OQ ) &
                                            _mm256_mask_cmpneq_epi32_mask( valid, j, vi );
                    _mm256_storeu_si256( reinterpret_cast<__m256i*>( row + c ), _mm256_maskz_compress_epi32( within, j ) );
                    c += _mm_popcnt_u32( within );
                    s += len;
                }
#endif
#if KMPS_FILL_AVX2
                // Four candidates at a time, as the AVX-512 loop above takes eight: the lanes past the range are
                // not loaded and not kept; the neighbors are packed to the front by a permutation.
                const __m256d vxi = _mm256_set1_pd( xi ), vyi = _mm256_set1_pd( yi ), vzi = _mm256_set1_pd( zi );
                const __m256d vr2 = _mm256_set1_pd( r2 );
                const __m128i vi = _mm_set1_epi32( i );
                const __m256i lane64 = _mm256_setr_epi64x( 0, 1, 2, 3 );
                const __m128i lane32 = _mm_setr_epi32( 0, 1, 2, 3 );
                while ( s < last && c + 4 <= capacity )
                {
                    const int len = last - s < 4 ? last - s : 4;
                    const __m256i load64 = _mm256_cmpgt_epi64( _mm256_set1_epi64x( len ), lane64 );
                    const __m128i load32 = _mm_cmpgt_epi32( _mm_set1_epi32( len ), lane32 );
                    const __m256d dx = _mm256_sub_pd( _mm256_maskload_pd( px + s, load64 ), vxi );
                    const __m256d dy = _mm256_sub_pd( _mm256_maskload_pd( py + s, load64 ), vyi );
                    const __m256d dz = _mm256_sub_pd( _mm256_maskload_pd( pz + s, load64 ), vzi );
                    const __m256d d2 = _mm256_add_pd( _mm256_add_pd( _mm256_mul_pd( dx, dx ), _mm256_mul_pd( dy, dy ) ),
                                                      _mm256_mul_pd( dz, dz ) );
                    const __m128i j = _mm_maskload_epi32( cell_particles + s, load32 );
                    const int within = _mm256_movemask_pd( _mm256_cmp_pd( d2, vr2, _CMP_LT_OQ ) ) &
                                       ~_mm_movemask_ps( _mm_castsi128_ps( _mm_cmpeq_epi32( j, vi ) ) ) &
                                       ( ( 1 << len ) - 1 );
                    const __m128i lanes = _mm_cvtepu8_epi32( _mm_cvtsi32_si128( static_cast<int>( fill_lanes[within] ) ) );
                    _mm_storeu_si128( reinterpret_cast<__m128i*>( row + c ),
                                      _mm_castps_si128( _mm_permutevar_ps( _mm_castsi128_ps( j ), lanes ) ) );
                    c += _mm_popcnt_u32( static_cast<unsigned int>( within ) );
                    s += len;
                }
#endif
                if ( c + ( last - s ) <= capacity ) // the rest fits: no clamp per candidate
                    for ( ; s < last; ++s )
                    {
                        const int j = cell_particles[s];
                        const double dx = px[s] - xi, dy = py[s] - yi, dz = pz[s] - zi;
                        row[c] = j;
                        c += ( j != i ) & ( dx * dx + dy * dy + dz * dz < r2 );
                    }
                else
                    for ( ; s < last; ++s )
                    {
                        const int j = cell_particles[s];
                        const double dx = px[s] - xi, dy = py[s] - yi, dz = pz[s] - zi;
                        row[c < capacity ? c : capacity - 1] = j;
                        c += ( j != i ) & ( dx * dx + dy * dy + dz * dz < r2 );
                    }
                count = c;
            } );
            return count;
        }
    };

    KOKKOS_INLINE_FUNCTION
    static int cellIndex( const double x, const double lo, const double h, const int ncell )
    {
        const double s = ( x - lo ) / h;
        if ( !( s >= 0.0 ) ) // also catches NaN
            return 0;
        const int c = static_cast<int>( s );
        return c < ncell ? c : ncell - 1;
    }

  public:
    // The CSR list from the cell list just built: one pass fills rows of `_row_capacity` slots and counts every
    // neighbor (also those past the capacity, which then grows and the pass is repeated, rarely); a scan packs the
    // rows into the list. The first build counts first, to size the rows. (Public because nvcc refuses device
    // lambdas in private member functions.)
    void buildList( const ExecutionSpace& space, const position_view& x, const int n, NeighborList<MemorySpace>& list,
                    const double cutoff = 0.0 )
    {
        const double radius = cutoff > 0.0 && cutoff < _radius ? cutoff : _radius;
        if ( static_cast<int>( list.offsets.extent( 0 ) ) < n + 1 )
            list.offsets = int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::neighbors::offsets" ),
                                     n + 1 );
        if ( static_cast<int>( _row_count.extent( 0 ) ) < n )
            _row_count = int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::neighbors::row_count" ), n );
        list.radius = radius;
        list.rows = n;
        CellGrid grid = cellGrid( x );
        if ( radius < _radius ) // a shorter cutoff: the pairs within it, from the rows of cells it can reach
        {
            grid.r2max = radius * radius;
            findReach( _m * radius / _radius, grid.reach );
        }
        auto count = _row_count;
        if ( n == 0 ) // no rows (a rank that holds no fluid): an empty list
        {
            Kokkos::deep_copy( space, Kokkos::subview( list.offsets, 0 ), 0 );
            return;
        }

        if ( _row_capacity == 0 )
        {
            int most = 0;
            Kokkos::parallel_reduce(
                "kmps::neighbors::count", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
                KOKKOS_LAMBDA( const int i, int& m ) {
                    const int c = grid.countNeighbors( i );
                    if ( c > m )
                        m = c;
                },
                Kokkos::Max<int>( most ) );
            growRows( most );
        }
        for ( ;; )
        {
            if ( _row_slots.extent( 0 ) < static_cast<std::size_t>( n ) * _row_capacity )
                _row_slots = int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::neighbors::row_slots" ),
                                       static_cast<std::size_t>( n ) * _row_capacity );
            auto slots = _row_slots;
            const std::size_t capacity = _row_capacity;
            int most = 0;
            Kokkos::parallel_reduce(
                "kmps::neighbors::fill", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
                KOKKOS_LAMBDA( const int i, int& m ) {
                    const int c = grid.fillRow( i, &slots( i * capacity ), static_cast<int>( capacity ) );
                    count( i ) = c;
                    if ( c > m )
                        m = c;
                },
                Kokkos::Max<int>( most ) );
            // A full row may have had its last slot overwritten by a later candidate: full is too small.
            if ( most < _row_capacity )
                break;
            growRows( most );
        }

        auto offsets = list.offsets;
        Kokkos::parallel_scan(
            "kmps::neighbors::offsets", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n + 1 ),
            KOKKOS_LAMBDA( const int i, int& sum, const bool final ) {
                const int c = i < n ? count( i ) : 0;
                if ( final )
                    offsets( i ) = sum;
                sum += c;
            } );
        int total = 0;
        Kokkos::deep_copy( total, Kokkos::subview( offsets, n ) );
        if ( static_cast<int>( list.neighbors.extent( 0 ) ) < total )
        {
            list.neighbors = int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::neighbors::neighbors" ),
                                       total + total / 5 );
            adviseHugePages( list.neighbors );
        }
        auto neighbors = list.neighbors;
        auto slots = _row_slots;
        const std::size_t capacity = _row_capacity;
        Kokkos::parallel_for(
            "kmps::neighbors::pack", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ), KOKKOS_LAMBDA( const int i ) {
                // Locals and raw pointers: the stores cannot then alias the loop's bound, and the copy vectorizes.
                const int length = count( i );
                int* const to = &neighbors( offsets( i ) );
                const int* const from = &slots( i * capacity );
                for ( int k = 0; k < length; ++k )
                    to[k] = from[k];
            } );
    }

    // The cell list built last, as a kernel sees it (x: the positions it was built from).
    CellGrid cellGrid( const position_view& x ) const
    {
        CellGrid grid{ _cell_of, _cell_offsets, _cell_particles, x, _cell_x, static_cast<int>( _cell_x.extent( 0 ) / 3 ),
                       _near, _near_valid, { _ncell[0], _ncell[1], _ncell[2] }, _nblocks, _radius * _radius, _m, {} };
        for ( int k = 0; k < stencil_width * stencil_width; ++k )
            grid.reach[k] = _reach[k];
        return grid;
    }

    // Which cells have a particle of the fixed blocks in their stencil, after a build of every block.
    void findNearFixed( const ExecutionSpace& space, const position_view& x )
    {
        _near_valid = false;
        const int block_cells = _ncell[0] * _ncell[1] * _ncell[2];
        if ( static_cast<int>( _near.extent( 0 ) ) < numCells() )
            _near = int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::neighbors::near" ), numCells() );
        const CellGrid grid = cellGrid( x );
        const auto near = _near;
        const int nblocks = _nblocks;
        Kokkos::parallel_for(
            "kmps::neighbors::near_fixed", Kokkos::RangePolicy<ExecutionSpace>( space, 0, block_cells ),
            KOKKOS_LAMBDA( const int c ) {
                for ( int b = 1; b < nblocks; ++b )
                {
                    int any = 0;
                    grid.forEachRangeInBlock( c, b, [&]( int, int ) { any = 1; } );
                    near( b * block_cells + c ) = any;
                }
            } );
        _near_valid = true;
    }

  private:
    // The reach along x of the row of cells at offsets (dy, dz): the largest |dx| for which two points of cells 0
    // and (dx, dy, dz) can be closer than `cells` cell sides (their gap is max(|d| - 1, 0) h per axis), or -1. The
    // border case gap = that distance is kept, so that a round-off in the cell index cannot lose a pair.
    void findReach( const double cells, int* const reach_of_row ) const
    {
        const int m = _m;
        for ( int k = 0; k < stencil_width * stencil_width; ++k )
            reach_of_row[k] = -1;
        for ( int dz = -m; dz <= m; ++dz )
            for ( int dy = -m; dy <= m; ++dy )
            {
                const int gy = std::max( std::abs( dy ) - 1, 0 ), gz = std::max( std::abs( dz ) - 1, 0 );
                int reach = -1;
                for ( int dx = 0; dx <= m; ++dx )
                {
                    const int gx = std::max( dx - 1, 0 );
                    if ( gx * gx + gy * gy + gz * gz <= cells * cells )
                        reach = dx;
                }
                reach_of_row[( dy + m ) + stencil_width * ( dz + m )] = reach;
            }
    }

    // Room for the largest row seen and an eighth more, so that a list slowly filling up is not rebuilt twice.
    void growRows( const int most ) { _row_capacity = std::max( _row_capacity, most + most / 8 + 8 ); }

    void allocateCells()
    {
        const int ncells = numCells();
        _cell_offsets = int_view( "kmps::neighbors::cell_offsets", ncells + 1 );
        _cell_cursor = int_view( "kmps::neighbors::cell_cursor", ncells );
    }

    int _dim;
    double _radius;
    int _m;
    double _lo[3];
    int _ncell[3];
    int _block_end[3];
    int _nblocks = 1;
    int _reach[stencil_width * stencil_width];
    int _row_capacity = 0;
    bool _fixed_tail = false;
    int _tail_built_for = -1; // the particle count the fixed blocks' cells were built for, or -1
    int_view _cell_offsets, _cell_cursor, _cell_of, _cell_particles, _row_count, _row_slots;
    double_view _cell_x;
    int_view _near;
    bool _near_valid = false;
    bool _keep_near = false; // the next full build keeps `_near` (setBlocks with same_fixed_positions)
};

// The skin for a list of radius re used once a step, where the fastest particle moves `step` a step: the list
// lasts some skin / (2 step) steps, and a build and a use cost about alike (both visit the row's pairs; a skin makes
// both f = ((re + skin) / re)^dim times dearer), so the skin pays where it is expected to serve more than
// f / (2 - f) steps, the break-even. Elsewhere (a 2D dam break after its first steps, a 3D one after the impact)
// 0: the list is built at re itself, and again at each use. Only when lists are built moves: the sums are those
// of an exact list either way.
inline double skinThatPays( const double skin, const double re, const int dim, const double step )
{
    if ( !( skin > 0.0 ) )
        return 0.0;
    if ( !( step > 0.0 ) ) // nothing moves: the list lasts
        return skin;
    const double f = std::pow( ( re + skin ) / re, dim );
    return f < 2.0 && skin / ( 2.0 * step ) > f / ( 2.0 - f ) ? skin : 0.0;
}

// The largest displacement of particles [0, n) between two position sets: a Verlet list built at x_ref with a
// skin s serves positions x while 2 * maxDisplacement(x, x_ref) < s.
template <class ExecutionSpace, class MemorySpace>
double maxDisplacement( const ExecutionSpace& space, const Kokkos::View<double* [3], MemorySpace>& x,
                        const Kokkos::View<double* [3], MemorySpace>& x_ref, const int n )
{
    double d2max = 0.0;
    Kokkos::parallel_reduce(
        "kmps::neighbors::max_displacement", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
        KOKKOS_LAMBDA( const int i, double& m ) {
            const double dx = x( i, 0 ) - x_ref( i, 0 ), dy = x( i, 1 ) - x_ref( i, 1 ), dz = x( i, 2 ) - x_ref( i, 2 );
            const double d2 = dx * dx + dy * dy + dz * dz;
            // NaN must force a rebuild (and the blow-up check will report it).
            const double v = d2 == d2 ? d2 : 1.0e300;
            if ( v > m )
                m = v;
        },
        Kokkos::Max<double>( d2max ) );
    return std::sqrt( d2max );
}

// Whether a list with skin `skin` built at x_ref still holds every pair within its radius minus the skin. A skin of
// zero asks for a rebuild whenever anything moved.
inline bool verletListValid( const double max_displacement, const double skin )
{
    return max_displacement == 0.0 || 2.0 * max_displacement < skin;
}

} // namespace kmps
