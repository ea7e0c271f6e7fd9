#pragma once
// Stage 1, neighbor search: a cell list (count -> scan -> fill) and from it a CSR list of the neighbors j != i
// with |r_j - r_i| < radius, each row sorted by index so that every sum over neighbors is taken in one order on
// every backend.
#include <kmps/Case.hpp>
#include <kmps/KokkosCompat.hpp>

namespace kmps
{

template <class MemorySpace>
struct NeighborList
{
    Kokkos::View<int*, MemorySpace> offsets;   // row i is neighbors(offsets(i) .. offsets(i+1)-1)
    Kokkos::View<int*, MemorySpace> neighbors;
    double radius = 0.0;
};

// Sorts a[begin, end) in place; rows arrive nearly sorted, for which insertion sort is linear.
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

    // Cells of side radius / cells_per_radius: the 5^d block around a particle holds ~40 % fewer candidates in 3D
    // than the 3^d block of cells of side radius. Particles outside `domain` are put into the nearest border
    // cell, which keeps the list exact (the clamp cannot separate two particles by more cells) at some cost.
    static constexpr int cells_per_radius = 2;
    NeighborSearch( const Box& domain, const int dim, const double radius )
        : _dim( dim )
        , _radius( radius )
    {
        for ( int d = 0; d < 3; ++d )
        {
            _lo[d] = domain.lo[d];
            _ncell[d] = d < dim ? std::max( 1, static_cast<int>( std::ceil( ( domain.hi[d] - domain.lo[d] ) *
                                                                           cells_per_radius / radius ) ) )
                                : 1;
        }
        const int ncells = _ncell[0] * _ncell[1] * _ncell[2];
        _cell_offsets = int_view( "kmps::neighbors::cell_offsets", ncells + 1 );
        _cell_cursor = int_view( "kmps::neighbors::cell_cursor", ncells );
    }

    double radius() const { return _radius; }
    int numCells() const { return _ncell[0] * _ncell[1] * _ncell[2]; }

    // The particles of cell c are cellParticles()(cellOffsets()(c) .. cellOffsets()(c+1)-1), in index order.
    const int_view& cellOffsets() const { return _cell_offsets; }
    const int_view& cellParticles() const { return _cell_particles; }

    void build( const ExecutionSpace& space, const position_view& x, const int n, NeighborList<MemorySpace>& list )
    {
        ScopedRegion region( "kmps::neighbors" );
        buildCells( space, x, n );
        buildList( space, x, n, list );
    }

