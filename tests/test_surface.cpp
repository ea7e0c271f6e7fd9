// The free surface: marching cubes on an analytic sphere, marching squares on a circle (closed, oriented, the
// right area / volume / length), and the colour field of a block of particles; the same bits on every backend.
#include <kmps/surface/ColorField.hpp>
#include <kmps/surface/MarchingCubes.hpp>
#include <kmps/surface/Surface.hpp>

#include "Harness.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <type_traits>
#include <utility>

using namespace kmps;

namespace
{
const double pi = 3.14159265358979323846;

// A grid of n nodes per axis over [-L, L]^dim, with f = level + (R - |x|): the iso-surface is the sphere (circle)
// of radius R.
template <class ExecutionSpace>
SurfaceMesh ball( const int dim, const int n, const double L, const double R )
{
    surface::Grid grid;
    grid.dim = dim;
    grid.h = 2.0 * L / ( n - 1 );
    for ( int d = 0; d < 3; ++d )
    {
        grid.origin[d] = d < dim ? -L : 0.0;
        grid.n[d] = d < dim ? n : 1;
    }
    Kokkos::View<double*, test::Memory<ExecutionSpace>> f( "f", grid.nodes() );
    auto hf = Kokkos::create_mirror_view( f );
    for ( long m = 0; m < grid.nodes(); ++m )
    {
        const long i = m % n, j = ( m / n ) % n, k = m / ( long( n ) * n );
        const double x = -L + i * grid.h, y = -L + j * grid.h, z = dim == 3 ? -L + k * grid.h : 0.0;
        hf( m ) = 0.5 + ( R - std::sqrt( x * x + y * y + z * z ) );
    }
    Kokkos::deep_copy( f, hf );
    return surface::isoSurface( ExecutionSpace(), grid, f, 0.5 );
}

struct Measures
{
    double area = 0.0, volume = 0.0;
};

Measures measure( const SurfaceMesh& m )
{
    Measures out;
    const auto& v = m.vertices;
    for ( int t = 0; t < m.numCells(); ++t )
    {
        const double* a = &v[3 * m.cells[3 * t]];
        const double* b = &v[3 * m.cells[3 * t + 1]];
        const double* c = &v[3 * m.cells[3 * t + 2]];
        const double u[3] = { b[0] - a[0], b[1] - a[1], b[2] - a[2] };
        const double w[3] = { c[0] - a[0], c[1] - a[1], c[2] - a[2] };
        const double n[3] = { u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0] };
        out.area += 0.5 * std::sqrt( n[0] * n[0] + n[1] * n[1] + n[2] * n[2] );
        // Divergence theorem: positive when the triangles face outwards.
        out.volume += ( a[0] * ( b[1] * c[2] - b[2] * c[1] ) - a[1] * ( b[0] * c[2] - b[2] * c[0] ) +
                        a[2] * ( b[0] * c[1] - b[1] * c[0] ) ) /
                      6.0;
    }
    return out;
}

// Closed and consistently oriented: every directed edge once, and its reverse once (3D triangles); every vertex
// the start of one segment and the end of one (2D).
void expectClosedOriented( const SurfaceMesh& m )
{
    std::map<std::pair<int, int>, int> directed;
    const int per = m.nodesPerCell();
    for ( int t = 0; t < m.numCells(); ++t )
    {
        if ( per == 2 )
            ++directed[{ m.cells[2 * t], m.cells[2 * t + 1] }];
        else
            for ( int k = 0; k < 3; ++k )
                ++directed[{ m.cells[3 * t + k], m.cells[3 * t + ( k + 1 ) % 3] }];
    }
    int bad = 0;
    if ( per == 3 )
        for ( const auto& [e, count] : directed )
            bad += count != 1 || directed.count( { e.second, e.first } ) != 1 ||
                   directed.at( { e.second, e.first } ) != 1;
    else
    {
        std::vector<int> starts( m.numVertices(), 0 ), ends( m.numVertices(), 0 );
        for ( const auto& [e, count] : directed )
        {
            starts[e.first] += count;
            ends[e.second] += count;
        }
        for ( int v = 0; v < m.numVertices(); ++v )
            bad += starts[v] != 1 || ends[v] != 1;
    }
    EXPECT_EQ( bad, 0 ) << "edges (3D) or vertices (2D) not shared exactly twice, consistently";
}

template <class A>
void expectSameMesh( const SurfaceMesh& a, const A& b )
{
    ASSERT_EQ( a.vertices.size(), b.vertices.size() );
    ASSERT_EQ( a.cells, b.cells );
    int differ = 0;
    for ( std::size_t k = 0; k < a.vertices.size(); ++k )
        differ += a.vertices[k] != b.vertices[k] || a.normals[k] != b.normals[k];
    EXPECT_EQ( differ, 0 ) << "vertices or normals differ from the Serial backend's";
}

} // namespace

template <class ExecutionSpace>
class Surface : public ::testing::Test
{
};
TYPED_TEST_SUITE( Surface, test::Backends, test::BackendName );

