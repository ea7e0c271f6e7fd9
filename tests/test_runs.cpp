// Whole runs through the solver: still water (hydrostatics), the 2D dam break, reproducibility, and a frame
// written to HDF5 and read back.
#include <kmps/io/Case.hpp>
#include <kmps/io/Checkpoint.hpp>
#include <kmps/Geometry.hpp>
#include <kmps/io/Output.hpp>
#include <kmps/Solver.hpp>

#include "Harness.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

using namespace kmps;

namespace
{
Case caseFile( const std::string& name, const std::vector<std::string>& overrides = {} )
{
    return readCase( std::string( KMPS_CASES_DIR ) + "/" + name, overrides );
}
int countFluid( const HostParticles& h )
{
    int n = 0;
    for ( int t : h.type )
        n += t == Fluid;
    return n;
}
// The fluid's RMS speed.
double fluidRmsSpeed( const HostParticles& s )
{
    double u2 = 0.0;
    int fluid = 0;
    for ( int i = 0; i < s.size(); ++i )
        if ( s.type[i] == Fluid )
        {
            for ( int a = 0; a < 3; ++a )
                u2 += s.u[3 * i + a] * s.u[3 * i + a];
            ++fluid;
        }
    return std::sqrt( u2 / fluid );
}

// The mean of f(snapshot) over frames every 0.05 s from t = `from` to `to`, the solver stepped there.
template <class F>
double meanOverFrames( SolverBase& solver, const double from, const double to, F&& f )
{
    double sum = 0.0;
    int frames = 0;
    for ( int frame = 1; 0.05 * frame <= to + 1e-9; ++frame )
    {
        while ( solver.time() < 0.05 * frame - 1e-9 )
            solver.step();
        if ( 0.05 * frame < from - 1e-9 )
            continue;
        sum += f( solver.snapshot() );
        ++frames;
    }
    return sum / frames;
}
// The still-water preset as the twenty-fifth landing left it: the lattice's reference density (the preset since
// then takes the water's, README, Still water; on a lattice the same value, to roundoff). The tests of the step at
// rest's mechanisms run it, with the figures they were measured at.
std::vector<std::string> exactRestPreset( std::vector<std::string> more = {} )
{
    std::vector<std::string> sets = { "method.preset=still_water", "method.source_reference=lattice" };
    sets.insert( sets.end(), more.begin(), more.end() );
    return sets;
}

} // namespace

template <class ExecutionSpace>
class Runs : public ::testing::Test
{
};
TYPED_TEST_SUITE( Runs, test::Backends, test::BackendName );

// The paper's scheme: the floor pressure of a still layer H deep, averaged over 0.3-0.8 s (after the start-up
// transient), is rho g H within 2 %; so is the pressure at mid-depth, rho g H / 2.
TYPED_TEST( Runs, HydrostaticStillWater2D )
{
    const Case c = caseFile( "still_water_2d.toml", { "method.preset=paper" } );
    auto solver = createSolver( test::backendName<TypeParam>(), c, generateParticles( c ) );
    double floor = 0.0, mid = 0.0;
    int samples = 0;
    while ( solver->time() < 0.8 )
    {
        solver->step();
        if ( solver->time() > 0.3 )
        {
            const auto probes = solver->probes();
            floor += probes[0].average;
            mid += probes[1].average;
            ++samples;
        }
    }
    const double g = 9.81, H = 0.3;
    floor /= samples;
    mid /= samples;
    EXPECT_NEAR( floor / ( c.density * g * H ), 1.0, 0.02 ) << "floor " << floor << " Pa";
    EXPECT_NEAR( mid / ( c.density * g * H / 2 ), 1.0, 0.02 ) << "mid-depth " << mid << " Pa";
}

