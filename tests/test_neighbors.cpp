// Stage 1: the cell-list neighbor search equals an O(N^2) brute force, and stays complete while particles move
// less than half the skin.
#include <kmps/NeighborList.hpp>

#include "Harness.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

using namespace kmps;

template <class ExecutionSpace>
class Neighbors : public ::testing::Test
{
};
TYPED_TEST_SUITE( Neighbors, test::Backends, test::BackendName );

// The list of every particle's neighbors against a brute-force search, row by row.
template <class Memory>
long expectBruteForce( const HostParticles& h, const NeighborList<Memory>& list, const double radius,
                       const std::string& what )
{
    const int n = static_cast<int>( h.id.size() );
    const auto offsets = test::toHostView( list.offsets );
    const auto neighbors = test::toHostView( list.neighbors );
    long total = 0;
    for ( int i = 0; i < n; ++i )
    {
        std::vector<int> expected;
        for ( int j = 0; j < n; ++j )
        {
            if ( j == i )
                continue;
            const double dx = h.x[3 * j] - h.x[3 * i], dy = h.x[3 * j + 1] - h.x[3 * i + 1],
                         dz = h.x[3 * j + 2] - h.x[3 * i + 2];
            if ( dx * dx + dy * dy + dz * dz < radius * radius )
                expected.push_back( j );
        }
        std::vector<int> got( neighbors.data() + offsets( i ), neighbors.data() + offsets( i + 1 ) );
        std::sort( got.begin(), got.end() );
        EXPECT_EQ( got, expected ) << what << " particle " << i;
        if ( got != expected )
            return -1;
        total += static_cast<long>( expected.size() );
    }
    return total;
}

// The order of every row (one block of particles): a row visits its cells in increasing cell index and each cell in
// increasing particle index, so its entries increase in (cell, index). The fill's vector paths (AVX2, AVX-512) pack
// the neighbors they keep; a wrong packing that kept the right set in another order would still pass the brute
// force above and change every sum over the row.
template <class Exec, class Memory>
void expectCellOrder( const HostParticles& h, const NeighborSearch<Exec, Memory>& search,
                      const NeighborList<Memory>& list, const std::string& what )
{
    const int n = static_cast<int>( h.id.size() );
    const auto offsets = test::toHostView( list.offsets );
    const auto neighbors = test::toHostView( list.neighbors );
    std::vector<int> cell( n );
    for ( int j = 0; j < n; ++j )
        cell[j] = search.cellOf( h.x[3 * j], h.x[3 * j + 1], h.x[3 * j + 2] );
    for ( int i = 0; i < n; ++i )
        for ( int k = offsets( i ) + 1; k < offsets( i + 1 ); ++k )
        {
            const int a = neighbors( k - 1 ), b = neighbors( k );
            ASSERT_TRUE( cell[a] < cell[b] || ( cell[a] == cell[b] && a < b ) )
                << what << " particle " << i << ": entry " << k - offsets( i ) << " (" << b << ", cell " << cell[b]
                << ") after " << a << " (cell " << cell[a] << ")";
        }
}

// The box of the random-particle tests: 0.5 m square in 2D, a 0.25 m cube in 3D.
inline Box randomBox( const int dim )
{
    Box box;
    for ( int d = 0; d < dim; ++d )
        box.hi[d] = dim == 2 ? 0.5 : 0.25;
    return box;
}

// n fluid particles uniform over the box widened by `margin` of its size on every side (those outside are clamped
// into border cells and must still be found).
inline HostParticles randomFluid( std::mt19937& rng, const int dim, const int n, const Box& box, const double margin )
{
    std::uniform_real_distribution<double> u( -margin, 1.0 + margin );
    HostParticles h;
    for ( int i = 0; i < n; ++i )
    {
        for ( int d = 0; d < 3; ++d )
            h.x.push_back( d < dim ? u( rng ) * box.hi[d] : 0.0 );
        h.type.push_back( Fluid );
        h.id.push_back( i );
    }
    return h;
}