// A sphere of radius 1 on a 64^3 grid over [-1.5, 1.5]^3: area 4 pi R^2 and volume 4/3 pi R^3 within 1 %, closed
// and oriented, outward normals, and the same bits as the Serial backend.
TYPED_TEST( Surface, MarchingCubesSphere )
{
    const double R = 1.0;
    const SurfaceMesh m = ball<TypeParam>( 3, 64, 1.5, R );
    ASSERT_GT( m.numCells(), 1000 );
    const Measures s = measure( m );
    EXPECT_NEAR( s.area / ( 4.0 * pi * R * R ), 1.0, 0.01 ) << "area " << s.area;
    EXPECT_NEAR( s.volume / ( 4.0 / 3.0 * pi * R * R * R ), 1.0, 0.01 ) << "volume " << s.volume;
    std::printf( "sphere, 64^3: %d triangles, area %+.3f %%, volume %+.3f %%\n", m.numCells(),
                 100 * ( s.area / ( 4.0 * pi * R * R ) - 1 ), 100 * ( s.volume / ( 4.0 / 3.0 * pi * R * R * R ) - 1 ) );
    expectClosedOriented( m );
    double worst = 1.0;
    for ( int v = 0; v < m.numVertices(); ++v )
    {
        const double* x = &m.vertices[3 * v];
        const double* n = &m.normals[3 * v];
        worst = std::min( worst, ( x[0] * n[0] + x[1] * n[1] + x[2] * n[2] ) /
                                     std::sqrt( x[0] * x[0] + x[1] * x[1] + x[2] * x[2] ) );
    }
    EXPECT_GT( worst, 0.99 ) << "normals point out of the sphere";
#ifdef KOKKOS_ENABLE_SERIAL
    expectSameMesh( m, ball<Kokkos::Serial>( 3, 64, 1.5, R ) );
#endif
}

// A circle of radius 1 on a 64^2 grid: length 2 pi R and enclosed area pi R^2 (shoelace, positive: the water on
// the left) within 1 %, every vertex on two segments.
TYPED_TEST( Surface, MarchingSquaresCircle )
{
    const double R = 1.0;
    const SurfaceMesh m = ball<TypeParam>( 2, 64, 1.5, R );
    ASSERT_GT( m.numCells(), 100 );
    double length = 0.0, area = 0.0;
    for ( int s = 0; s < m.numCells(); ++s )
    {
        const double* a = &m.vertices[3 * m.cells[2 * s]];
        const double* b = &m.vertices[3 * m.cells[2 * s + 1]];
        length += std::hypot( b[0] - a[0], b[1] - a[1] );
        area += 0.5 * ( a[0] * b[1] - a[1] * b[0] );
    }
    std::printf( "circle, 64^2: %d segments, length %+.3f %%, area %+.3f %%\n", m.numCells(),
                 100 * ( length / ( 2.0 * pi * R ) - 1 ), 100 * ( area / ( pi * R * R ) - 1 ) );
    EXPECT_NEAR( length / ( 2.0 * pi * R ), 1.0, 0.01 ) << "length " << length;
    EXPECT_NEAR( area / ( pi * R * R ), 1.0, 0.01 ) << "area " << area;
    expectClosedOriented( m );
#ifdef KOKKOS_ENABLE_SERIAL
    expectSameMesh( m, ball<Kokkos::Serial>( 2, 64, 1.5, R ) );
#endif
}

// Particles filling a 12 x 12 x 12 block: c within 3 % of 1 at the centre, the surface closed around about the
// block's volume (its edges and corners rounded by the kernel), every backend the same as Serial.
TYPED_TEST( Surface, BlockOfParticles )
{
    const double l0 = 0.01;
    for ( const int dim : { 2, 3 } )
    {
        const int n = 12;
        const HostParticles h = test::lattice( dim, n, l0 );
        SurfaceParams p{ dim, l0, l0 / 2, 2 * l0, 0.5 };
        const SurfaceMesh m = createSurfaceExtractor( test::backendName<TypeParam>(), p )->extract( h );
        ASSERT_GT( m.numCells(), 0 );
        expectClosedOriented( m );
        const double side = n * l0;
        if ( dim == 3 )
        {
            std::printf( "block 12^3: volume %+.2f %%\n", 100 * ( measure( m ).volume / ( side * side * side ) - 1 ) );
            EXPECT_NEAR( measure( m ).volume / ( side * side * side ), 1.0, 0.05 );
        }
        else
        {
            double area = 0.0;
            for ( int s = 0; s < m.numCells(); ++s )
            {
                const double* a = &m.vertices[3 * m.cells[2 * s]];
                const double* b = &m.vertices[3 * m.cells[2 * s + 1]];
                area += 0.5 * ( a[0] * b[1] - a[1] * b[0] );
            }
            std::printf( "block 12^2: area %+.2f %%\n", 100 * ( area / ( side * side ) - 1 ) );
            EXPECT_NEAR( area / ( side * side ), 1.0, 0.03 );
        }
        // The colour field at the block's centre.
        surface::Grid g;
        g.dim = dim;
        g.h = l0;
        for ( int d = 0; d < dim; ++d )
            g.origin[d] = 0.5 * side;
        using Mem = test::Memory<TypeParam>;
        auto x = toDevice<Mem>( h ).x;
        surface::Bins<Mem> bins;
        bins.size = l0;
        for ( int d = 0; d < dim; ++d )
            bins.n[d] = n;
        surface::binParticles( TypeParam(), x, h.size(), bins );
        Kokkos::View<double*, Mem> c( "c", 1 );
        surface::colorField( TypeParam(), g, x, bins, 2 * l0, surface::colorNormalization( dim, l0, 2 * l0 ), c );
        EXPECT_NEAR( test::toHostView( c )( 0 ), 1.0, 0.03 ) << dim << "D";
#ifdef KOKKOS_ENABLE_SERIAL
        expectSameMesh( m, createSurfaceExtractor( "serial", p )->extract( h ) );
#endif
    }
}