// The free surface's p = 0 at the top row's centres, half a spacing below the water's surface, puts the floor's
// pressure that much short of rho g (H - y) (issue 8's bottom error: the fluid within 1.5 l0 of the floor against
// rho g (H - their mean height), H = 0.3 m = 25 l0, here -2.5 % over 0.3-0.8 s with the surface scheme);
// method.surface_pressure = "hydrostatic" gives the top row the pressure of that half spacing (README, Still water:
// +0.07 % here).
TYPED_TEST( Runs, SurfacePressurePutsTheFloorAtTheWatersDepth )
{
    const std::vector<std::string> surface_scheme = {
        "method.preset=stabilised",       "method.gradient=corrected",      "method.surface_threshold=0.9",
        "method.wall_surface_distance=1.2", "method.surface_density_term=false", "method.repulsion=all",
        "method.shifting_radius=2",       "method.shifting_surface=tangential" };
    for ( const bool hydrostatic : { false, true } )
    {
        auto sets = surface_scheme;
        sets.push_back( std::string( "method.surface_pressure=" ) + ( hydrostatic ? "hydrostatic" : "zero" ) );
        const Case c = caseFile( "still_water_2d.toml", sets );
        auto solver = createSolver( test::backendName<TypeParam>(), c, generateParticles( c ) );
        const double rho_g = c.density * 9.81, H = 0.3;
        int fewest = 1 << 30; // the fewest fluid particles near the floor in a frame
        const double error = meanOverFrames( *solver, 0.3, 0.8, [&]( const HostParticles& s ) {
            double p = 0.0, y = 0.0;
            int near = 0;
            for ( int i = 0; i < s.size(); ++i )
                if ( s.type[i] == Fluid && s.x[3 * i + 1] < 1.5 * c.l0 )
                {
                    p += s.p[i];
                    y += s.x[3 * i + 1];
                    ++near;
                }
            fewest = std::min( fewest, near );
            return near > 0 ? p / ( rho_g * ( H * near - y ) ) - 1.0 : 0.0;
        } );
        ASSERT_GT( fewest, 30 );
        if ( hydrostatic )
            EXPECT_LT( std::abs( error ), 0.005 ) << "bottom error " << 100 * error << " %";
        else
            EXPECT_LT( error, -0.015 ) << "bottom error " << 100 * error << " %: half a spacing short";
    }
}

// Still water (README, Still water): the nineteenth landing's method.preset = "still_water" (the stabilised
// preset with the corrected gradient, beta_s = 0.9, the repulsion over every neighbor, shifting at 2 l0, the three
// hydrostatic options and the compatible source density; the twenty-first landing's three keys at the paper's
// values), the fluid's RMS speed over 0.5-1 s: below 2 mm/s (1.1 measured); with the
// paper's source of n instead (the PPE's response to the positions not the transpose of the gradient) above
// 6 mm/s (27.7).
TYPED_TEST( Runs, CompatibleSourceDensityKeepsStillWaterStill )
{
    for ( const bool compatible : { true, false } )
    {
        const auto sets = exactRestPreset(
            { "method.gravity_in_source=true", "method.surface_density_term=true", "method.dry_wall_pressure=zero",
              std::string( "method.source_density=" ) + ( compatible ? "compatible" : "standard" ) } );
        const Case c = caseFile( "still_water_2d.toml", sets );
        auto solver = createSolver( test::backendName<TypeParam>(), c, generateParticles( c ) );
        const double rms = meanOverFrames( *solver, 0.5, 1.0, fluidRmsSpeed );
        if ( compatible )
            EXPECT_LT( rms, 2.0e-3 ) << "RMS speed over 0.5-1 s " << 1000 * rms << " mm/s";
        else
            EXPECT_GT( rms, 6.0e-3 ) << "RMS speed over 0.5-1 s " << 1000 * rms << " mm/s";
    }
}

