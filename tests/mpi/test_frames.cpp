// The frames of a run on ranks (mpi/FramesOnRanks.hpp): written by every rank at once, the file is the one
// writeFrame() writes of the whole particle set, dataset for dataset, on any rank count; the free surface's fluid
// reaches rank 0 whole and ordered by id.
#include "Helpers.hpp"

#include <kmps/io/Output.hpp>
#include <kmps/mpi/FramesOnRanks.hpp>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

namespace kmps::test
{
namespace
{

namespace fs = std::filesystem;

// 600 ids with every seventh missing (particles taken out), each field a function of the id; rank r holds the ids
// that hash to it, in reverse order, and with more than one rank the last rank holds none.
HostParticles particlesOfRank( const int rank, const int size, HostParticles* all = nullptr )
{
    HostParticles mine, every;
    mine.dim = every.dim = 3;
    const int holders = size > 1 ? size - 1 : 1;
    for ( std::int64_t id = 599; id >= 0; --id )
    {
        if ( id % 7 == 3 )
            continue;
        HostParticles one;
        one.dim = 3;
        const double s = static_cast<double>( id );
        one.x = { 0.01 * s, 1.0 - 0.002 * s, 0.5 + 1e-3 * ( id % 13 ) };
        one.u = { 0.1 * ( id % 5 ), -0.2 * ( id % 3 ), 1e-6 * s };
        one.p = { 1000.0 + 3.5 * s };
        one.density = { 4.1 + 1e-4 * s };
        one.type = { static_cast<int>( id % 3 ) }; // fluid, wall, dummy
        one.id = { id };
        every.append( one, 0 );
        if ( ( id * 7919 ) % holders == rank )
            mine.append( one, 0 );
    }
    if ( all )
    {
        // Ordered by id, as a single-node snapshot is.
        HostParticles sorted;
        sorted.dim = 3;
        for ( int i = every.size() - 1; i >= 0; --i )
            sorted.append( every, i );
        *all = sorted;
    }
    return mine;
}

SurfaceMesh aSurface()
{
    SurfaceMesh m;
    m.dim = 3;
    m.vertices = { 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1 };
    m.normals = { 0, 0, 1, 0, 0, 1, 0, 0, 1, 1, 0, 0 };
    m.cells = { 0, 1, 2, 0, 2, 3 };
    m.level = 0.5;
    m.spacing = 0.25;
    m.radius = 0.03;
    return m;
}

class Frames : public RankCollective
{
};

TEST_F( Frames, WrittenByEveryRankIsTheFrameOfTheWholeSet )
{
    const int rank = worldRank(), size = worldSize();
    const fs::path dir = fs::temp_directory_path() / ( "kmps_mpi_frames_np" + std::to_string( size ) );
    if ( rank == 0 )
    {
        fs::remove_all( dir );
        fs::create_directories( dir );
    }
    MPI_Barrier( MPI_COMM_WORLD );
    HostParticles all;
    const HostParticles mine = particlesOfRank( rank, size, &all );
    const SurfaceMesh mesh = aSurface();
    const std::string ranks_path = ( dir / "ranks.h5" ).string(), one_path = ( dir / "one.h5" ).string();
    mpi::writeFrameOnRanks( MPI_COMM_WORLD, ranks_path, mine, 0.125, 42, rank == 0 ? &mesh : nullptr );
    MPI_Barrier( MPI_COMM_WORLD );
    if ( rank == 0 )
    {
        writeFrame( one_path, all, 0.125, 42, &mesh );
        const Frame a = readFrame( ranks_path ), b = readFrame( one_path );
        EXPECT_EQ( a.particles.size(), 514 );
        EXPECT_EQ( a.particles.id, b.particles.id );
        EXPECT_EQ( a.particles.x, b.particles.x );
        EXPECT_EQ( a.particles.u, b.particles.u );
        EXPECT_EQ( a.particles.p, b.particles.p );
        EXPECT_EQ( a.particles.density, b.particles.density );
        EXPECT_EQ( a.particles.type, b.particles.type );
        // And both are the set itself (the two writers share the file's layout, writeFrameInto).
        EXPECT_EQ( a.particles.id, all.id );
        EXPECT_EQ( a.particles.x, all.x );
        EXPECT_EQ( a.particles.p, all.p );
        EXPECT_EQ( a.particles.type, all.type );
        EXPECT_EQ( a.particles.dim, 3 );
        EXPECT_EQ( a.time, 0.125 );
        EXPECT_EQ( a.step, 42 );
        ASSERT_TRUE( a.has_surface );
        EXPECT_EQ( a.surface.vertices, mesh.vertices );
        EXPECT_EQ( a.surface.normals, mesh.normals );
        EXPECT_EQ( a.surface.cells, mesh.cells );
        EXPECT_EQ( a.surface.radius, mesh.radius );
        EXPECT_FALSE( fs::exists( ranks_path + ".part" ) );
    }
    // Without a surface, no /surface group.
    mpi::writeFrameOnRanks( MPI_COMM_WORLD, ranks_path, mine, 0.25, 43, nullptr );
    MPI_Barrier( MPI_COMM_WORLD );
    if ( rank == 0 )
    {
        const Frame a = readFrame( ranks_path );
        EXPECT_FALSE( a.has_surface );
        EXPECT_EQ( a.particles.id, all.id );
        EXPECT_EQ( a.step, 43 );
        fs::remove_all( dir );
    }
}

TEST_F( Frames, EachRankWritesOneBlockOfRowsInIdOrder )
{
    const int rank = worldRank(), size = worldSize();
    HostParticles all;
    const mpi::FrameBlock block = mpi::frameBlock( MPI_COMM_WORLD, particlesOfRank( rank, size, &all ) );
    EXPECT_EQ( block.rows, all.size() );
    // This rank's rows are the ones of the whole set at first_row ..., in the same order.
    ASSERT_LE( block.first_row + block.particles.size(), block.rows );
    for ( int k = 0; k < block.particles.size(); ++k )
        ASSERT_EQ( block.particles.id[k], all.id[block.first_row + k] ) << "row " << block.first_row + k;
    // The blocks tile the rows: each starts where the last ended.
    long end = block.first_row + block.particles.size(), previous_end = 0;
    MPI_Status status;
    if ( rank > 0 )
        MPI_Recv( &previous_end, 1, MPI_LONG, rank - 1, 7, MPI_COMM_WORLD, &status );
    if ( rank + 1 < size )
        MPI_Send( &end, 1, MPI_LONG, rank + 1, 7, MPI_COMM_WORLD );
    EXPECT_EQ( block.first_row, previous_end );
    if ( rank == size - 1 )
    {
        EXPECT_EQ( end, block.rows );
    }
}

TEST_F( Frames, TheFluidReachesRankZeroOrderedById )
{
    const int rank = worldRank(), size = worldSize();
    HostParticles all;
    const HostParticles fluid = mpi::gatherFluidToRoot( MPI_COMM_WORLD, particlesOfRank( rank, size, &all ) );
    if ( rank != 0 )
    {
        EXPECT_EQ( fluid.size(), 0 );
        return;
    }
    std::vector<std::int64_t> ids;
    std::vector<double> x;
    for ( int i = 0; i < all.size(); ++i )
        if ( all.type[i] == Fluid )
        {
            ids.push_back( all.id[i] );
            x.insert( x.end(), all.x.begin() + 3 * i, all.x.begin() + 3 * i + 3 );
        }
    EXPECT_EQ( fluid.id, ids );
    EXPECT_EQ( fluid.x, x );
    for ( const int t : fluid.type )
        ASSERT_EQ( t, Fluid );
}

} // namespace
} // namespace kmps::test
