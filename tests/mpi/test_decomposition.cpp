// The block decomposition: blocks tile the domain box, are at least one halo width wide, agree with the owner
// map, and a rank count the case cannot use is refused.
#include "Helpers.hpp"

#include <kmps/mpi/Decomposition.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace
{

using namespace kmps;
using namespace kmps::test;

class Decomposition : public RankCollective
{
};

void checkTiling( const Case& c )
{
    const auto d = mpi::decomposeCase( MPI_COMM_WORLD, c );
    const Box box = domainBox( c );
    const double h = mpi::haloWidth( c );
    EXPECT_EQ( d.blocks()[0] * d.blocks()[1] * d.blocks()[2], worldSize() );
    double volume = 0.0, box_volume = 1.0;
    for ( int a = 0; a < c.dim; ++a )
        box_volume *= box.hi[a] - box.lo[a];
    for ( int r = 0; r < worldSize(); ++r )
    {
        const Box b = d.block( r );
        double v = 1.0;
        for ( int a = 0; a < c.dim; ++a )
        {
            EXPECT_GE( b.hi[a] - b.lo[a], h * ( 1.0 - 1.0e-12 ) ) << "rank " << r << " axis " << a;
            v *= b.hi[a] - b.lo[a];
        }
        volume += v;
        // The owner map agrees with the block away from its faces.
        const int m = 7;
        for ( int k = 0; k < m * m * ( c.dim == 3 ? m : 1 ); ++k )
        {
            double p[3] = { 0.0, 0.0, 0.0 };
            int q = k;
            for ( int a = 0; a < c.dim; ++a, q /= m )
                p[a] = b.lo[a] + ( b.hi[a] - b.lo[a] ) * ( 0.01 + 0.98 * ( q % m ) / ( m - 1.0 ) );
            EXPECT_EQ( d.map().rankOf( p[0], p[1], p[2] ), r );
        }
    }
    EXPECT_NEAR( volume, box_volume, 1.0e-12 * box_volume );
    // Positions outside the box belong to the border blocks.
    EXPECT_EQ( d.map().rankOf( box.lo[0] - 10.0, box.lo[1] - 10.0, box.lo[2] - 10.0 ), 0 );
    EXPECT_EQ( d.map().rankOf( box.hi[0] + 10.0, box.hi[1] + 10.0, box.hi[2] + 10.0 ), worldSize() - 1 );
    // Neighbors are symmetric and include the rank itself.
    const auto& mine = d.neighbors();
    EXPECT_TRUE( std::binary_search( mine.begin(), mine.end(), d.rank() ) );
    std::vector<int> flags( worldSize() * worldSize(), 0 );
    for ( const int r : mine )
        flags[d.rank() * worldSize() + r] = 1;
    MPI_Allreduce( MPI_IN_PLACE, flags.data(), static_cast<int>( flags.size() ), MPI_INT, MPI_SUM, MPI_COMM_WORLD );
    for ( int a = 0; a < worldSize(); ++a )
        for ( int b = 0; b < worldSize(); ++b )
            EXPECT_EQ( flags[a * worldSize() + b], flags[b * worldSize() + a] ) << a << " " << b;
}

TEST_F( Decomposition, BlocksTileTheBox2D ) { checkTiling( case2d() ); }
TEST_F( Decomposition, BlocksTileTheBox3D ) { checkTiling( case3d() ); }

// The narrow tank spans 3 x 1 cells: 1, 2 and 3 ranks split x, 4 cannot be placed.
TEST_F( Decomposition, RefusesARankCountTheCaseCannotUse )
{
    const Case c = readCase( std::string( KMPS_MPI_DATA_DIR ) + "/narrow_2d.toml" );
    if ( worldSize() <= 3 )
    {
        const auto d = mpi::decomposeCase( MPI_COMM_WORLD, c );
        EXPECT_EQ( d.cells()[0], 3 );
        EXPECT_EQ( d.cells()[1], 1 );
        EXPECT_EQ( d.blocks()[0], worldSize() );
        return;
    }
    try
    {
        mpi::decomposeCase( MPI_COMM_WORLD, c );
        ADD_FAILURE() << "no refusal";
    }
    catch ( const mpi::DecompositionError& e )
    {
        const std::string m = e.what();
        EXPECT_NE( m.find( "MPI ranks cannot be used here" ), std::string::npos ) << m;
        EXPECT_NE( m.find( "3 x 1 cells" ), std::string::npos ) << m;
    }
}

// Of the splits that fit, the one with the least internal face: a long box is cut across its length.
TEST_F( Decomposition, CutsAcrossTheLongAxis )
{
    Box box;
    box.hi = { 10.0, 1.0, 0.0 };
    const mpi::BlockDecomposition d( MPI_COMM_WORLD, box, 2, 0.1 );
    EXPECT_EQ( d.blocks()[0], worldSize() );
    EXPECT_EQ( d.blocks()[1], 1 );
}

} // namespace
