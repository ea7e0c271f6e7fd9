#pragma once
// The case tables of marching cubes (Lorensen & Cline 1987) and marching squares, generated from the algorithm
// itself rather than typed in: for each of the 2^8 (2^4) inside/outside patterns of a cell's corners, the iso-line
// crosses every face along segments that cut off each run of inside corners (on a face with two diagonal inside
// corners, the two are kept apart: the same choice on both cells that share the face, so the surface has no
// cracks); the segments chain into closed loops on the cell's boundary, and each loop is fanned into triangles
// wound so that their normals point out of the inside region (towards lower field values).
//
// Corner c of a cell sits at offset (c & 1, c >> 1 & 1, c >> 2 & 1). Edge 4 a + r runs along axis a from the
// corner whose other two coordinates are the bits of r (axis (a + 1) % 3 in bit 0, (a + 2) % 3 in bit 1).
#include <array>
#include <stdexcept>
#include <vector>

namespace kmps::surface
{

struct CaseTable
{
    static constexpr int max_entries = 36; // up to 12 triangles (3D) or 2 segments (2D), 3 or 2 edges each
    int corners = 8;                       // 8 (cubes) or 4 (squares)
    int nodes_per_cell = 3;                // 3 (triangles) or 2 (segments)
    std::vector<int> count;                // cells (triangles or segments) per pattern
    std::vector<std::array<int, max_entries>> edges; // their edges, nodes_per_cell per cell
};

namespace detail
{

inline int cornerBit( const int c, const int axis ) { return ( c >> axis ) & 1; }

// The edge between two corners that differ along one axis.
inline int edgeBetween( const int c0, const int c1 )
{
    const int diff = c0 ^ c1;
    const int a = diff == 1 ? 0 : diff == 2 ? 1 : 2;
    const int base = c0 & c1;
    const int r = cornerBit( base, ( a + 1 ) % 3 ) | ( cornerBit( base, ( a + 2 ) % 3 ) << 1 );
    return 4 * a + r;
}

// The four corners of the face normal to `axis` on `side`, counter-clockwise seen from outside the cell.
inline std::array<int, 4> faceCorners( const int axis, const int side )
{
    const int b = ( axis + 1 ) % 3, c = ( axis + 2 ) % 3;
    const int s = side << axis;
    // (b, c) = (0,0), (1,0), (1,1), (0,1) turns counter-clockwise about +e_axis, since e_b x e_c = e_axis.
    std::array<int, 4> q{ s, s | ( 1 << b ), s | ( 1 << b ) | ( 1 << c ), s | ( 1 << c ) };
    if ( side == 0 )
        std::swap( q[1], q[3] );
    return q;
}

// Segments (from edge, to edge) on one face: each run of inside corners is cut off by a segment from the edge
// where the counter-clockwise walk leaves the inside to the edge where it entered; the inside lies to its left.
inline void faceSegments( const std::array<int, 4>& q, const int pattern, std::vector<std::array<int, 2>>& out )
{
    auto inside = [&]( int k ) { return ( pattern >> q[k & 3] ) & 1; };
    int entry = -1, first_exit = -1;
    for ( int k = 0; k < 4; ++k )
    {
        const int e = edgeBetween( q[k], q[( k + 1 ) & 3] );
        if ( !inside( k ) && inside( k + 1 ) )
            entry = e;
        else if ( inside( k ) && !inside( k + 1 ) )
        {
            if ( entry >= 0 )
                out.push_back( { e, entry } );
            else
                first_exit = e; // its run began before corner 0: paired with the last entry below
        }
    }
    if ( first_exit >= 0 )
        out.push_back( { first_exit, entry } );
}

} // namespace detail

// Marching cubes: triangles per pattern, edges listed counter-clockwise seen from outside the inside region.
inline const CaseTable& cubeTable()
{
    static const CaseTable table = [] {
        CaseTable t;
        t.corners = 8;
        t.nodes_per_cell = 3;
        t.count.assign( 256, 0 );
        t.edges.assign( 256, {} );
        for ( int pattern = 0; pattern < 256; ++pattern )
        {
            std::vector<std::array<int, 2>> segments;
            for ( int axis = 0; axis < 3; ++axis )
                for ( int side = 0; side < 2; ++side )
                    detail::faceSegments( detail::faceCorners( axis, side ), pattern, segments );
            // Each crossed edge starts exactly one segment and ends exactly one: chain them into loops.
            std::array<int, 12> next;
            next.fill( -1 );
            for ( const auto& s : segments )
            {
                if ( next[s[0]] != -1 )
                    throw std::logic_error( "marching cubes table: an edge starts two segments" );
                next[s[0]] = s[1];
            }
            std::array<bool, 12> used{};
            int n = 0;
            for ( const auto& s : segments )
            {
                if ( used[s[0]] )
                    continue;
                std::vector<int> loop;
                for ( int e = s[0]; !used[e]; e = next[e] )
                {
                    if ( e < 0 )
                        throw std::logic_error( "marching cubes table: an open loop" );
                    used[e] = true;
                    loop.push_back( e );
                }
                // The chain turns about the inside (its left, seen from outside the cell, is the inside corners):
                // reversed, the fan's normals point away from the inside.
                for ( std::size_t k = 1; k + 1 < loop.size(); ++k )
                {
                    if ( 3 * ( n + 1 ) > CaseTable::max_entries )
                        throw std::logic_error( "marching cubes table: too many triangles" );
                    t.edges[pattern][3 * n] = loop[0];
                    t.edges[pattern][3 * n + 1] = loop[k + 1];
                    t.edges[pattern][3 * n + 2] = loop[k];
                    ++n;
                }
            }
            t.count[pattern] = n;
        }
        return t;
    }();
    return table;
}

// Marching squares on the face z = 0 seen from +z: segments with the inside on their left, so that the outward
// normal is the direction turned clockwise. Corner c sits at (c & 1, c >> 1 & 1); edges are numbered as for the
// cube (edge 0: y = 0 along x, edge 1: y = 1 along x, edge 4: x = 0 along y, edge 6: x = 1 along y).
inline const CaseTable& squareTable()
{
    static const CaseTable table = [] {
        CaseTable t;
        t.corners = 4;
        t.nodes_per_cell = 2;
        t.count.assign( 16, 0 );
        t.edges.assign( 16, {} );
        for ( int pattern = 0; pattern < 16; ++pattern )
        {
            std::vector<std::array<int, 2>> segments;
            detail::faceSegments( { 0, 1, 3, 2 }, pattern, segments );
            t.count[pattern] = static_cast<int>( segments.size() );
            for ( std::size_t k = 0; k < segments.size(); ++k )
            {
                t.edges[pattern][2 * k] = segments[k][0];
                t.edges[pattern][2 * k + 1] = segments[k][1];
            }
        }
        return t;
    }();
    return table;
}

} // namespace kmps::surface
