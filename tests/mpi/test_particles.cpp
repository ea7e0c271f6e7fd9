// Particles across ranks: a whole case's particles swept round the domain centre (every particle crosses rank
// faces) plus particles that jump diagonally across every interior rank corner at each step; after each
// migration + re-bin + halo update, every id is owned exactly once, by the rank whose block holds it, with its
// fields intact, and every ghost equals its owner, bit for bit, and the ghosts are exactly the particles of other
// ranks within the halo width of this rank's block.
#include "Helpers.hpp"

#include <kmps/mpi/DistributedParticles.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

namespace
{

using namespace kmps;
using namespace kmps::test;

class Particles : public RankCollective
{
};
using LocalParticles = mpi::DistributedParticles<Exec, Mem>;

struct Motion
{
    HostParticles initial; // by id
    std::vector<int> corner; // 1 for the corner-crossing particles
    Vec3 centre;
    double dtheta = 0.0;
    double jump = 0.0; // corner particles: half their diagonal jump, per axis
    std::vector<Vec3> corner_point, corner_sign;
    std::int64_t corner_base = 0; // the first corner particle's id

    // The state of particle `id` at step s: x, u, p (deterministic, the same on every rank).
    void state( const std::int64_t id, const int s, double* x, double* u, double& p ) const
    {
        const auto k = static_cast<std::size_t>( id );
        if ( corner[k] )
        {
            const auto c = static_cast<std::size_t>( id - corner_base );
            const double sign = s % 2 == 0 ? -1.0 : 1.0;
            for ( int a = 0; a < 3; ++a )
            {
                x[a] = corner_point[c][a] + sign * jump * corner_sign[c][a];
                u[a] = -sign * corner_sign[c][a];
            }
        }
        else
        {
            const double th = s * dtheta, cs = std::cos( th ), sn = std::sin( th );
            const double dx = initial.x[3 * k] - centre[0], dy = initial.x[3 * k + 1] - centre[1];
            x[0] = centre[0] + cs * dx - sn * dy;
            x[1] = centre[1] + sn * dx + cs * dy;
            x[2] = initial.x[3 * k + 2];
            u[0] = -( x[1] - centre[1] );
            u[1] = x[0] - centre[0];
            u[2] = 0.0;
        }
        p = 1.0e-3 * static_cast<double>( id ) + s;
    }
};

Motion makeMotion( const Case& c, const mpi::BlockDecomposition& d )
{
    Motion m;
    m.initial = generateParticles( c );
    const Box box = domainBox( c );
    for ( int a = 0; a < 3; ++a )
        m.centre[a] = 0.5 * ( box.lo[a] + box.hi[a] );
    // The farthest particle moves at most a third of a cell per step.
    double rmax = 0.0;
    for ( int i = 0; i < m.initial.size(); ++i )
        rmax = std::max( rmax, std::hypot( m.initial.x[3 * i] - m.centre[0], m.initial.x[3 * i + 1] - m.centre[1] ) );
    const auto map = d.map();
    const double cell = std::min( { map.cell[0], map.cell[1], c.dim == 3 ? map.cell[2] : map.cell[0] } );
    m.dtheta = cell / ( 3.0 * rmax );
    m.jump = 0.25 * cell;
    // Interior corners: where faces of every split axis meet (mid-height along an unsplit axis), jumped across
    // along each diagonal.
    std::vector<std::vector<double>> faces( 3 );
    for ( int a = 0; a < 3; ++a )
    {
        if ( a < c.dim && map.blocks[a] > 1 )
            for ( int k = 1; k < map.blocks[a]; ++k )
                faces[a].push_back( map.face( a, k ) );
        else
            faces[a].push_back( a < c.dim ? m.centre[a] : 0.0 );
    }
    const bool any_split = map.blocks[0] * map.blocks[1] * map.blocks[2] > 1;
    if ( any_split )
        for ( const double fx : faces[0] )
            for ( const double fy : faces[1] )
                for ( const double fz : faces[2] )
                    for ( int diag = 0; diag < ( c.dim == 3 ? 8 : 4 ); ++diag )
                    {
                        m.corner_point.push_back( { fx, fy, fz } );
                        m.corner_sign.push_back( { diag & 1 ? 1.0 : -1.0, diag & 2 ? 1.0 : -1.0,
                                                   c.dim == 3 ? ( diag & 4 ? 1.0 : -1.0 ) : 0.0 } );
                    }
    m.corner.assign( m.initial.size(), 0 );
    m.corner_base = m.initial.size();
    for ( std::size_t k = 0; k < m.corner_point.size(); ++k )
    {
        const auto id = static_cast<std::int64_t>( m.initial.size() );
        for ( int a = 0; a < 3; ++a )
        {
            m.initial.x.push_back( m.corner_point[k][a] );
            m.initial.u.push_back( 0.0 );
        }
        m.initial.p.push_back( 0.0 );
        m.initial.density.push_back( 0.0 );
        m.initial.type.push_back( Fluid );
        m.initial.id.push_back( id );
        m.corner.push_back( 1 );
    }
    m.initial.density.assign( m.initial.size(), 0.0 );
    for ( int i = 0; i < m.initial.size(); ++i )
        m.initial.density[i] = 100.0 + ( m.initial.id[i] % 7 );
    return m;
}

// Sets the owned particles to their state at step s (on the host, so that every rank computes the same bits).
void moveTo( LocalParticles& particles, const Motion& m, const int s )
{
    auto host = Cabana::create_mirror_view_and_copy( Kokkos::HostSpace(), particles.aosoa() );
    auto x = Cabana::slice<mpi::Position>( host );
    auto u = Cabana::slice<mpi::Velocity>( host );
    auto p = Cabana::slice<mpi::Pressure>( host );
    const auto id = Cabana::slice<mpi::Id>( host );
    for ( int i = 0; i < particles.owned(); ++i )
    {
        double xi[3], ui[3], pi;
        m.state( id( i ), s, xi, ui, pi );
        for ( int a = 0; a < 3; ++a )
        {
            x( i, a ) = xi[a];
            u( i, a ) = ui[a];
        }
        p( i ) = pi;
    }
    Cabana::deep_copy( particles.aosoa(), host );
}

bool sameBits( const HostParticles& a, const int i, const HostParticles& b, const int j )
{
    for ( int k = 0; k < 3; ++k )
        if ( a.x[3 * i + k] != b.x[3 * j + k] || a.u[3 * i + k] != b.u[3 * j + k] )
            return false;
    return a.p[i] == b.p[j] && a.density[i] == b.density[j] && a.type[i] == b.type[j] && a.id[i] == b.id[j];
}

void sweep( const Case& c, const int steps )
{
    const auto d = mpi::decomposeCase( MPI_COMM_WORLD, c );
    const Motion m = makeMotion( c, d );
    const int n = m.initial.size();
    const int me = d.rank();
    const double h = d.haloWidth();
    LocalParticles particles( d );
    // Every rank starts with an arbitrary share (a round-robin deal by id), which the first migration sorts out.
    HostParticles deal;
    deal.dim = c.dim;
    for ( int i = 0; i < n; ++i )
        if ( i % d.size() == me )
        {
            for ( int k = 0; k < 3; ++k )
            {
                deal.x.push_back( m.initial.x[3 * i + k] );
                deal.u.push_back( 0.0 );
            }
            deal.p.push_back( 0.0 );
            deal.density.push_back( m.initial.density[i] );
            deal.type.push_back( m.initial.type[i] );
            deal.id.push_back( m.initial.id[i] );
        }
    particles.setOwned( deal );
    const Box mine = d.ownedRegion( me );
    long ghosts_seen = 0, beyond_neighbors = 0, moves = 0, diagonal_moves = 0;
    std::vector<int> owner_before( n, -1 );
    for ( int s = 0; s < steps; ++s )
    {
        moveTo( particles, m, s );
        particles.migrate();
        beyond_neighbors += particles.lastMigrationToNeighbors() ? 0 : 1;
        particles.sortByCell();
        particles.updateHalo();

        const HostParticles local = particles.toHost( true );
        const int owned = particles.owned();
        std::vector<int> counts;
        HostParticles owned_only = particles.toHost( false );
        const HostParticles all = allgatherOwned( owned_only, &counts );
        // Every id owned exactly once.
        ASSERT_EQ( all.size(), n ) << "step " << s;
        std::vector<int> where( n, -1 );
        bool unique = true;
        for ( int i = 0; i < all.size(); ++i )
        {
            const auto id = all.id[i];
            ASSERT_TRUE( id >= 0 && id < n ) << "step " << s;
            unique = unique && where[id] < 0;
            where[id] = i;
        }
        ASSERT_TRUE( unique ) << "step " << s << ": an id is owned twice";
        // Owner changes since the last step, and those to a block that differs along two axes or more (a corner).
        for ( int r = 0, k = 0; r < d.size(); ++r )
            for ( int q = 0; q < counts[r]; ++q, ++k )
            {
                const auto id = all.id[k];
                if ( s > 0 && owner_before[id] != r )
                {
                    ++moves;
                    const auto a = d.coordinates( owner_before[id] ), b = d.coordinates( r );
                    diagonal_moves += ( a[0] != b[0] ) + ( a[1] != b[1] ) + ( a[2] != b[2] ) >= 2;
                }
                owner_before[id] = r;
            }
        // Owned by the rank whose block holds it, with the state it was given.
        int wrong_owner = 0, wrong_state = 0;
        for ( int i = 0; i < owned; ++i )
        {
            wrong_owner += d.map().rankOf( local.x[3 * i], local.x[3 * i + 1], local.x[3 * i + 2] ) != me;
            double x[3], u[3], p;
            m.state( local.id[i], s, x, u, p );
            bool same = p == local.p[i] && local.density[i] == m.initial.density[local.id[i]] &&
                        local.type[i] == m.initial.type[local.id[i]];
            for ( int a = 0; a < 3; ++a )
                same = same && x[a] == local.x[3 * i + a] && u[a] == local.u[3 * i + a];
            wrong_state += !same;
        }
        EXPECT_EQ( wrong_owner, 0 ) << "step " << s;
        EXPECT_EQ( wrong_state, 0 ) << "step " << s;
        // Every ghost equals its owner; the ghosts are exactly the other ranks' particles within h of the block.
        int unequal = 0;
        std::vector<char> is_ghost( n, 0 );
        for ( int g = owned; g < local.size(); ++g )
        {
            const auto id = local.id[g];
            ASSERT_TRUE( id >= 0 && id < n );
            EXPECT_FALSE( is_ghost[id] ) << "particle " << id << " is a ghost twice";
            is_ghost[id] = 1;
            unequal += !sameBits( local, g, all, where[id] );
        }
        EXPECT_EQ( unequal, 0 ) << "step " << s;
        ghosts_seen += local.size() - owned;
        int missing = 0, extra = 0;
        for ( int i = 0; i < n; ++i )
        {
            const int r = d.map().rankOf( all.x[3 * i], all.x[3 * i + 1], all.x[3 * i + 2] );
            bool near = r != me;
            for ( int a = 0; a < c.dim; ++a )
                near = near && all.x[3 * i + a] >= mine.lo[a] - h && all.x[3 * i + a] < mine.hi[a] + h;
            missing += near && !is_ghost[all.id[i]];
            extra += !near && is_ghost[all.id[i]];
        }
        EXPECT_EQ( missing, 0 ) << "step " << s;
        EXPECT_EQ( extra, 0 ) << "step " << s;
        // What the halo is for: every particle within h of an owned one is here, owned or ghost (every 8th step).
        if ( s % 8 == 0 )
        {
            std::vector<char> here( n, 0 );
            for ( int i = 0; i < local.size(); ++i )
                here[local.id[i]] = 1;
            int lost = 0;
            for ( int i = 0; i < owned; ++i )
                for ( int j = 0; j < n; ++j )
                {
                    double r2 = 0.0;
                    for ( int a = 0; a < 3; ++a )
                        r2 += ( all.x[3 * j + a] - local.x[3 * i + a] ) * ( all.x[3 * j + a] - local.x[3 * i + a] );
                    lost += r2 < h * h && !here[all.id[j]];
                }
            EXPECT_EQ( lost, 0 ) << "step " << s;
        }
        // A second gather through the same halo after the owners move: ghosts follow.
        if ( s == steps - 1 )
        {
            moveTo( particles, m, s + 1 );
            particles.gather();
            const HostParticles moved = particles.toHost( true );
            int stale = 0;
            for ( int g = owned; g < moved.size(); ++g )
            {
                double x[3], u[3], p;
                m.state( moved.id[g], s + 1, x, u, p );
                stale += x[0] != moved.x[3 * g] || x[1] != moved.x[3 * g + 1] || p != moved.p[g];
            }
            EXPECT_EQ( stale, 0 );
        }
    }
    MPI_Allreduce( MPI_IN_PLACE, &ghosts_seen, 1, MPI_LONG, MPI_SUM, MPI_COMM_WORLD );
    if ( me == 0 )
        std::printf( "  %s: %d particles (%zu jump diagonally across block corners or faces), %d steps: %ld migrations "
                     "(%ld across a corner), %.0f ghosts a step\n",
                     d.describe().c_str(), n, m.corner_point.size(), steps, moves, diagonal_moves,
                     static_cast<double>( ghosts_seen ) / steps );
    if ( d.size() > 1 )
    {
        EXPECT_GT( ghosts_seen, 0 );
        EXPECT_GT( moves, 0 );
    }
    int split_axes = 0;
    for ( int a = 0; a < 3; ++a )
        split_axes += d.blocks()[a] > 1;
    if ( split_axes >= 2 )
    {
        EXPECT_GE( diagonal_moves, static_cast<long>( m.corner_point.size() ) * ( steps - 1 ) );
    }
    // The first migration (from the round-robin deal) goes beyond the neighbors when there are more than 3^d
    // blocks only; every later one stays among them.
    EXPECT_LE( beyond_neighbors, 1 );
}

// A box cut into a row of blocks: particles dealt round-robin go beyond the neighbor blocks (with 3 ranks or more),
// and the migration finds its topology instead.
TEST_F( Particles, MigrationBeyondNeighbors )
{
    Box box;
    box.hi = { 10.0, 1.0, 0.0 };
    const mpi::BlockDecomposition d( MPI_COMM_WORLD, box, 2, 0.1 );
    const int n = 1000;
    HostParticles deal;
    for ( int i = d.rank(); i < n; i += d.size() )
    {
        deal.x.insert( deal.x.end(), { 0.005 + 0.01 * i, 0.5, 0.0 } );
        deal.type.push_back( Fluid );
        deal.id.push_back( i );
    }
    LocalParticles particles( d );
    particles.setOwned( deal );
    particles.migrate();
    EXPECT_EQ( particles.lastMigrationToNeighbors(), d.size() < 3 );
    const HostParticles mine = particles.toHost();
    const auto ids = allgather( mine.id, MPI_INT64_T );
    std::vector<int> seen( n, 0 );
    for ( const auto id : ids )
        ++seen[id];
    EXPECT_EQ( std::count( seen.begin(), seen.end(), 1 ), n );
    int wrong = 0;
    for ( int i = 0; i < mine.size(); ++i )
        wrong += d.map().rankOf( mine.x[3 * i], mine.x[3 * i + 1], 0.0 ) != d.rank();
    EXPECT_EQ( wrong, 0 );
}

TEST_F( Particles, MigrationAndHalo2D ) { sweep( case2d(), 48 ); }
TEST_F( Particles, MigrationAndHalo3D ) { sweep( case3d(), 24 ); }

} // namespace