// One step of the still-water preset from the lattice at rest (README, Still water; without the surface density
// term, which reads the top rows' cut neighborhood as expansion): the hydrostatic Laplacian's rows hold the
// water up by themselves, and the compression of the step's fall, dt^2 g, in x* adds that pressure a second time
// (measured: 2.16 and 2.04 times rho g (H - y) below the top three rows, the water thrown up at 11.8 and 11.0
// mm/s RMS, 2D and 3D). method.gravity_in_source = false leaves it out: the fluid below the top three rows within
// 3 % of rho g (H - y) on average (-0.13 % in 2D, +0.83 % in 3D measured) and the RMS speed below 1 mm/s (0.035
// and 0.22). What is left comes from the wall particles above the water, whose p = 0 in the rows is no value of
// the hydrostatic field, and in 3D from the wall particles at the tank's vertical edges up to two spacings above
// the water, to whom the dummies give n* above beta_s n0 and so an unknown; method.dry_wall_pressure =
// "hydrostatic" takes the unknown from a wall particle above every fluid particle within re and gives the walls
// without one the field's extrapolation: the step at rest is then exact to the CG's tolerance (measured: p within
// 1.3e-9 of rho g (H - y) in 2D and 7.7e-10 in 3D, the speed 0 and 6e-12 m/s RMS).
TYPED_TEST( Runs, GravityOutOfTheSourceMakesRestAStateOfTheStep )
{
    for ( const int dim : { 2, 3 } )
        for ( const int variant : { 0, 1, 2 } ) // gravity in the source; out of it; out, with the dry walls
        {
            auto sets = exactRestPreset( { "method.surface_density_term=false",
                                           std::string( "method.gravity_in_source=" ) +
                                               ( variant == 0 ? "true" : "false" ) } );
            sets.push_back( std::string( "method.dry_wall_pressure=" ) + ( variant == 2 ? "hydrostatic" : "zero" ) );
            const Case c = caseFile( dim == 2 ? "still_water_2d.toml" : "still_water_3d.toml", sets );
            auto solver = createSolver( test::backendName<TypeParam>(), c, generateParticles( c ) );
            solver->step();
            const auto s = solver->snapshot();
            const int up = dim - 1;
            const double H = dim == 2 ? 0.3 : 0.2, rho_g = c.density * 9.81;
            double ratio = 0.0, worst = 0.0;
            int deep = 0;
            for ( int i = 0; i < s.size(); ++i )
                if ( s.type[i] == Fluid )
                {
                    if ( s.x[3 * i + up] < H - 3.0 * c.l0 )
                    {
                        const double q = s.p[i] / ( rho_g * ( H - s.x[3 * i + up] ) );
                        ratio += q;
                        worst = std::max( worst, std::abs( q - 1.0 ) );
                        ++deep;
                    }
                }
            const double rms = fluidRmsSpeed( s );
            ratio /= deep;
            const std::string what = std::to_string( dim ) + "D, variant " + std::to_string( variant );
            if ( variant == 0 )
            {
                EXPECT_GT( rms, 5.0e-3 ) << what << ": RMS speed " << 1000 * rms << " mm/s";
                EXPECT_GT( ratio, 1.5 ) << what << ": p / rho g (H - y) " << ratio;
            }
            else if ( variant == 1 )
            {
                EXPECT_LT( rms, 1.0e-3 ) << what << ": RMS speed " << 1000 * rms << " mm/s";
                EXPECT_NEAR( ratio, 1.0, 0.03 ) << what << ": p / rho g (H - y) " << ratio;
            }
            else
            {
                EXPECT_LT( rms, 1.0e-8 ) << what << ": RMS speed " << rms << " m/s";
                EXPECT_LT( worst, 1.0e-7 ) << what << ": p / rho g (H - y) off by " << worst;
            }
        }
}

// 3D still water kicked off rest (README, Still water): a random velocity of 1 mm/s RMS given to the fluid of
// still_water_3d.toml (10 layers) at t = 0. With the twenty-fifth landing's still-water preset, whose three keys
// make the step at rest exact (gravity_in_source = false, surface_density_term = false, dry_wall_pressure =
// "hydrostatic"), the fluid's RMS speed over 0.5-1 s stays below 2 mm/s (0.84 measured); with those keys at the
// paper's values (the preset before the twenty-first landing), driven from the tank's vertical edges, above 10 mm/s
// (21.2).
TYPED_TEST( Runs, ThreeDimensionalStillWaterStaysNearAKick )
{
    for ( const bool exact : { true, false } )
    {
        auto sets = exactRestPreset();
        if ( !exact )
            for ( const char* key : { "method.gravity_in_source=true", "method.surface_density_term=true",
                                      "method.dry_wall_pressure=zero" } )
                sets.push_back( key );
        const Case c = caseFile( "still_water_3d.toml", sets );
        auto h = generateParticles( c );
        h.u.assign( 3 * h.size(), 0.0 );
        std::mt19937 rng( 1 );
        std::normal_distribution<double> kick( 0.0, 1.0e-3 / std::sqrt( 3.0 ) );
        for ( int i = 0; i < h.size(); ++i )
            if ( h.type[i] == Fluid )
                for ( int a = 0; a < 3; ++a )
                    h.u[3 * i + a] = kick( rng );
        auto solver = createSolver( test::backendName<TypeParam>(), c, h );
        const double rms = meanOverFrames( *solver, 0.5, 1.0, fluidRmsSpeed );
        if ( exact )
            EXPECT_LT( rms, 2.0e-3 ) << "RMS speed over 0.5-1 s " << 1000 * rms << " mm/s";
        else
            EXPECT_GT( rms, 1.0e-2 ) << "RMS speed over 0.5-1 s " << 1000 * rms << " mm/s";
    }
}

