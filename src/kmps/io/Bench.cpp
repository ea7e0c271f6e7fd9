#include <kmps/io/Bench.hpp>
#include <kmps/Geometry.hpp>
#include <kmps/Solver.hpp>

#include <Kokkos_Core.hpp>

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <vector>

namespace kmps
{

namespace
{

double median( std::vector<double> v )
{
    std::sort( v.begin(), v.end() );
    const std::size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * ( v[n / 2 - 1] + v[n / 2] );
}

// A string as a JSON string literal.
std::string jsonString( const std::string& text )
{
    std::string out = "\"";
    for ( const char ch : text )
    {
        if ( ch == '"' || ch == '\\' )
            out += '\\';
        if ( static_cast<unsigned char>( ch ) >= 0x20 )
            out += ch;
    }
    return out + "\"";
}

double peakHostBytes()
{
    rusage usage{};
    getrusage( RUSAGE_SELF, &usage );
    return 1024.0 * usage.ru_maxrss; // kilobytes on Linux
}

// One repeat's figures, per step where it says so.
struct Sample
{
    double stage[StageTimes::count] = {}; // s per step
    double step = 0.0;                    // s per step, host clock around the whole step
    double simulated = 0.0;               // simulated seconds covered
    double cg_iterations = 0.0;           // per step
    double cg_iteration = 0.0;            // s per iteration
    double cg_bandwidth = 0.0;            // B/s
    double velocity_builds = 0.0;         // list rebuilds per step
    double velocity_unskinned = 0.0;      // of them, built without a skin (a fraction)
    double pressure_builds = 0.0;
    double cg_setup = 0.0;                // s per step (AMG, deflation or the single-launch CG's slices)
    double cg_unknowns = 0.0;             // pressure unknowns per solve
};

} // namespace

int benchCase( const Case& c, const BenchOptions& options, const SolverState* from )
{
    const HostParticles initial = from ? particlesOf( *from ) : generateParticles( c );
    int nfluid = 0;
    for ( int t : initial.type )
        nfluid += t == Fluid;
    const int n = initial.size();
    const int threads = options.backend == "serial" ? 1 : Kokkos::DefaultHostExecutionSpace::concurrency();
    std::printf( "kmps bench: %s, %dD, %d particles (%d fluid), backend %s", c.title.c_str(), c.dim, n, nfluid,
                 options.backend.c_str() );
    if ( options.backend != "cuda" )
        std::printf( " (%d thread%s)", threads, threads == 1 ? "" : "s" );
    if ( from )
        std::printf( "; from step %ld (t = %.5g s)", from->step, from->time );
    std::printf( "; %d steps after %d, median of %d\n", options.steps, options.warmup, options.repeat );
    std::fflush( stdout );

    std::vector<Sample> samples;
    std::size_t solver_bytes = 0;
    std::unique_ptr<SolverBase> solver;
    for ( int r = 0; r < options.repeat; ++r )
    {
        solver.reset();
        solver = createSolver( options.backend, c, initial );
        if ( from )
            solver->restore( *from );
        Sample s;
        try
        {
            // A particle that leaves the domain stays in the bench's solver (outside the domain, with no
            // neighbors), where `kmps run` would take it out: the bench says so.
            long escaped = 0;
            for ( int k = 0; k < options.warmup; ++k )
                escaped += static_cast<long>( solver->step().escaped.size() );
            solver->setProfiling( true );
            const double t0 = solver->time();
            const auto start = std::chrono::steady_clock::now();
            for ( int k = 0; k < options.steps; ++k )
                escaped += static_cast<long>( solver->step().escaped.size() );
            s.step = std::chrono::duration<double>( std::chrono::steady_clock::now() - start ).count() / options.steps;
            s.simulated = solver->time() - t0;
            if ( escaped > 0 )
                std::fprintf( stderr,
                              "kmps bench: note: %ld times a fluid particle was outside the domain after a step; the "
                              "bench keeps it (kmps run removes it)\n",
                              escaped );
        }
        catch ( const BlowUp& e )
        {
            std::fprintf( stderr, "kmps bench: %s\n", e.what() );
            return 3;
        }
        const StageTimes t = solver->stageTimes();
        for ( int k = 0; k < StageTimes::count; ++k )
            s.stage[k] = t.seconds[k] / t.steps;
        s.cg_iterations = double( t.cg_iterations ) / t.steps;
        s.cg_iteration = t.cg_iterations ? t.cg_iteration_seconds / t.cg_iterations : 0.0;
        s.cg_bandwidth = t.cg_iteration_seconds > 0.0 ? t.cg_bytes / t.cg_iteration_seconds : 0.0;
        s.cg_unknowns = t.cg_solves ? t.cg_unknowns / t.cg_solves : 0.0;
        s.velocity_builds = double( t.velocity_list_builds ) / t.steps;
        s.velocity_unskinned =
            t.velocity_list_builds ? double( t.velocity_list_builds_without_skin ) / t.velocity_list_builds : 0.0;
        s.pressure_builds = double( t.pressure_list_builds ) / t.steps;
        s.cg_setup = t.cg_setup_seconds / t.steps;
        solver_bytes = std::max( solver_bytes, solver->memoryBytes() );
        samples.push_back( s );
    }
    // STREAM triad on the same backend, in the same run: 3 arrays of 2^25 doubles (768 MiB), best of 10.
    const double stream = solver->streamTriad( 1L << 25, 10 );
    // The threads' meeting of the single-launch CG, in the same run: the median of 5 times 20,000 in a row.
    std::vector<double> meetings;
    for ( int k = 0; k < 5; ++k )
        meetings.push_back( solver->meetingSeconds( 20000 ) );
    std::sort( meetings.begin(), meetings.end() );
    const double meeting = meetings[meetings.size() / 2];
    auto med = [&]( auto field ) {
        std::vector<double> v;
        for ( const auto& x : samples )
            v.push_back( field( x ) );
        return median( v );
    };
    const double step = med( []( const Sample& x ) { return x.step; } );
    const double simulated = med( []( const Sample& x ) { return x.simulated; } ) / options.steps;
    double stage[StageTimes::count], staged = 0.0;
    for ( int k = 0; k < StageTimes::count; ++k )
    {
        stage[k] = med( [k]( const Sample& x ) { return x.stage[k]; } );
        staged += stage[k];
    }
    const double cg_it = med( []( const Sample& x ) { return x.cg_iterations; } );
    const double cg_time = med( []( const Sample& x ) { return x.cg_iteration; } );
    const double cg_unknowns = med( []( const Sample& x ) { return x.cg_unknowns; } );
    const double cg_bw = med( []( const Sample& x ) { return x.cg_bandwidth; } );
    const double velocity_builds = med( []( const Sample& x ) { return x.velocity_builds; } );
    const double velocity_unskinned = med( []( const Sample& x ) { return x.velocity_unskinned; } );
    const double pressure_builds = med( []( const Sample& x ) { return x.pressure_builds; } );
    const double cg_setup = med( []( const Sample& x ) { return x.cg_setup; } );
    const double host_peak = peakHostBytes();

    std::printf( "\n  %-24s %10s %7s\n", "stage", "ms/step", "share" );
    for ( int k = 0; k < StageTimes::count; ++k )
        std::printf( "  %-24s %10.3f %6.1f %%\n", StageTimes::name( k ), 1e3 * stage[k],
                     100.0 * stage[k] / staged );
    std::printf( "  %-24s %10.3f %6.1f %%   (whole step, host clock: %.3f ms)\n", "sum of stages",
                 1e3 * staged, 100.0, 1e3 * step );
    std::printf( "\n  throughput        %.3e particle-steps/s, %.1f wall s per simulated s (dt %.3g s)\n",
                 n / step, step / simulated, simulated );
    if ( c.pressure_solver == PressureSolver::AmgPcg )
        std::printf( "  CG                %.1f iterations/step (AMG-preconditioned), %.1f us/iteration; "
                     "STREAM triad %.2f GB/s\n",
                     cg_it, 1e6 * cg_time, 1e-9 * stream );
    else
        std::printf( "  CG                %.1f iterations/step, %.1f us/iteration, %.2f GB/s moved; "
                     "STREAM triad %.2f GB/s: %.0f %%\n",
                     cg_it, 1e6 * cg_time, 1e-9 * cg_bw, 1e-9 * stream, 100.0 * cg_bw / stream );
    if ( cg_unknowns > 0.0 )
        std::printf( "  CG unknowns       %.0f per solve: %.2f ns per unknown per iteration\n", cg_unknowns,
                     1e9 * cg_time / cg_unknowns );
    if ( meeting > 0.0 && c.pressure_solver != PressureSolver::AmgPcg )
        std::printf( "  CG meeting        %.3f us: all %d threads meet (median of 5 x 20,000 in the same run; the "
                     "scaled CG's iteration holds 3)\n",
                     1e6 * meeting, threads );
    if ( c.pressure_solver == PressureSolver::AmgPcg )
        std::printf( "  AMG setup         %.3f ms/step (inside the CG stage; hypre, one rank, one thread)\n",
                     1e3 * cg_setup );
    else if ( c.deflation > 0.0 )
        std::printf( "  deflation setup   %.3f ms/step (inside the CG stage: aggregates of %g l0, A Z, E = Z^T A Z "
                     "factored)\n",
                     1e3 * cg_setup, c.deflation );
    else if ( cg_setup > 0.0 )
        std::printf( "  CG setup          %.3f ms/step (inside the CG stage: the single-launch CG's copy of the matrix "
                     "in slices of 8 rows, its rows renumbered by layer where several threads share them)\n",
                     1e3 * cg_setup );
    std::printf( "  neighbor lists    rebuilds/step: velocity radius %.2f (%.0f %% of them without the skin, where "
                 "it would not pay), pressure radius %.2f (skin %.3g l0)\n",
                 velocity_builds, 100.0 * velocity_unskinned, pressure_builds, c.neighbor_skin );
    std::printf( "  memory            peak host %.1f MiB; solver arrays %.1f MiB (%s), %.0f B/particle\n",
                 host_peak / 1048576.0, solver_bytes / 1048576.0,
                 options.backend == "cuda" ? "device" : "host", double( solver_bytes ) / n );
    std::fflush( stdout );

    if ( !options.json.empty() )
    {
        std::ofstream js( options.json );
        if ( !js )
            throw std::runtime_error( "cannot write '" + options.json + "'" );
        js << "{\n  \"case\": " << jsonString( c.title ) << ",\n  \"backend\": " << jsonString( options.backend )
           << ",\n  \"threads\": " << threads << ",\n  \"particles\": " << n
           << ",\n  \"fluid\": " << nfluid << ",\n  \"steps\": " << options.steps
           << ",\n  \"warmup\": " << options.warmup << ",\n  \"repeat\": " << options.repeat
           << ",\n  \"stage_seconds_per_step\": {";
        for ( int k = 0; k < StageTimes::count; ++k )
            js << ( k ? ", " : "" ) << "\"" << StageTimes::name( k ) << "\": " << stage[k];
        js << "},\n  \"seconds_per_step\": " << step << ",\n  \"particle_steps_per_second\": " << n / step
           << ",\n  \"wall_seconds_per_simulated_second\": " << step / simulated
           << ",\n  \"cg_iterations_per_step\": " << cg_it << ",\n  \"cg_seconds_per_iteration\": " << cg_time
           << ",\n  \"cg_bandwidth_bytes_per_second\": " << cg_bw
           << ",\n  \"cg_unknowns_per_solve\": " << cg_unknowns
           << ",\n  \"stream_triad_bytes_per_second\": " << stream
           << ",\n  \"cg_meeting_seconds\": " << meeting
           << ",\n  \"cg_setup_seconds_per_step\": " << cg_setup
           << ",\n  \"velocity_list_rebuilds_per_step\": " << velocity_builds
           << ",\n  \"velocity_list_rebuilds_without_skin\": " << velocity_unskinned
           << ",\n  \"pressure_list_rebuilds_per_step\": " << pressure_builds << ",\n  \"peak_host_bytes\": " << host_peak
           << ",\n  \"solver_bytes\": " << solver_bytes
           << ",\n  \"bytes_per_particle\": " << double( solver_bytes ) / n << "\n}\n";
    }
    return 0;
}

} // namespace kmps