// Every cell size (m = 1 .. 4 cells per radius), in 2D and 3D; then the same search and list again after the
// particles have been crowded together, so that the rows outgrow the capacity the first build gave them.
TYPED_TEST( Neighbors, EqualBruteForceOnRandomParticles )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    std::mt19937 rng( 12345 );
    for ( int dim : { 2, 3 } )
        for ( double radius : { 0.024, 0.048 } )
            for ( int m : { 1, 2, 3, 4 } )
            {
                const int n = dim == 2 ? 3000 : 4000;
                const Box box = randomBox( dim );
                // Some particles outside the grid: they are clamped into border cells and must still be found.
                HostParticles h = randomFluid( rng, dim, n, box, 0.05 );
                auto s = toDevice<mem>( h );
                NeighborSearch<exec, mem> search( box, dim, radius, radius / ( m + 0.5 ) );
                ASSERT_EQ( search.cellsPerRadius(), m );
                NeighborList<mem> list;
                search.build( exec(), s.x, s.n, list );
                const std::string what = std::to_string( dim ) + "D radius " + std::to_string( radius ) + " m " +
                                         std::to_string( m );
                const long total = expectBruteForce( h, list, radius, what );
                EXPECT_GT( total, 10L * n ) << "the test must exercise real neighborhoods";
                expectCellOrder( h, search, list, what );

                for ( auto& v : h.x )
                    v *= 0.5;
                auto crowded = toDevice<mem>( h );
                search.build( exec(), crowded.x, crowded.n, list );
                const long crowded_total = expectBruteForce( h, list, radius, what + " crowded" );
                expectCellOrder( h, search, list, what + " crowded" );
                EXPECT_GT( crowded_total, 3 * total ) << "the rows must have grown past their first capacity";
            }
}

// A list built with a cutoff shorter than the cells' radius (the velocity list without its skin): exactly the pairs
// within the cutoff (brute force), and each row the full-radius row's entries within the cutoff, in the same order,
// so that the sums over it are the full row's to the bit; for every cell size, with fixed blocks, in 2D and 3D.
TYPED_TEST( Neighbors, ShorterCutoffKeepsTheFullRowsPairsWithinItInOrder )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    std::mt19937 rng( 5 );
    for ( int dim : { 2, 3 } )
        for ( int m : { 1, 2, 4 } )
        {
            const int n = dim == 2 ? 3000 : 4000;
            const double radius = 0.05, cutoff = 0.037;
            const Box box = randomBox( dim );
            const HostParticles h = randomFluid( rng, dim, n, box, 0.02 );
            auto s = toDevice<mem>( h );
            NeighborSearch<exec, mem> search( box, dim, radius, radius / ( m + 0.5 ) );
            ASSERT_EQ( search.cellsPerRadius(), m );
            NeighborList<mem> full, cut;
            search.build( exec(), s.x, n, full );
            search.build( exec(), s.x, n, n, cut, cutoff );
            EXPECT_EQ( cut.radius, cutoff );
            const std::string what = std::to_string( dim ) + "D m " + std::to_string( m ) + " cutoff";
            const long total = expectBruteForce( h, cut, cutoff, what );
            EXPECT_GT( total, 5L * n ) << "the test must exercise real neighborhoods";
            const auto fo = test::toHostView( full.offsets ), co = test::toHostView( cut.offsets );
            const auto fn = test::toHostView( full.neighbors ), cn = test::toHostView( cut.neighbors );
            for ( int i = 0; i < n; ++i )
            {
                std::vector<int> kept;
                for ( int k = fo( i ); k < fo( i + 1 ); ++k )
                {
                    const int j = fn( k );
                    const double dx = h.x[3 * j] - h.x[3 * i], dy = h.x[3 * j + 1] - h.x[3 * i + 1],
                                 dz = h.x[3 * j + 2] - h.x[3 * i + 2];
                    if ( dx * dx + dy * dy + dz * dz < cutoff * cutoff )
                        kept.push_back( j );
                }
                const std::vector<int> got( cn.data() + co( i ), cn.data() + co( i + 1 ) );
                ASSERT_EQ( got, kept ) << what << " particle " << i;
            }
        }
}