// The colour field of a disordered cloud (300 particles in a box, binned over the box as the extractor bins them)
// at every node of a grid that reaches a kernel radius and more beyond the particles on every side, against the sum over all particles node by node: the bins and rows must lose no particle and count none
// twice. Bit-equal across backends (each node sums in bin order).
TYPED_TEST( Surface, ColorFieldAgainstDirectSum )
{
    using Mem = test::Memory<TypeParam>;
    for ( const int dim : { 2, 3 } )
    {
        const double l0 = 0.01, R = 2 * l0;
        const int count = 300;
        Kokkos::View<double* [3], Mem> x( "x", count );
        auto xh = Kokkos::create_mirror_view( x );
        unsigned state = 12345u;
        auto uniform = [&state]() {
            state = state * 1664525u + 1013904223u;
            return ( state >> 8 ) * ( 1.0 / 16777216.0 );
        };
        for ( int p = 0; p < count; ++p )
            for ( int d = 0; d < 3; ++d )
                xh( p, d ) = d < dim ? 0.1 * uniform() : 0.0;
        Kokkos::deep_copy( x, xh );
        surface::Grid g;
        g.dim = dim;
        g.h = 0.4 * l0;
        for ( int d = 0; d < dim; ++d )
        {
            g.origin[d] = -R - g.h;
            g.n[d] = static_cast<int>( ( 0.1 + 2 * ( R + g.h ) ) / g.h ) + 1;
        }
        surface::Bins<Mem> bins;
        bins.size = 0.5 * R;
        for ( int d = 0; d < 3; ++d )
        {
            bins.origin[d] = 0.0;
            bins.n[d] = d < dim ? static_cast<int>( 0.1 / bins.size ) + 1 : 1;
        }
        surface::binParticles( TypeParam(), x, count, bins );
        Kokkos::View<double*, Mem> c( "c", g.nodes() );
        const double norm = surface::colorNormalization( dim, l0, R );
        surface::colorField( TypeParam(), g, x, bins, R, norm, c );
        const auto ch = test::toHostView( c );
        double worst = 0.0, largest = 0.0;
        for ( long node = 0; node < g.nodes(); ++node )
        {
            const long i = node % g.n[0], j = ( node / g.n[0] ) % g.n[1], k = node / ( long( g.n[0] ) * g.n[1] );
            const double at[3] = { g.origin[0] + i * g.h, g.origin[1] + j * g.h, dim == 3 ? g.origin[2] + k * g.h : 0.0 };
            double sum = 0.0;
            for ( int p = 0; p < count; ++p )
            {
                double r2 = 0.0;
                for ( int d = 0; d < 3; ++d )
                    r2 += ( xh( p, d ) - at[d] ) * ( xh( p, d ) - at[d] );
                if ( r2 < R * R )
                    sum += surface::wendlandC2( std::sqrt( r2 ) / R );
            }
            worst = std::max( worst, std::abs( ch( node ) - norm * sum ) );
            largest = std::max( largest, norm * sum );
        }
        EXPECT_GT( largest, 0.5 ) << dim << "D: the cloud must fill some of the grid";
        EXPECT_LT( worst, 1e-12 ) << dim << "D";
#ifdef KOKKOS_ENABLE_SERIAL
        if constexpr ( !std::is_same_v<TypeParam, Kokkos::Serial> )
        {
            auto xs = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), x );
            Kokkos::View<double* [3], Kokkos::HostSpace> xserial( "xs", count );
            Kokkos::deep_copy( xserial, xs );
            surface::Bins<Kokkos::HostSpace> sbins;
            sbins.size = bins.size;
            for ( int d = 0; d < 3; ++d )
            {
                sbins.origin[d] = bins.origin[d];
                sbins.n[d] = bins.n[d];
            }
            surface::binParticles( Kokkos::Serial(), xserial, count, sbins );
            Kokkos::View<double*, Kokkos::HostSpace> cs( "cs", g.nodes() );
            surface::colorField( Kokkos::Serial(), g, xserial, sbins, R, norm, cs );
            int differ = 0;
            for ( long node = 0; node < g.nodes(); ++node )
                differ += cs( node ) != ch( node );
            EXPECT_EQ( differ, 0 ) << dim << "D: the colour field differs from the Serial backend's";
        }
#endif
    }
}
