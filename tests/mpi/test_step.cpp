// The distributed step against the single-node solver: 10 steps of the 2D dam break (and 5 of a coarse 3D one) on
// every rank count, the particles compared by id. The sums run in other orders on several ranks (lists over owned
// and ghost particles, the CG's dots completed by MPI_Allreduce), so the states agree to round-off, not bits.
#include "Helpers.hpp"

#include <kmps/Geometry.hpp>
#include <kmps/Solver.hpp>
#include <kmps/mpi/DistributedSolver.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace
{

using namespace kmps;
using namespace kmps::test;

class Step : public RankCollective
{
};

// What the distributed step does not run is refused by name, and a preset's key with the preset: the still-water
// files of cases/ set the still-water preset, whose shifting the distributed step lacks.
TEST_F( Step, RefusesWhatItDoesNotRunByName )
{
    EXPECT_NO_THROW( mpi::DistributedSolver<Exec>::refuseUnsupported( case2d() ) );
    EXPECT_NO_THROW( mpi::DistributedSolver<Exec>::refuseUnsupported( loadCase( "still_water_2d.toml",
                                                                           { "method.preset=paper" } ) ) );
    for ( const auto& [sets, key] :
          { std::pair{ std::vector<std::string>{}, std::string( "method.preset = \"still_water\"" ) },
            std::pair{ std::vector<std::string>{ "method.preset=stabilised" },
                       std::string( "method.preset = \"stabilised\"" ) } } )
    {
        try
        {
            mpi::DistributedSolver<Exec>::refuseUnsupported( loadCase( "still_water_2d.toml", sets ) );
            ADD_FAILURE() << key << ": not refused";
        }
        catch ( const std::invalid_argument& e )
        {
            const std::string message = e.what();
            EXPECT_NE( message.find( "method.shifting" ), std::string::npos ) << message;
            EXPECT_NE( message.find( key ), std::string::npos ) << message;
            EXPECT_NE( message.find( "--set method.preset=paper" ), std::string::npos ) << message;
        }
    }
    try
    {
        mpi::DistributedSolver<Exec>::refuseUnsupported( loadCase( "dam_break_2d.toml", { "method.shifting=0.03" } ) );
        ADD_FAILURE() << "shifting not refused";
    }
    catch ( const std::invalid_argument& e )
    {
        EXPECT_EQ( std::string( e.what() ).find( "method.preset" ), std::string::npos ) << e.what();
    }
}

struct Difference
{
    double x = 0.0, u = 0.0, p = 0.0; // largest |difference|: m, m/s, Pa
    double p_scale = 0.0;             // largest |p| of the reference
};

Difference compareById( const HostParticles& a, const HostParticles& b )
{
    Difference d;
    EXPECT_EQ( a.size(), b.size() );
    for ( int i = 0; i < std::min( a.size(), b.size() ); ++i )
    {
        EXPECT_EQ( a.id[i], b.id[i] );
        EXPECT_EQ( a.type[i], b.type[i] );
        for ( int k = 0; k < 3; ++k )
        {
            d.x = std::max( d.x, std::fabs( a.x[3 * i + k] - b.x[3 * i + k] ) );
            d.u = std::max( d.u, std::fabs( a.u[3 * i + k] - b.u[3 * i + k] ) );
        }
        d.p = std::max( d.p, std::fabs( a.p[i] - b.p[i] ) );
        d.p_scale = std::max( d.p_scale, std::fabs( a.p[i] ) );
    }
    return d;
}

void runBoth( const Case& c, const int steps, const double tolerance )
{
    const HostParticles initial = generateParticles( c );
    auto single = createSolver( enabledBackends().back() == "serial" && enabledBackends().size() > 1
                                    ? enabledBackends()[enabledBackends().size() - 2]
                                    : enabledBackends().front(),
                                c, initial );
    mpi::DistributedSolver<Exec> distributed( MPI_COMM_WORLD, c, initial );
    for ( int k = 0; k < steps; ++k )
    {
        const StepInfo a = single->step();
        const StepInfo b = distributed.step();
        EXPECT_NEAR( a.dt, b.dt, 1e-12 * a.dt ) << "step " << k + 1;
        EXPECT_EQ( a.unknowns, b.unknowns ) << "step " << k + 1;
        EXPECT_TRUE( b.cg.converged ) << "step " << k + 1;
    }
    const Difference d = compareById( single->snapshot(), distributed.gatherAll() );
    int fluid = distributed.ownedFluid(), most = 0, total = 0;
    MPI_Allreduce( &fluid, &most, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD );
    MPI_Allreduce( &fluid, &total, 1, MPI_INT, MPI_SUM, MPI_COMM_WORLD );
    if ( worldRank() == 0 )
        std::printf( "[ %d ranks, %s ] after %d steps: |dx| %.2e m, |du| %.2e m/s, |dp| %.2e Pa (|p| up to %.3g Pa); "
                     "fluid per rank max/mean %.2f\n",
                     worldSize(), distributed.decomposition().describe().c_str(), steps, d.x, d.u, d.p, d.p_scale,
                     most * worldSize() / static_cast<double>( total ) );
    EXPECT_LT( d.x, tolerance );
    EXPECT_LT( d.u, tolerance );
    EXPECT_LT( d.p, tolerance * d.p_scale );
}

TEST_F( Step, DamBreak2DTenStepsAgreeWithOneRank ) { runBoth( case2d(), 10, 1e-8 ); }

TEST_F( Step, DamBreak3DFiveStepsAgreeWithOneRank ) { runBoth( case3d(), 5, 1e-8 ); }

} // namespace