// The paper's 2D dam break to t = 0.3 s: finite, fluid count conserved, the front advancing.
TYPED_TEST( Runs, DamBreak2DTo0p3s )
{
    const Case c = caseFile( "dam_break_2d.toml" );
    const HostParticles initial = generateParticles( c );
    ASSERT_EQ( countFluid( initial ), 1458 ) << "27 x 54 fluid particles, as in the paper";
    auto solver = createSolver( test::backendName<TypeParam>(), c, initial );
    double front = solver->front().x_max, front_at_01 = 0.0;
    while ( solver->time() < 0.3 )
    {
        const StepInfo info = solver->step();
        ASSERT_TRUE( info.cg.converged ) << "step " << info.step;
        if ( front_at_01 == 0.0 && solver->time() >= 0.1 )
            front_at_01 = solver->front().x_max;
    }
    const HostParticles end = solver->snapshot();
    EXPECT_EQ( countFluid( end ), 1458 );
    for ( double v : end.x )
        ASSERT_TRUE( std::isfinite( v ) );
    for ( double v : end.p )
        ASSERT_TRUE( std::isfinite( v ) );
    const double a = 0.324;
    const double z = solver->front().x_max;
    EXPECT_GT( front_at_01, front + 0.5 * c.l0 ) << "the front moves by t = 0.1 s";
    EXPECT_GT( z, front_at_01 + 0.1 ) << "and keeps moving";
    // By t = 0.3 s (T = 2.33) the column has spread: Martin & Moyce measured Z = 2.6-2.8 there.
    EXPECT_GT( ( z + 0.5 * c.l0 ) / a, 2.0 );
    EXPECT_LT( ( z + 0.5 * c.l0 ) / a, 4.0 );
}

// The neighbor lists' skin changes nothing but speed: a list with a skin holds every pair within each radius at
// every use (a missing pair would change n* by a whole weight, and p with it), and its extra pairs weigh exactly
// zero. Only the order of the terms may differ (it follows the cells, whose size includes the skin, and the rebuild
// times), hence roundoff (seen: 7e-13 in position, 2e-10 in pressure at t = 0.2 s; it grows chaotically later).
// Skin 0 rebuilds each list at every use.
TYPED_TEST( Runs, NeighborSkinChangesOnlyRoundoff )
{
    HostParticles result[2];
    long steps[2] = { 0, 0 };
    const char* skins[2] = { "method.neighbor_skin=0.0", "method.neighbor_skin=0.8" };
    for ( int r = 0; r < 2; ++r )
    {
        const Case c = caseFile( "dam_break_2d.toml", { skins[r] } );
        auto solver = createSolver( test::backendName<TypeParam>(), c, generateParticles( c ) );
        solver->setProfiling( true );
        while ( solver->time() < 0.2 )
            solver->step();
        steps[r] = solver->stageTimes().steps;
        const long velocity = solver->stageTimes().velocity_list_builds;
        const long unskinned = solver->stageTimes().velocity_list_builds_without_skin;
        const long pressure = solver->stageTimes().pressure_list_builds;
        if ( r == 0 )
        {
            // (not at the first step's, where nothing has moved since the constructor built it)
            EXPECT_EQ( velocity, steps[r] - 1 ) << "skin 0: the velocity list rebuilt at its one use per step";
            EXPECT_EQ( unskinned, velocity );
            EXPECT_GE( pressure, 2 * steps[r] ) << "skin 0: the pressure list rebuilt at each of its two uses";
        }
        else
        {
            EXPECT_LT( pressure, steps[r] / 2 ) << "skin 0.8 l0: the pressure list reused";
            // The velocity list keeps its skin while the flow is slow, and is built without it once the fastest
            // particle moves 0.2 l0 a step (Courant 0.2), where the skin of 0.8 l0 would not pay (skinThatPays):
            // both kinds of list in one run, each giving the sums of an exact one.
            EXPECT_LT( velocity, steps[r] - 1 ) << "skin 0.8 l0: the velocity list reused early on";
            EXPECT_GT( unskinned, 0 ) << "and built without its skin later";
            EXPECT_LT( unskinned, velocity );
        }
        result[r] = solver->snapshot();
    }
    EXPECT_EQ( steps[0], steps[1] );
    auto relative = []( const std::vector<double>& a, const std::vector<double>& b ) {
        double d = 0.0, m = 0.0;
        for ( std::size_t i = 0; i < a.size(); ++i )
        {
            d = std::max( d, std::abs( a[i] - b[i] ) );
            m = std::max( m, std::abs( a[i] ) );
        }
        return d / m;
    };
    EXPECT_LT( relative( result[0].x, result[1].x ), 1.0e-10 );
    EXPECT_LT( relative( result[0].u, result[1].u ), 1.0e-8 );
    EXPECT_LT( relative( result[0].p, result[1].p ), 1.0e-7 );
    std::printf( "skin 0 vs 0.8 l0 at t = 0.2 s: position %.2e, velocity %.2e, pressure %.2e (relative)\n",
                 relative( result[0].x, result[1].x ), relative( result[0].u, result[1].u ),
                 relative( result[0].p, result[1].p ) );
}