// The skin a list used once a step is built with: kept while it is expected to serve more steps than its break-even
// f / (2 - f), f = ((re + skin) / re)^dim, dropped beyond that, in numbers worked by hand.
TEST( Neighbors, SkinIsKeptOnlyWhereItPays )
{
    // 2D, re = 4, skin 0.25: f = 1.12890625, break-even 1.2962 steps; the list lasts skin / (2 step) steps.
    EXPECT_EQ( skinThatPays( 0.25, 4.0, 2, 0.05 ), 0.25 ) << "2.5 steps";
    EXPECT_EQ( skinThatPays( 0.25, 4.0, 2, 0.0964 ), 0.25 ) << "1.2967 steps";
    EXPECT_EQ( skinThatPays( 0.25, 4.0, 2, 0.0965 ), 0.0 ) << "1.2953 steps";
    EXPECT_EQ( skinThatPays( 0.25, 4.0, 2, 0.2 ), 0.0 ) << "0.625 steps (the 2D dam break at Courant 0.2)";
    // 3D, re = 4, skin 0.25: f = 1.19946, break-even 1.4984 steps.
    EXPECT_EQ( skinThatPays( 0.25, 4.0, 3, 0.0834 ), 0.25 ) << "1.4988 steps";
    EXPECT_EQ( skinThatPays( 0.25, 4.0, 3, 0.0835 ), 0.0 ) << "1.4970 steps";
    // Nothing moves: any skin lasts; no skin, or one that makes the list twice as dear: none.
    EXPECT_EQ( skinThatPays( 0.25, 4.0, 3, 0.0 ), 0.25 );
    EXPECT_EQ( skinThatPays( 0.0, 4.0, 2, 0.1 ), 0.0 );
    EXPECT_EQ( skinThatPays( 1.7, 4.0, 2, 1.0e-6 ), 0.0 ) << "f = 2.02";
    EXPECT_EQ( skinThatPays( 1.6, 4.0, 2, 1.0e-6 ), 1.6 ) << "f = 1.96, break-even 49 steps, 8e5 expected";
}

// Two lists with the same rows, entry for entry and in the same order.
template <class Mem>
void expectSameRows( const NeighborList<Mem>& list, const NeighborList<Mem>& expected, const int rows,
                     const char* when )
{
    const auto a = test::toHostView( list.offsets ), b = test::toHostView( expected.offsets );
    const auto na = test::toHostView( list.neighbors ), nb = test::toHostView( expected.neighbors );
    for ( int i = 0; i < rows; ++i )
    {
        ASSERT_EQ( a( i + 1 ), b( i + 1 ) ) << when << ", row " << i;
        for ( int k = a( i ); k < a( i + 1 ); ++k )
            ASSERT_EQ( na( k ), nb( k ) ) << when << ", row " << i;
    }
}

// Blocks after the first that never move keep their cells; a rebuild after the first block has moved gives the
// list a fresh search gives, entry for entry.
TYPED_TEST( Neighbors, FixedTailRebuildsOnlyTheFirstBlock )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    std::mt19937 rng( 99 );
    std::uniform_real_distribution<double> u( 0.0, 1.0 );
    const int n = 3000, radius_cells = 4;
    const double radius = 0.03;
    Box box;
    box.hi[0] = box.hi[1] = 0.5;
    HostParticles h;
    for ( int i = 0; i < n; ++i )
    {
        h.x.insert( h.x.end(), { 0.5 * u( rng ), 0.5 * u( rng ), 0.0 } );
        h.type.push_back( Fluid );
        h.id.push_back( i );
    }
    const std::vector<int> blocks{ n / 2, 3 * n / 4, n };
    NeighborSearch<exec, mem> search( box, 2, radius, radius / radius_cells );
    search.setBlocks( blocks, true );
    NeighborList<mem> list;
    search.build( exec(), toDevice<mem>( h ).x, n, list );
    for ( int i = 0; i < n / 2; ++i )
        for ( int d = 0; d < 2; ++d )
            h.x[3 * i + d] = 0.5 * u( rng );
    const auto moved = toDevice<mem>( h );
    search.build( exec(), moved.x, n, list );
    EXPECT_GT( expectBruteForce( h, list, radius, "after the first block moved" ), 10L * n );

    NeighborSearch<exec, mem> fresh( box, 2, radius, radius / radius_cells );
    fresh.setBlocks( blocks );
    NeighborList<mem> expected;
    fresh.build( exec(), moved.x, n, expected );
    expectSameRows( list, expected, n, "after the first block moved" );
}