namespace
{

// The 2D dam break to t = 0.3 s: the front (x_max and the connected front) on every rank count within 0.5 % of the
// single-node run's, and the same number of steps.
TEST_F( Step, DamBreak2DFrontAtPointThreeSeconds )
{
    const Case c = case2d();
    const HostParticles initial = generateParticles( c );
    auto single = createSolver( enabledBackends().front(), c, initial );
    mpi::DistributedSolver<Exec> distributed( MPI_COMM_WORLD, c, initial );
    long steps_single = 0, steps_distributed = 0;
    while ( single->time() < 0.3 )
    {
        single->step();
        ++steps_single;
    }
    while ( distributed.time() < 0.3 )
    {
        distributed.step();
        ++steps_distributed;
    }
    const Front a = single->front(), b = distributed.front();
    if ( worldRank() == 0 )
        std::printf( "[ %d ranks ] front at t = 0.3 s after %ld / %ld steps: x_max %.6f / %.6f m, connected %.6f / "
                     "%.6f m; halo and lists built %ld times\n",
                     worldSize(), steps_single, steps_distributed, a.x_max, b.x_max, a.x_connected, b.x_connected,
                     distributed.phaseTimes().halo_builds );
    EXPECT_EQ( steps_single, steps_distributed );
    EXPECT_NEAR( b.x_max, a.x_max, 0.005 * a.x_max );
    EXPECT_NEAR( b.x_connected, a.x_connected, 0.005 * a.x_connected );
    // The probes read the same pressures (to the CG tolerance's effect on p).
    const auto pa = single->probes(), pb = distributed.probes();
    ASSERT_EQ( pa.size(), pb.size() );
    for ( std::size_t k = 0; k < pa.size(); ++k )
    {
        EXPECT_NEAR( pb[k].average, pa[k].average, 1e-3 * std::max( 1.0, std::fabs( pa[k].average ) ) );
        EXPECT_NEAR( pb[k].particle, pa[k].particle, 1e-3 * std::max( 1.0, std::fabs( pa[k].particle ) ) );
    }
}

// A state taken on every rank continues on fewer ranks (a communicator of ranks 0 .. R'-1) and on one rank of the
// single-node solver, the same as the run that never stopped, to round-off.
TEST_F( Step, StateContinuesOnOtherRankCounts )
{
    const Case c = case2d();
    const HostParticles initial = generateParticles( c );
    mpi::DistributedSolver<Exec> whole( MPI_COMM_WORLD, c, initial );
    for ( int k = 0; k < 10; ++k )
        whole.step();
    const SolverState at10 = whole.state();
    for ( int k = 0; k < 5; ++k )
        whole.step();
    const HostParticles reference = whole.gatherAll();

    // The single-node solver from the distributed state.
    auto single = createSolver( enabledBackends().front(), c, initial );
    single->restore( at10 );
    for ( int k = 0; k < 5; ++k )
        single->step();
    const Difference d1 = compareById( reference, single->snapshot() );
    EXPECT_LT( d1.x, 1e-10 );
    EXPECT_LT( d1.p, 1e-8 * d1.p_scale );

    // R' = max(1, R - 1) ranks.
    const int fewer = std::max( 1, worldSize() - 1 );
    MPI_Comm sub;
    MPI_Comm_split( MPI_COMM_WORLD, worldRank() < fewer ? 0 : MPI_UNDEFINED, worldRank(), &sub );
    if ( sub != MPI_COMM_NULL )
    {
        mpi::DistributedSolver<Exec> next( sub, c, initial );
        next.restore( at10 );
        for ( int k = 0; k < 5; ++k )
            next.step();
        const Difference d2 = compareById( reference, next.gatherAll() );
        if ( worldRank() == 0 )
            std::printf( "[ %d -> %d ranks and -> single node ] 5 steps after a restart at step 10: |dx| %.2e / %.2e m, "
                         "|dp| %.2e / %.2e Pa\n",
                         worldSize(), fewer, d2.x, d1.x, d2.p, d1.p );
        EXPECT_LT( d2.x, 1e-10 );
        EXPECT_LT( d2.p, 1e-8 * d2.p_scale );
        EXPECT_EQ( next.steps(), 15 );
        MPI_Comm_free( &sub );
    }
}

} // namespace