// A fluid particle alone (on the free surface: p = 0) falling onto a 3D floor over the middle of a square of wall
// particles, and one thrown at a side wall the same way. The collision distance (0.5 l0) does not reach wall
// particles l0/sqrt(2) and more away: with method.wall_clearance = 0 both go through the wall lattice, as fluid did
// in the 3D dam break. With 0.25 l0 (the 3D cases' value) neither centre comes closer to a wall plane than that.
TYPED_TEST( Runs, WallsHoldFluidBetweenWallParticles )
{
    for ( const double clearance : { 0.0, 0.25 } )
    {
        const Case c = caseFile( "still_water_3d.toml", { "method.preset=paper",
                                                             "method.wall_clearance=" + std::to_string( clearance ) } );
        const HostParticles lattice = generateParticles( c );
        HostParticles h;
        h.dim = 3;
        auto add = [&]( const double* x, const double* u, const int type ) {
            h.x.insert( h.x.end(), x, x + 3 );
            h.u.insert( h.u.end(), u, u + 3 );
            h.type.push_back( type );
            h.id.push_back( static_cast<std::int64_t>( h.id.size() ) );
        };
        const double l0 = c.l0, zero[3] = { 0.0, 0.0, 0.0 };
        // Over the middle of the floor's square around (8 l0, 8 l0), 0.3 l0 above its plane, falling; beside the
        // middle of the side wall's square around (4 l0, 5 l0), 0.3 l0 from its plane, moving into it.
        const double fall_x[3] = { 8.0 * l0, 8.0 * l0, 0.3 * l0 }, fall_u[3] = { 0.0, 0.0, -0.5 };
        const double side_x[3] = { 0.3 * l0, 4.0 * l0, 5.0 * l0 }, side_u[3] = { -0.5, 0.0, 0.0 };
        add( fall_x, fall_u, Fluid );
        add( side_x, side_u, Fluid );
        for ( int i = 0; i < lattice.size(); ++i )
            if ( lattice.type[i] != Fluid )
                add( &lattice.x[3 * i], zero, lattice.type[i] );
        h.p.assign( h.size(), 0.0 );
        h.density.assign( h.size(), 0.0 );
        auto solver = createSolver( test::backendName<TypeParam>(), c, h );
        double floor_min = 1.0, side_min = 1.0;
        while ( solver->time() < 0.3 )
        {
            solver->step();
            const HostParticles now = solver->snapshot();
            for ( int i = 0; i < now.size(); ++i )
                if ( now.id[i] == 0 )
                    floor_min = std::min( floor_min, now.x[3 * i + 2] );
                else if ( now.id[i] == 1 )
                    side_min = std::min( side_min, now.x[3 * i] );
        }
        if ( clearance == 0.0 )
        {
            EXPECT_LT( floor_min, 0.0 ) << "no clearance: through the floor";
            EXPECT_LT( side_min, 0.0 ) << "no clearance: through the side wall";
        }
        else
        {
            EXPECT_GE( floor_min, clearance * l0 - 1.0e-15 );
            EXPECT_GE( side_min, clearance * l0 - 1.0e-15 );
        }
        std::printf( "wall_clearance %.2f l0: lowest %.3f l0 over the floor, nearest %.3f l0 to the side wall\n",
                     clearance, floor_min / l0, side_min / l0 );
    }
}

