// The distributed PPE against the single-node one. Every rank builds the whole single-node system itself (the
// kmps NeighborSearch, numberDensity and PressureAssembly on all particles, ScaledCG for the solve): that is the
// reference. The distributed system, assembled from each rank's owned particles and their ghosts, must have the
// same rows (by particle id), its spmv the same product to 1e-14 relative (the sums run in another order), and
// its scaled CG the same solution to the CG tolerance, on every rank count.
#include "Helpers.hpp"

#include <kmps/Density.hpp>
#include <kmps/Lattice.hpp>
#include <kmps/NeighborList.hpp>
#include <kmps/PressurePoisson.hpp>
#include <kmps/ScaledCG.hpp>
#include <kmps/mpi/DistributedCG.hpp>
#include <kmps/mpi/DistributedPressure.hpp>

#include <KokkosSparse_spmv.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>

namespace
{

using namespace kmps;
using namespace kmps::test;

class Ppe : public RankCollective
{
};

constexpr double cg_tolerance = 1.0e-10;

// A field over the particles, by id alone (the same bits on every rank).
double field( const std::int64_t id ) { return 1.0 + 0.5 * std::sin( 0.37 * static_cast<double>( id ) ); }
double source( const std::int64_t id ) { return std::cos( 0.11 * static_cast<double>( id ) ) + 0.25; }

struct Reference
{
    HostParticles all; // the particles, density = n*
    std::vector<int> row_of_id;
    std::vector<std::int64_t> id_of_row;
    std::vector<int> row_map, entries;
    std::vector<double> values;
    std::vector<double> Av, scale; // A v and |A| |v| per row
    std::vector<double> b, x;      // the CG's right-hand side and solution
    SolveInfo info;
    Operator op;
    PressureParameters par;
    double dt = 0.0;
    int rows() const { return static_cast<int>( id_of_row.size() ); }
};

Reference reference( const Case& c )
{
    Reference ref;
    HostParticles h = generateParticles( c );
    // The fluid off its lattice by up to 5 % of l0 (deterministic by id): rows that differ from one another.
    for ( int i = 0; i < h.size(); ++i )
        if ( h.type[i] == Fluid )
            for ( int a = 0; a < c.dim; ++a )
                h.x[3 * i + a] += 0.05 * c.l0 * std::sin( 1.3 * static_cast<double>( h.id[i] ) + 2.1 * a );
    const int n = h.size();
    auto d = toDevice<Mem>( h );
    ref.op = makeOperator( c.weight, c.dim, c.l0, c.pressure_radius );
    ref.par = { SourceKind::Standard, c.beta, c.gamma, c.surface_threshold, c.density, c.compressibility };
    ref.dt = c.dt_max;
    NeighborSearch<Exec, Mem> search( domainBox( c ), c.dim, ref.op.re, c.l0 );
    NeighborList<Mem> list;
    search.build( Exec(), d.x, n, list );
    numberDensity( Exec(), ref.op, d.x, list, d.density, n );
    PressureAssembly<Exec, Mem> ppe;
    const auto& s = ppe.assemble( Exec(), ref.op, ref.par, ref.dt, d.x, d.type, list, d.density, d.density, d.density, n );
    const int rows = s.unknowns;

    auto n_star = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), d.density );
    auto id = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), d.id );
    ref.all = h;
    ref.all.density.assign( n, 0.0 );
    for ( int i = 0; i < n; ++i )
        ref.all.density[i] = n_star( i ); // toDevice kept the order
    auto particle_of = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), s.particle_of );
    ref.row_of_id.assign( n, -1 );
    ref.id_of_row.resize( rows );
    for ( int r = 0; r < rows; ++r )
    {
        ref.id_of_row[r] = id( particle_of( r ) );
        ref.row_of_id[ref.id_of_row[r]] = r;
    }
    auto rm = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), s.A.graph.row_map );
    auto en = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), s.A.graph.entries );
    auto va = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), s.A.values );
    ref.row_map.assign( rm.data(), rm.data() + rows + 1 );
    ref.entries.assign( en.data(), en.data() + ref.row_map[rows] );
    ref.values.assign( va.data(), va.data() + ref.row_map[rows] );

    // A v with Kokkos Kernels' spmv, as the single-node kokkos-kernels CG takes it.
    Kokkos::View<double*, Mem> v( "v", rows ), y( "y", rows ), b( "b", rows ), x( "x", rows );
    auto vh = Kokkos::create_mirror_view( v );
    auto bh = Kokkos::create_mirror_view( b );
    for ( int r = 0; r < rows; ++r )
    {
        vh( r ) = field( ref.id_of_row[r] );
        bh( r ) = source( ref.id_of_row[r] );
    }
    Kokkos::deep_copy( v, vh );
    Kokkos::deep_copy( b, bh );
    KokkosSparse::spmv( "N", 1.0, s.A, v, 0.0, y );
    auto yh = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), y );
    ref.Av.assign( yh.data(), yh.data() + rows );
    ref.scale.assign( rows, 0.0 );
    for ( int r = 0; r < rows; ++r )
        for ( int k = ref.row_map[r]; k < ref.row_map[r + 1]; ++k )
            ref.scale[r] += std::fabs( ref.values[k] ) * std::fabs( vh( ref.entries[k] ) );

    ScaledCG<Exec, Mem> cg( cg_tolerance, 20000, CGKernels::ThreeKernel );
    ref.info = cg.solve( s.A, b, x );
    auto xh = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), x );
    ref.x.assign( xh.data(), xh.data() + rows );
    ref.b.assign( bh.data(), bh.data() + rows );
    return ref;
}