// Fixed blocks that lie along one side only (a wall and its dummies): rows far from them skip those blocks, rows
// near them do not, and the list is entry for entry the one of a search that visits every block, also after a
// build of the first block alone (the reordering's) and a rebuild.
TYPED_TEST( Neighbors, FixedBlocksFarFromARowAreSkippedWithoutLosingPairs )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    std::mt19937 rng( 5 );
    std::uniform_real_distribution<double> u( 0.0, 1.0 );
    const int n = 4000, radius_cells = 4;
    const double radius = 0.04;
    Box box;
    box.hi[0] = box.hi[1] = 0.5;
    HostParticles h;
    for ( int i = 0; i < n; ++i )
    {
        // The first half anywhere; the wall (a quarter) in x < 0.03, its dummies (a quarter) in x < 0.015.
        const double width = i < n / 2 ? 0.5 : ( i < 3 * n / 4 ? 0.03 : 0.015 );
        h.x.insert( h.x.end(), { width * u( rng ), 0.5 * u( rng ), 0.0 } );
        h.type.push_back( Fluid );
        h.id.push_back( i );
    }
    const std::vector<int> blocks{ n / 2, 3 * n / 4, n };
    NeighborSearch<exec, mem> search( box, 2, radius, radius / radius_cells );
    search.setBlocks( blocks, true );
    NeighborSearch<exec, mem> every( box, 2, radius, radius / radius_cells );
    every.setBlocks( blocks );
    NeighborList<mem> list, expected;
    auto compare = [&]( const HostParticles& at, const char* when ) {
        const auto d = toDevice<mem>( at );
        search.build( exec(), d.x, n, list );
        every.build( exec(), d.x, n, expected );
        EXPECT_GT( expectBruteForce( at, list, radius, when ), 10L * n );
        expectSameRows( list, expected, n, when );
    };
    compare( h, "first build" );
    for ( int i = 0; i < n / 2; ++i )
        for ( int d = 0; d < 2; ++d )
            h.x[3 * i + d] = 0.5 * u( rng );
    search.buildCells( exec(), toDevice<mem>( h ).x, n / 2 ); // the first block alone
    compare( h, "after the first block moved" );
}

TYPED_TEST( Neighbors, CellListHoldsEveryParticleOnceInIndexOrder )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    std::mt19937 rng( 7 );
    std::uniform_real_distribution<double> u( 0.0, 1.0 );
    HostParticles h;
    const int n = 2000;
    for ( int i = 0; i < n; ++i )
    {
        h.x.insert( h.x.end(), { u( rng ), u( rng ), 0.0 } );
        h.type.push_back( Fluid );
        h.id.push_back( i );
    }
    Box box;
    box.hi = { 1.0, 1.0, 0.0 };
    auto s = toDevice<mem>( h );
    NeighborSearch<exec, mem> search( box, 2, 0.05 );
    search.buildCells( exec(), s.x, n );
    const auto offsets = test::toHostView( search.cellOffsets() );
    const auto particles = test::toHostView( search.cellParticles() );
    std::vector<int> seen( n, 0 );
    for ( int c = 0; c < search.numCells(); ++c )
        for ( int k = offsets( c ); k < offsets( c + 1 ); ++k )
        {
            ++seen[particles( k )];
            if ( k > offsets( c ) )
            {
                EXPECT_LT( particles( k - 1 ), particles( k ) );
            }
        }
    EXPECT_EQ( offsets( search.numCells() ), n );
    for ( int i = 0; i < n; ++i )
        EXPECT_EQ( seen[i], 1 );
}