// Same backend, same thread count: the same bits, run to run.
TYPED_TEST( Runs, BitIdenticalRunToRun )
{
    const Case c = caseFile( "dam_break_2d.toml" );
    const HostParticles initial = generateParticles( c );
    HostParticles result[2];
    for ( auto& r : result )
    {
        auto solver = createSolver( test::backendName<TypeParam>(), c, initial );
        for ( int k = 0; k < 60; ++k )
            solver->step();
        r = solver->snapshot();
    }
    EXPECT_EQ( result[0].x, result[1].x );
    EXPECT_EQ( result[0].u, result[1].u );
    EXPECT_EQ( result[0].p, result[1].p );
}

// A state given back to a solver continues it to the bit (the checkpoint's promise, in memory).
TYPED_TEST( Runs, StateRestoredContinuesToTheBit )
{
    const Case c = caseFile( "dam_break_2d.toml" );
    const HostParticles initial = generateParticles( c );
    auto straight = createSolver( test::backendName<TypeParam>(), c, initial );
    auto split = createSolver( test::backendName<TypeParam>(), c, initial );
    for ( int k = 0; k < 37; ++k )
    {
        straight->step();
        split->step();
    }
    const SolverState s = split->state();
    auto resumed = createSolver( test::backendName<TypeParam>(), c, initial );
    resumed->restore( s );
    for ( int k = 0; k < 23; ++k )
    {
        straight->step();
        resumed->step();
    }
    EXPECT_EQ( straight->snapshot().x, resumed->snapshot().x );
    EXPECT_EQ( straight->snapshot().u, resumed->snapshot().u );
    EXPECT_EQ( straight->snapshot().p, resumed->snapshot().p );
    EXPECT_EQ( straight->time(), resumed->time() );

    SolverState other = s;
    other.type.pop_back();
    EXPECT_THROW( resumed->restore( other ), std::runtime_error ) << "a state of another case is refused";
}

// The skin the velocity list was built with goes with a state and a checkpoint file: once the flow is fast the 2D
// dam break builds it without the skin (skinThatPays), and a restored solver keeps that list (rebuilt at its
// reference positions with its cutoff) instead of taking the case's skin, under which the list would be reused
// where the run rebuilt it.
TYPED_TEST( Runs, VelocityListSkinGoesWithTheState )
{
    const Case c = caseFile( "dam_break_2d.toml" );
    const HostParticles initial = generateParticles( c );
    auto solver = createSolver( test::backendName<TypeParam>(), c, initial );
    EXPECT_EQ( solver->state().velocity_skin, c.neighbor_skin * c.l0 ) << "at rest: the skin pays";
    for ( int k = 0; k < 200; ++k )
        solver->step();
    const SolverState s = solver->state();
    EXPECT_EQ( s.velocity_skin, 0.0 ) << "at t = 0.2 s the fastest particle moves 0.2 l0 a step";
    auto resumed = createSolver( test::backendName<TypeParam>(), c, initial );
    resumed->restore( s );
    EXPECT_EQ( resumed->state().velocity_skin, 0.0 );

    const std::string path = ( std::filesystem::temp_directory_path() / "kmps_test_velocity_skin.h5" ).string();
    Checkpoint written;
    written.state = s;
    written.backend = test::backendName<TypeParam>();
    writeCheckpoint( path, written );
    EXPECT_EQ( readCheckpoint( path ).state.velocity_skin, 0.0 );
    written.state.velocity_skin = -1.0; // as a checkpoint of an earlier landing: no attribute, the case's skin
    writeCheckpoint( path, written );
    EXPECT_LT( readCheckpoint( path ).state.velocity_skin, 0.0 );
    std::filesystem::remove( path );
}