struct Distributed
{
    mpi::DistributedParticles<Exec, Mem> particles;
    mpi::DistributedPressureSystem<Exec, Mem> system;
    std::vector<std::int64_t> id_of_column; // local column -> particle id
};

Distributed distribute( const Case& c, const Reference& ref )
{
    const auto d = mpi::decomposeCase( MPI_COMM_WORLD, c );
    Distributed out{ mpi::DistributedParticles<Exec, Mem>( d ), {}, {} };
    auto& particles = out.particles;
    particles.setOwnedFromAll( ref.all );
    particles.migrate();
    particles.sortByCell();
    particles.updateHalo();
    const int local = particles.size();
    Kokkos::View<double* [3], Mem> x( "kmps::test::x", local );
    const auto xs = Cabana::slice<mpi::Position>( particles.aosoa() );
    Kokkos::parallel_for(
        "kmps::test::positions", Kokkos::RangePolicy<Exec>( 0, local ), KOKKOS_LAMBDA( const int i ) {
            for ( int a = 0; a < 3; ++a )
                x( i, a ) = xs( i, a );
        } );
    Box region = d.block( d.rank() );
    for ( int a = 0; a < c.dim; ++a )
    {
        region.lo[a] -= d.haloWidth();
        region.hi[a] += d.haloWidth();
    }
    NeighborSearch<Exec, Mem> search( region, c.dim, ref.op.re, c.l0 );
    NeighborList<Mem> list;
    search.build( Exec(), x, local, particles.owned(), list );
    out.system = mpi::assemblePressureMatrix( ref.op, ref.par, ref.dt, particles, x, list );

    const HostParticles h = particles.toHost( true );
    auto pr = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), out.system.particle_of_row );
    auto pg = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), out.system.particle_of_ghost );
    for ( int r = 0; r < out.system.rows; ++r )
        out.id_of_column.push_back( h.id[pr( r )] );
    for ( int g = 0; g < out.system.ghost_columns; ++g )
        out.id_of_column.push_back( h.id[pg( g )] );
    return out;
}