    // The cell list alone, count -> scan -> fill, each cell sorted by particle index.
    void buildCells( const ExecutionSpace& space, const position_view& x, const int n )
    {
        if ( static_cast<int>( _cell_of.extent( 0 ) ) < n )
        {
            _cell_of = int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::neighbors::cell_of" ), n );
            _cell_particles =
                int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::neighbors::cell_particles" ), n );
        }
        const int ncells = numCells();
        auto cell_of = _cell_of;
        auto cursor = _cell_cursor;
        auto offsets = _cell_offsets;
        auto particles = _cell_particles;
        const double lo0 = _lo[0], lo1 = _lo[1], lo2 = _lo[2], h = _radius / cells_per_radius;
        const int n0 = _ncell[0], n1 = _ncell[1], n2 = _ncell[2];

        Kokkos::deep_copy( space, cursor, 0 );
        Kokkos::parallel_for(
            "kmps::neighbors::cell_count", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
            KOKKOS_LAMBDA( const int i ) {
                const int c = cellIndex( x( i, 0 ), lo0, h, n0 ) +
                              n0 * ( cellIndex( x( i, 1 ), lo1, h, n1 ) + n1 * cellIndex( x( i, 2 ), lo2, h, n2 ) );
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
        Kokkos::deep_copy( space, cursor, 0 );
        Kokkos::parallel_for(
            "kmps::neighbors::cell_fill", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
            KOKKOS_LAMBDA( const int i ) {
                const int c = cell_of( i );
                particles( offsets( c ) + Kokkos::atomic_fetch_add( &cursor( c ), 1 ) ) = i;
            } );
        // The atomic fill leaves each cell in a thread-dependent order; sorted, the cell list (and the reordering
        // taken from it) is the same on every run and every backend.
        Kokkos::parallel_for(
            "kmps::neighbors::cell_sort", Kokkos::RangePolicy<ExecutionSpace>( space, 0, ncells ),
            KOKKOS_LAMBDA( const int c ) { insertionSort( particles, offsets( c ), offsets( c + 1 ) ); } );
    }

    // The cell list as a kernel sees it.
    struct CellGrid
    {
        int_view cell_of, cell_offsets, particles;
        position_view x;
        int ncell[3];
        double r2max;

        // Visits the cells within cells_per_radius of particle i's in increasing cell index and calls f(j) for
        // each j != i with |r_j - r_i| < radius.
        template <class F>
        KOKKOS_INLINE_FUNCTION void forEachNeighbor( const int i, F&& f ) const
        {
            const int n0 = ncell[0], n1 = ncell[1], n2 = ncell[2];
            const int c = cell_of( i );
            const int cx = c % n0, cy = ( c / n0 ) % n1, cz = c / ( n0 * n1 );
            constexpr int m = cells_per_radius;
            for ( int kz = cz > m ? cz - m : 0; kz <= ( cz + m < n2 ? cz + m : n2 - 1 ); ++kz )
                for ( int ky = cy > m ? cy - m : 0; ky <= ( cy + m < n1 ? cy + m : n1 - 1 ); ++ky )
                {
                    // Cells cx-m..cx+m of one row are contiguous: one range of the cell list.
                    const int row = n0 * ( ky + n1 * kz );
                    const int first = cell_offsets( row + ( cx > m ? cx - m : 0 ) );
                    const int last = cell_offsets( row + ( cx + m < n0 ? cx + m : n0 - 1 ) + 1 );
                    for ( int s = first; s < last; ++s )
                    {
                        const int j = particles( s );
                        if ( j == i )
                            continue;
                        const double dx = x( j, 0 ) - x( i, 0 );
                        const double dy = x( j, 1 ) - x( i, 1 );
                        const double dz = x( j, 2 ) - x( i, 2 );
                        if ( dx * dx + dy * dy + dz * dz < r2max )
                            f( j );
                    }
                }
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
    // The CSR list from the cell list just built. (Public because nvcc refuses device lambdas in private member
    // functions.)
    void buildList( const ExecutionSpace& space, const position_view& x, const int n, NeighborList<MemorySpace>& list )
    {
        if ( static_cast<int>( list.offsets.extent( 0 ) ) != n + 1 )
            list.offsets = int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::neighbors::offsets" ),
                                     n + 1 );
        list.radius = _radius;
        auto offsets = list.offsets;
        const CellGrid grid{ _cell_of, _cell_offsets, _cell_particles, x, { _ncell[0], _ncell[1], _ncell[2] },
                             _radius * _radius };

        Kokkos::parallel_scan(
            "kmps::neighbors::count", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n + 1 ),
            KOKKOS_LAMBDA( const int i, int& sum, const bool final ) {
                int count = 0;
                if ( i < n )
                    grid.forEachNeighbor( i, [&]( int ) { ++count; } );
                if ( final )
                    offsets( i ) = sum;
                sum += count;
            } );
        int total = 0;
        Kokkos::deep_copy( total, Kokkos::subview( offsets, n ) );
        if ( static_cast<int>( list.neighbors.extent( 0 ) ) < total )
            list.neighbors = int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::neighbors::neighbors" ),
                                       total + total / 5 );
        auto neighbors = list.neighbors;
        Kokkos::parallel_for(
            "kmps::neighbors::fill", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ), KOKKOS_LAMBDA( const int i ) {
                int k = offsets( i );
                grid.forEachNeighbor( i, [&]( int j ) { neighbors( k++ ) = j; } );
                insertionSort( neighbors, offsets( i ), k );
            } );
    }

  private:
    int _dim;
    double _radius;
    double _lo[3];
    int _ncell[3];
    int_view _cell_offsets, _cell_cursor, _cell_of, _cell_particles;
};

} // namespace kmps