// Each kind of failure stops the step it happens in, with the particle ids in the message.
TYPED_TEST( Runs, BlowUpsAreCaughtInTheirStep )
{
    const Case c = caseFile( "dam_break_2d.toml" );
    const HostParticles initial = generateParticles( c );
    auto fresh = [&]( const Case& k ) {
        auto solver = createSolver( test::backendName<TypeParam>(), k, initial );
        solver->step();
        return solver;
    };
    auto expectBlowUp = [&]( SolverBase& solver, const std::vector<std::string>& words ) {
        try
        {
            solver.step();
            ADD_FAILURE() << "no blow-up";
        }
        catch ( const BlowUp& e )
        {
            for ( const auto& w : words )
                EXPECT_NE( std::string( e.what() ).find( w ), std::string::npos ) << e.what();
        }
    };
    // The first fluid particle (in the solver's order) given a NaN velocity, or put far outside the tank.
    {
        auto solver = fresh( c );
        SolverState s = solver->state();
        s.u[0] = std::nan( "" );
        solver->restore( s );
        expectBlowUp( *solver, { "non-finite", "ids " + std::to_string( s.id[0] ), "step 2" } );
    }
    // A fluid particle put far outside the tank: a blow-up with tank.on_escape = "stop"; by default it is
    // reported by the step and taken out, and the run goes on without it.
    {
        auto solver = fresh( caseFile( "dam_break_2d.toml", { "tank.on_escape=stop" } ) );
        SolverState s = solver->state();
        s.x[3 * 5] = -10.0;
        solver->restore( s );
        expectBlowUp( *solver, { "left the domain", "ids " + std::to_string( s.id[5] ) } );
    }
    {
        auto solver = fresh( c );
        SolverState s = solver->state();
        s.x[3 * 5] = -10.0;
        solver->restore( s );
        const StepInfo info = solver->step();
        ASSERT_EQ( info.escaped, std::vector<std::int64_t>{ s.id[5] } );
        auto rest = withoutParticles( test::backendName<TypeParam>(), c, *solver, info.escaped );
        ASSERT_EQ( rest->numParticles(), initial.size() - 1 );
        EXPECT_EQ( rest->time(), solver->time() );
        // Every other particle as it was, and the run goes on from there.
        const HostParticles before = solver->snapshot(), after = rest->snapshot();
        for ( int i = 0, k = 0; i < before.size(); ++i )
        {
            if ( before.id[i] == s.id[5] )
                continue;
            ASSERT_EQ( after.id[k], before.id[i] );
            for ( int a = 0; a < 3; ++a )
                ASSERT_EQ( after.x[3 * k + a], before.x[3 * i + a] ) << "particle id " << before.id[i];
            ++k;
        }
        // Taken out in place, the solver goes on as the one built anew does, to the bit.
        solver->removeParticles( info.escaped );
        ASSERT_EQ( solver->numParticles(), initial.size() - 1 );
        for ( int k = 0; k < 5; ++k )
        {
            const StepInfo next = rest->step(), same = solver->step();
            EXPECT_TRUE( next.escaped.empty() );
            EXPECT_TRUE( next.cg.converged );
            EXPECT_EQ( same.cg.iterations, next.cg.iterations ) << "step " << k;
        }
        EXPECT_EQ( countFluid( rest->snapshot() ), countFluid( initial ) - 1 );
        const HostParticles a = solver->snapshot(), b = rest->snapshot();
        ASSERT_EQ( a.id, b.id );
        for ( std::size_t k = 0; k < a.x.size(); ++k )
            ASSERT_EQ( a.x[k], b.x[k] ) << "coordinate " << k % 3 << " of particle id " << a.id[k / 3];
        for ( std::size_t k = 0; k < a.p.size(); ++k )
            ASSERT_EQ( a.p[k], b.p[k] ) << "particle id " << a.id[k];
    }
    // A CG capped at one iteration: the third unconverged step in a row is the failure.
    {
        const Case k = caseFile( "dam_break_2d.toml",
                                 { "solver.max_iterations=1", "solver.max_unconverged_steps=3" } );
        auto solver = fresh( k );
        EXPECT_NO_THROW( solver->step() );
        expectBlowUp( *solver, { "steps running", "3 steps" } );
    }
    // A speed that makes the CFL step shorter than time.dt_min.
    {
        const Case k = caseFile( "dam_break_2d.toml", { "time.dt_min=\"5e-4 s\"" } );
        auto solver = fresh( k );
        SolverState s = solver->state();
        s.u[3 * 7] = 10.0; // C l0 / u = 0.2 * 0.012 / 10 = 2.4e-4 s
        s.u_max = 10.0;
        solver->restore( s );
        expectBlowUp( *solver, { "dt_min", "particle id " + std::to_string( s.id[7] ) } );
    }
}