// A Verlet list: built at x_ref with radius R + skin, for the first `rows` particles, in three index blocks (the
// solver's fluid, wall, dummy). After every particle has moved by less than half the skin, each row still holds
// every neighbor within R (once), and maxDisplacement says so.
TYPED_TEST( Neighbors, VerletListHoldsEveryPairWhileMovesAreBelowHalfTheSkin )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    std::mt19937 rng( 99 );
    for ( int dim : { 2, 3 } )
    {
        const int n = dim == 2 ? 3000 : 4000;
        const double R = 0.04, skin = 0.01;
        const int rows = n / 2;
        const Box box = randomBox( dim );
        HostParticles h = randomFluid( rng, dim, n, box, 0.0 );
        std::uniform_real_distribution<double> u( 0.0, 1.0 );
        auto s = toDevice<mem>( h );
        Kokkos::View<double* [3], mem> x_ref( "x_ref", n );
        Kokkos::deep_copy( x_ref, s.x );
        NeighborSearch<exec, mem> search( box, dim, R + skin );
        search.setBlocks( { n / 3, 2 * n / 3, n } );
        NeighborList<mem> list;
        search.build( exec(), s.x, n, rows, list );
        EXPECT_EQ( list.rows, rows );

        // Move every particle (the rows and the others) by up to 0.49 skin in a random direction.
        std::normal_distribution<double> g( 0.0, 1.0 );
        double largest = 0.0;
        for ( int i = 0; i < n; ++i )
        {
            double v[3] = { g( rng ), g( rng ), dim == 3 ? g( rng ) : 0.0 };
            const double len = std::sqrt( v[0] * v[0] + v[1] * v[1] + v[2] * v[2] );
            const double step = 0.49 * skin * u( rng );
            for ( int d = 0; d < dim; ++d )
                h.x[3 * i + d] += step * v[d] / len;
            largest = std::max( largest, step );
        }
        auto moved = toDevice<mem>( h );
        const double measured = maxDisplacement( exec(), moved.x, x_ref, n );
        EXPECT_NEAR( measured, largest, 1.0e-12 );
        EXPECT_TRUE( verletListValid( measured, skin ) );
        EXPECT_FALSE( verletListValid( 0.51 * skin, skin ) );
        EXPECT_FALSE( verletListValid( 1.0e-9, 0.0 ) ) << "skin 0: any move invalidates";
        EXPECT_TRUE( verletListValid( 0.0, 0.0 ) );

        const auto offsets = test::toHostView( list.offsets );
        const auto neighbors = test::toHostView( list.neighbors );
        long total = 0;
        for ( int i = 0; i < rows; ++i )
        {
            std::vector<int> row( neighbors.data() + offsets( i ), neighbors.data() + offsets( i + 1 ) );
            std::sort( row.begin(), row.end() );
            ASSERT_TRUE( std::adjacent_find( row.begin(), row.end() ) == row.end() ) << "row " << i << ": a pair twice";
            for ( int j = 0; j < n; ++j )
            {
                if ( j == i )
                    continue;
                const double dx = h.x[3 * j] - h.x[3 * i], dy = h.x[3 * j + 1] - h.x[3 * i + 1],
                             dz = h.x[3 * j + 2] - h.x[3 * i + 2];
                if ( dx * dx + dy * dy + dz * dz < R * R )
                {
                    ASSERT_TRUE( std::binary_search( row.begin(), row.end(), j ) )
                        << dim << "D: pair " << i << "-" << j << " lost after the move";
                    ++total;
                }
            }
        }
        EXPECT_GT( total, 10L * rows ) << "the test must exercise real neighborhoods";
    }
}