namespace
{

// solver.method = "amg-pcg" on ranks: hypre's BoomerAMG-PCG across the same communicator solves the distributed
// PPE to the same tolerance in far fewer iterations; 10 steps agree with the single-node scaled CG by id.
TEST_F( Step, AmgPcgAcrossRanksAgreesWithTheScaledCG )
{
    if ( !hypreMissing().empty() )
        GTEST_SKIP() << hypreMissing();
    const Case scg = case2d();
    const Case amg = loadCase( "dam_break_2d.toml", { "solver.method=\"amg-pcg\"" } );
    const HostParticles initial = generateParticles( scg );
    auto single = createSolver( enabledBackends().front(), scg, initial );
    mpi::DistributedSolver<Exec> distributed( MPI_COMM_WORLD, amg, initial );
    int scg_iterations = 0, amg_iterations = 0;
    for ( int k = 0; k < 10; ++k )
    {
        scg_iterations += single->step().cg.iterations;
        const StepInfo b = distributed.step();
        EXPECT_TRUE( b.cg.converged ) << "step " << k + 1;
        amg_iterations += b.cg.iterations;
    }
    const Difference d = compareById( single->snapshot(), distributed.gatherAll() );
    if ( worldRank() == 0 )
        std::printf( "[ %d ranks ] AMG-PCG %.1f it/step (setup %.2f ms/step on rank 0), scaled CG %.1f: after 10 "
                     "steps |dx| %.2e m, |dp| %.2e Pa\n",
                     worldSize(), amg_iterations / 10.0, 1e3 * distributed.phaseTimes().amg_setup / 10.0,
                     scg_iterations / 10.0, d.x, d.p );
    EXPECT_LT( amg_iterations, scg_iterations / 4 );
    EXPECT_LT( d.x, 1e-8 );
    EXPECT_LT( d.p, 1e-5 * d.p_scale );
}

} // namespace