TEST( Frames, HDF5RoundTrip )
{
    const Case c = caseFile( "dam_break_2d.toml" );
    HostParticles h = generateParticles( c );
    for ( int i = 0; i < h.size(); ++i )
    {
        h.p[i] = 0.5 * i;
        h.density[i] = 1.0 + 1.0e-3 * i;
        h.u[3 * i + 1] = -1.0e-2 * i;
    }
    const auto dir = std::filesystem::temp_directory_path() / "kmps_frame_test";
    std::filesystem::create_directories( dir );
    const std::string path = ( dir / "frame.h5" ).string();
    writeFrame( path, h, 0.125, 42 );
    const Frame f = readFrame( path );
    EXPECT_EQ( f.time, 0.125 );
    EXPECT_EQ( f.step, 42 );
    EXPECT_EQ( f.particles.dim, 2 );
    EXPECT_EQ( f.particles.x, h.x );
    EXPECT_EQ( f.particles.u, h.u );
    EXPECT_EQ( f.particles.p, h.p );
    EXPECT_EQ( f.particles.density, h.density );
    EXPECT_EQ( f.particles.type, h.type );
    EXPECT_EQ( f.particles.id, h.id );
    EXPECT_FALSE( std::filesystem::exists( path + ".part" ) );
    std::filesystem::remove_all( dir );
}

TEST( Geometry, TankLayersAndCounts )
{
    const Case c = caseFile( "dam_break_2d.toml" );
    const HostParticles h = generateParticles( c );
    int wall = 0, dummy = 0;
    double ymin = 1.0;
    for ( int i = 0; i < h.size(); ++i )
    {
        wall += h.type[i] == Wall;
        dummy += h.type[i] == Dummy;
        ymin = std::min( ymin, h.x[3 * i + 1] );
    }
    // 1 wall + 3 dummy layers below the floor: the lowest centre is 3.5 l0 under it.
    EXPECT_NEAR( ymin, -3.5 * c.l0, 1.0e-12 );
    // Inner tank 135 x 80 cells: the wall layer is the floor (135 + 2 corners) plus two sides of 80.
    EXPECT_EQ( wall, 137 + 2 * 80 );
    // Everything else of the (135 + 8) x (80 + 4) lattice outside the inner tank is dummy.
    EXPECT_EQ( wall + dummy, 143 * 84 - 135 * 80 );
}

TEST( CaseFile, DefaultProbesAreThePapers )
{
    std::ifstream in( std::string( KMPS_CASES_DIR ) + "/dam_break_2d.toml" );
    std::stringstream text;
    text << in.rdbuf();
    const std::string full = text.str();
    const auto path = std::filesystem::temp_directory_path() / "kmps_no_probes.toml";
    std::ofstream( path ) << full.substr( 0, full.find( "[[output.probe]]" ) );
    const Case c = readCase( path.string() );
    ASSERT_EQ( c.probes.size(), 2u );
    EXPECT_EQ( c.probes[0].name, "floor" );
    EXPECT_NEAR( c.probes[0].position[0], 0.162, 1.0e-12 ); // under the middle of the column
    EXPECT_EQ( c.probes[0].position[1], 0.0 );
    EXPECT_EQ( c.probes[1].name, "wall" );
    EXPECT_NEAR( c.probes[1].position[0], 1.62, 1.0e-12 ); // the far wall
    EXPECT_NEAR( c.probes[1].position[1], 5 * 0.012, 1.0e-12 );
    std::filesystem::remove( path );
}