void checkMatrix( const Case& c )
{
    const Reference ref = reference( c );
    Distributed dist = distribute( c, ref );
    const auto& s = dist.system;

    // The rows: every reference row exactly once over the ranks, with the same entries (by particle id).
    std::int64_t rows = s.rows;
    MPI_Allreduce( MPI_IN_PLACE, &rows, 1, MPI_INT64_T, MPI_SUM, MPI_COMM_WORLD );
    EXPECT_EQ( rows, ref.rows() );
    EXPECT_EQ( s.global_rows, ref.rows() );
    auto rm = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), s.A.graph.row_map );
    auto en = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), s.A.graph.entries );
    auto va = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), s.A.values );
    int wrong_rows = 0, wrong_entries = 0;
    for ( int r = 0; r < s.rows; ++r )
    {
        const int R = ref.row_of_id[dist.id_of_column[r]];
        if ( R < 0 )
        {
            ++wrong_rows;
            continue;
        }
        std::map<std::int64_t, double> mine, theirs;
        for ( int k = rm( r ); k < rm( r + 1 ); ++k )
            mine[dist.id_of_column[en( k )]] = va( k );
        for ( int k = ref.row_map[R]; k < ref.row_map[R + 1]; ++k )
            theirs[ref.id_of_row[ref.entries[k]]] = ref.values[k];
        if ( mine.size() != theirs.size() )
        {
            ++wrong_rows;
            continue;
        }
        for ( const auto& [id, v] : theirs )
        {
            const auto it = mine.find( id );
            wrong_entries += it == mine.end() || std::fabs( it->second - v ) > 1.0e-14 * std::fabs( v );
        }
    }
    EXPECT_EQ( wrong_rows, 0 );
    EXPECT_EQ( wrong_entries, 0 );

    // Global ids: rank offsets are contiguous, and a ghost column carries its owner's global row.
    std::vector<std::int64_t> my_ids( dist.id_of_column.begin(), dist.id_of_column.begin() + s.rows );
    auto gc = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), s.global_column );
    std::vector<std::int64_t> my_globals( gc.data(), gc.data() + s.rows );
    const auto ids = allgather( my_ids, MPI_INT64_T );
    const auto globals = allgather( my_globals, MPI_INT64_T );
    std::vector<std::int64_t> global_of_id( ref.all.size(), -1 ), seen( ref.rows(), 0 );
    for ( std::size_t k = 0; k < ids.size(); ++k )
    {
        global_of_id[ids[k]] = globals[k];
        ASSERT_TRUE( globals[k] >= 0 && globals[k] < ref.rows() );
        ++seen[globals[k]];
    }
    EXPECT_EQ( std::count( seen.begin(), seen.end(), 1 ), ref.rows() );
    for ( int r = 0; r < s.rows; ++r )
        EXPECT_EQ( gc( r ), s.offset + r );
    int wrong_ghosts = 0;
    for ( int g = s.rows; g < s.columns(); ++g )
        wrong_ghosts += gc( g ) != global_of_id[dist.id_of_column[g]];
    EXPECT_EQ( wrong_ghosts, 0 );
    // Every rank has rows, and columns from its neighbors.
    EXPECT_GT( s.rows, 0 );
    if ( worldSize() > 1 )
    {
        EXPECT_GT( s.ghost_columns, 0 );
    }

    // The spmv: the owned entries of v set, the ghost columns NaN until the halo brings them.
    auto v = s.columnVector( "v" );
    Kokkos::View<double*, Mem> y( "y", s.rows );
    auto vh = Kokkos::create_mirror_view( v );
    for ( int col = 0; col < s.columns(); ++col )
        vh( col ) = col < s.rows ? field( dist.id_of_column[col] ) : std::nan( "" );
    Kokkos::deep_copy( v, vh );
    mpi::multiply( s, v, y );
    auto yh = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), y );
    double worst = 0.0;
    for ( int r = 0; r < s.rows; ++r )
    {
        const int R = ref.row_of_id[dist.id_of_column[r]];
        if ( R >= 0 )
            worst = std::max( worst, std::fabs( yh( r ) - ref.Av[R] ) / ref.scale[R] );
        else
            worst = std::nan( "" );
    }
    MPI_Allreduce( MPI_IN_PLACE, &worst, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD );
    EXPECT_LE( worst, 1.0e-14 ) << "|y - y_ref| / (|A| |v|)";

    // The scaled CG, from zero.
    auto b = Kokkos::View<double*, Mem>( "b", s.rows );
    auto bh = Kokkos::create_mirror_view( b );
    for ( int r = 0; r < s.rows; ++r )
        bh( r ) = source( dist.id_of_column[r] );
    Kokkos::deep_copy( b, bh );
    auto x = s.columnVector( "x" );
    mpi::DistributedCG<Exec, Mem> cg( cg_tolerance, 20000 );
    const SolveInfo info = cg.solve( s, b, x );
    EXPECT_TRUE( info.converged ) << info.iterations << " iterations, residual " << info.residual;
    EXPECT_TRUE( ref.info.converged );
    auto xh = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), x );
    std::vector<double> my_x( xh.data(), xh.data() + s.rows );
    const auto all_x = allgather( my_x, MPI_DOUBLE );
    std::vector<double> x_dist( ref.rows(), std::nan( "" ) );
    for ( std::size_t k = 0; k < ids.size(); ++k )
        x_dist[ref.row_of_id[ids[k]]] = all_x[k];
    // Its residual in the reference matrix, and its distance from the reference solution.
    double rr = 0.0, bb = 0.0, dd = 0.0, xx = 0.0;
    for ( int R = 0; R < ref.rows(); ++R )
    {
        double ax = 0.0;
        for ( int k = ref.row_map[R]; k < ref.row_map[R + 1]; ++k )
            ax += ref.values[k] * x_dist[ref.entries[k]];
        rr += ( ref.b[R] - ax ) * ( ref.b[R] - ax );
        bb += ref.b[R] * ref.b[R];
        dd += ( x_dist[R] - ref.x[R] ) * ( x_dist[R] - ref.x[R] );
        xx += ref.x[R] * ref.x[R];
    }
    const double residual = std::sqrt( rr / bb ), distance = std::sqrt( dd / xx );
    if ( worldRank() == 0 )
        std::printf( "  %d ranks, %d unknowns: distributed CG %d iterations (residual %.3g, true %.3g), single-rank %d "
                     "(%.3g); |x - x_ref| / |x_ref| = %.3g\n",
                     worldSize(), ref.rows(), info.iterations, info.residual, residual, ref.info.iterations,
                     ref.info.residual, distance );
    EXPECT_LE( residual, 2.0 * cg_tolerance );
    EXPECT_LE( distance, cg_tolerance );
    EXPECT_LE( std::abs( info.iterations - ref.info.iterations ), 2 );
}

// The tank of a case filled to `depth` and no headroom: water in every block of every split of 1 to 4 ranks (the dam
// break's column lies within one rank's block).
Case filled( Case c, const double depth )
{
    Box water;
    water.hi = c.tank_size;
    water.hi[c.dim - 1] = depth;
    c.water = { water };
    c.domain_top = 0.0;
    return c;
}

TEST_F( Ppe, MatchesSingleRank2D ) { checkMatrix( filled( case2d(), 0.6 ) ); }
TEST_F( Ppe, MatchesSingleRank3D ) { checkMatrix( filled( case3d(), 0.45 ) ); }

} // namespace
