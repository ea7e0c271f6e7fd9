#pragma once
// Marching cubes (Lorensen & Cline 1987) in 3D and marching squares in 2D over a grid field, as Kokkos kernels:
// count -> scan -> emit, twice. First the grid edges the iso-level crosses: one vertex per crossed edge (shared by
// every cell around it), placed by linear interpolation, with the normal -grad f (central differences at the two
// nodes, interpolated). Then the cells: the pattern of inside corners (f > level) picks the triangles (segments)
// from the case table, which name their vertices by edge.
#include <kmps/KokkosCompat.hpp>
#include <kmps/surface/ColorField.hpp>
#include <kmps/surface/Mesh.hpp>
#include <kmps/surface/Tables.hpp>

#include <Kokkos_Core.hpp>

#include <stdexcept>

namespace kmps::surface
{

// A case table on the device.
template <class MemorySpace>
struct DeviceTable
{
    Kokkos::View<int*, MemorySpace> count;
    Kokkos::View<int* [CaseTable::max_entries], MemorySpace> edges;
};

template <class MemorySpace>
DeviceTable<MemorySpace> toDevice( const CaseTable& t )
{
    DeviceTable<MemorySpace> d{ Kokkos::View<int*, MemorySpace>( "kmps::surface::table_count", t.count.size() ),
                                Kokkos::View<int* [CaseTable::max_entries], MemorySpace>(
                                    "kmps::surface::table_edges", t.count.size() ) };
    auto count = Kokkos::create_mirror_view( d.count );
    auto edges = Kokkos::create_mirror_view( d.edges );
    for ( std::size_t p = 0; p < t.count.size(); ++p )
    {
        count( p ) = t.count[p];
        for ( int e = 0; e < CaseTable::max_entries; ++e )
            edges( p, e ) = t.edges[p][e];
    }
    Kokkos::deep_copy( d.count, count );
    Kokkos::deep_copy( d.edges, edges );
    return d;
}

// The iso-surface f = level of a field on `grid` (3D: triangles; 2D: segments), copied to the host.
template <class ExecutionSpace, class MemorySpace>
SurfaceMesh isoSurface( const ExecutionSpace& space, const Grid& grid, const Kokkos::View<double*, MemorySpace>& f,
                        const double level )
{
    ScopedRegion region( "kmps::surface::marching" );
    const int dim = grid.dim;
    const long nodes = grid.nodes();
    if ( dim * nodes > 2000000000L )
        throw std::runtime_error( "surface grid too large (" + std::to_string( nodes ) +
                                  " nodes): raise output.surface_spacing" );
    const int n0 = grid.n[0], n1 = grid.n[1], n2 = grid.n[2];
    const double g0 = grid.origin[0], g1 = grid.origin[1], g2 = grid.origin[2], h = grid.h;
    const double iso = level;
    const int nedges = static_cast<int>( dim * nodes );

    // 1. Crossed edges -> vertex numbers (edge e = dim * node + axis; -1 where not crossed).
    Kokkos::View<int*, MemorySpace> vertex_of(
        Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::surface::vertex_of_edge" ), nedges );
    auto crossed = KOKKOS_LAMBDA( const int e, int& a, int& next )->bool
    {
        const int node = e / dim;
        a = e - dim * node;
        const int i = node % n0, j = ( node / n0 ) % n1, k = node / ( n0 * n1 );
        if ( ( a == 0 && i + 1 >= n0 ) || ( a == 1 && j + 1 >= n1 ) || ( a == 2 && k + 1 >= n2 ) )
            return false;
        next = node + ( a == 0 ? 1 : a == 1 ? n0 : n0 * n1 );
        return ( f( node ) > iso ) != ( f( next ) > iso );
    };
    // By rows of nodes along x: a row's edges are consecutive (e = dim (i + n0 row) + a), so a scan over the rows,
    // each counting its own in order, numbers the vertices as a scan over the edges would, without the divisions
    // that take a node's (i, j, k) apart.
    const int node_rows = n1 * n2;
    int nvertices = 0;
    Kokkos::parallel_scan(
        "kmps::surface::marching::edge_scan", Kokkos::RangePolicy<ExecutionSpace>( space, 0, node_rows ),
        KOKKOS_LAMBDA( const int row, int& sum, const bool final ) {
            const int j = row % n1, k = row / n1;
            const bool up1 = j + 1 < n1, up2 = k + 1 < n2;
            const long first = long( n0 ) * row;
            for ( int i = 0; i < n0; ++i )
            {
                const long node = first + i;
                const bool in = f( node ) > iso;
                for ( int a = 0; a < dim; ++a )
                {
                    const bool has = a == 0 ? i + 1 < n0 : a == 1 ? up1 : up2;
                    const bool c = has && ( in != ( f( node + ( a == 0 ? 1 : a == 1 ? n0 : long( n0 ) * n1 ) ) > iso ) );
                    if ( final )
                        vertex_of( dim * node + a ) = c ? sum : -1;
                    sum += c ? 1 : 0;
                }
            }
        },
        nvertices );

    // 2. Vertices and normals.
    Kokkos::View<double* [3], MemorySpace> vx( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::surface::vertices" ),
                                               nvertices );
    Kokkos::View<double* [3], MemorySpace> vn( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::surface::normals" ),
                                               nvertices );
    Kokkos::parallel_for(
        "kmps::surface::marching::vertices", Kokkos::RangePolicy<ExecutionSpace>( space, 0, nedges ),
        KOKKOS_LAMBDA( const int e ) {
            const int v = vertex_of( e );
            if ( v < 0 )
                return;
            int a = 0, next = 0;
            crossed( e, a, next );
            const int node = e / dim;
            const double f0 = f( node ), f1 = f( next );
            const double t = ( iso - f0 ) / ( f1 - f0 );
            // grad f at a node by central differences (one-sided at the grid's faces).
            auto gradient = [&]( const int m, double g[3] ) {
                const int i = m % n0, j = ( m / n0 ) % n1, k = m / ( n0 * n1 );
                const int idx[3] = { i, j, k }, len[3] = { n0, n1, n2 }, stride[3] = { 1, n0, n0 * n1 };
                for ( int d = 0; d < 3; ++d )
                {
                    g[d] = 0.0;
                    if ( d >= dim )
                        continue;
                    const int lo = idx[d] > 0 ? m - stride[d] : m, hi = idx[d] + 1 < len[d] ? m + stride[d] : m;
                    const double span = ( ( idx[d] > 0 ) + ( idx[d] + 1 < len[d] ) ) * h;
                    g[d] = span > 0.0 ? ( f( hi ) - f( lo ) ) / span : 0.0;
                }
            };
            double ga[3], gb[3];
            gradient( node, ga );
            gradient( next, gb );
            const int i = node % n0, j = ( node / n0 ) % n1, k = node / ( n0 * n1 );
            const double p[3] = { g0 + i * h, g1 + j * h, dim == 3 ? g2 + k * h : 0.0 };
            double nrm[3], len2 = 0.0;
            for ( int d = 0; d < 3; ++d )
            {
                vx( v, d ) = p[d] + ( d == a ? t * h : 0.0 );
                nrm[d] = -( ( 1.0 - t ) * ga[d] + t * gb[d] );
                len2 += nrm[d] * nrm[d];
            }
            const double inv = len2 > 0.0 ? 1.0 / math::sqrt( len2 ) : 0.0;
            for ( int d = 0; d < 3; ++d )
                vn( v, d ) = nrm[d] * inv;
        } );

    // 3. Cells: pattern -> count -> scan -> emit.
    const auto table = toDevice<MemorySpace>( dim == 3 ? cubeTable() : squareTable() );
    const auto count = table.count;
    const auto edges = table.edges;
    const int per = dim == 3 ? 3 : 2;
    const int c0 = n0 - 1, c1 = n1 - 1;
    const int ncells = static_cast<int>( grid.cells() );
    const int corners = dim == 3 ? 8 : 4;
    Kokkos::View<int*, MemorySpace> first( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::surface::cell_first" ),
                                           ncells );
    Kokkos::View<unsigned char*, MemorySpace> pattern_of(
        Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::surface::cell_pattern" ), ncells );
    auto baseNode = KOKKOS_LAMBDA( const int cell )->int
    {
        const int i = cell % c0, j = ( cell / c0 ) % c1, k = cell / ( c0 * c1 );
        return i + n0 * ( j + n1 * k );
    };
    // By rows of cells along x, as the edges above.
    const int cell_rows = c1 * ( dim == 3 ? n2 - 1 : 1 );
    int ncells_out = 0;
    Kokkos::parallel_scan(
        "kmps::surface::marching::cell_scan", Kokkos::RangePolicy<ExecutionSpace>( space, 0, cell_rows ),
        KOKKOS_LAMBDA( const int row, int& sum, const bool final ) {
            const int j = row % c1, k = row / c1;
            const long base_row = long( n0 ) * ( j + long( n1 ) * k );
            for ( int i = 0; i < c0; ++i )
            {
                const long base = base_row + i;
                int pattern = 0;
                for ( int c = 0; c < corners; ++c )
                {
                    const long m = base + ( c & 1 ) + n0 * ( ( c >> 1 ) & 1 ) + long( n0 ) * n1 * ( ( c >> 2 ) & 1 );
                    pattern |= ( f( m ) > iso ? 1 : 0 ) << c;
                }
                const int cell = i + c0 * row;
                if ( final )
                {
                    first( cell ) = sum;
                    pattern_of( cell ) = static_cast<unsigned char>( pattern );
                }
                sum += count( pattern );
            }
        },
        ncells_out );
    Kokkos::View<int*, MemorySpace> cells( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::surface::cells" ),
                                           per * ncells_out );
    Kokkos::parallel_for(
        "kmps::surface::marching::cells", Kokkos::RangePolicy<ExecutionSpace>( space, 0, ncells ),
        KOKKOS_LAMBDA( const int cell ) {
            const int pattern = pattern_of( cell );
            const int m = count( pattern );
            if ( m == 0 )
                return;
            const int base = baseNode( cell );
            for ( int q = 0; q < per * m; ++q )
            {
                // Local edge 4 a + r starts at the corner whose coordinates after a are the bits of r.
                const int e = edges( pattern, q );
                const int a = e / 4, r = e % 4;
                int off[3] = { 0, 0, 0 };
                off[( a + 1 ) % 3] = r & 1;
                off[( a + 2 ) % 3] = r >> 1;
                const int node = base + off[0] + n0 * off[1] + n0 * n1 * off[2];
                cells( per * first( cell ) + q ) = vertex_of( dim * node + a );
            }
        } );

    SurfaceMesh mesh;
    mesh.dim = dim;
    mesh.level = level;
    mesh.spacing = h;
    auto hx = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), vx );
    auto hn = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), vn );
    auto hc = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), cells );
    mesh.vertices.resize( 3 * nvertices );
    mesh.normals.resize( 3 * nvertices );
    for ( int v = 0; v < nvertices; ++v )
        for ( int d = 0; d < 3; ++d )
        {
            mesh.vertices[3 * v + d] = hx( v, d );
            mesh.normals[3 * v + d] = hn( v, d );
        }
    mesh.cells.assign( hc.data(), hc.data() + hc.size() );
    return mesh;
}

} // namespace kmps::surface
