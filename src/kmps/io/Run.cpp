#include <kmps/Geometry.hpp>
#include <kmps/io/Output.hpp>
#include <kmps/io/Run.hpp>
#include <kmps/Solver.hpp>
#include <kmps/surface/Surface.hpp>

#include <Kokkos_Core.hpp>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

namespace kmps
{
namespace fs = std::filesystem;

namespace
{
const char* const run_markers[] = { "case.resolved.toml", "kmps.xdmf", "frames", "steps.csv", "checkpoint.h5",
                                    "checkpoints" };
}

std::string checkOutputDir( const std::string& dir, const bool overwrite )
{
    if ( !fs::exists( dir ) )
        return "";
    if ( !fs::is_directory( dir ) )
        return "output directory '" + dir + "' exists and is not a directory";
    for ( const char* marker : run_markers )
        if ( fs::exists( fs::path( dir ) / marker ) && !overwrite )
            return "output directory '" + dir + "' holds an earlier run (" + marker +
                   "); choose another --output-dir or pass --overwrite";
    return "";
}

bool restartMayChange( const std::string& key )
{
    static const char* const keys[] = { "time.end",           "time.max_steps",          "output.interval",
                                        "output.checkpoint_interval", "output.progress_interval", "output.surface",
                                        "output.surface_spacing",     "output.surface_radius",    "output.surface_level" };
    for ( const char* k : keys )
        if ( key == k )
            return true;
    return false;
}

namespace
{

// SIGINT and SIGTERM ask the step loop to stop after the step under way; a second one stops at once.
volatile std::sig_atomic_t stop_signal = 0;

void onStopSignal( const int signal )
{
    stop_signal = signal;
    std::signal( signal, SIG_DFL );
}

// The frames a continued run keeps: those of its first `frames` whose step is not past the checkpoint's. Later
// ones (written after the checkpoint, before the run was killed) are removed.
std::vector<std::pair<std::string, FrameSummary>> keptFrames( const fs::path& dir, const Checkpoint& from )
{
    std::vector<std::pair<std::string, FrameSummary>> kept;
    if ( !fs::is_directory( dir / "frames" ) )
        return kept;
    std::vector<fs::path> files;
    for ( const auto& e : fs::directory_iterator( dir / "frames" ) )
        files.push_back( e.path() );
    std::sort( files.begin(), files.end() );
    for ( const auto& f : files )
    {
        const std::string name = f.filename().string();
        int k = -1;
        if ( f.extension() == ".h5" && std::sscanf( name.c_str(), "frame_%d.h5", &k ) == 1 && k < from.frames )
        {
            const FrameSummary summary = readFrameSummary( f.string() );
            if ( summary.step <= from.state.step )
            {
                kept.emplace_back( "frames/" + name, summary );
                continue;
            }
        }
        fs::remove( f ); // a later frame, or a partial one (.part)
    }
    return kept;
}

} // namespace

std::string checkWritable( const std::string& dir )
{
    std::error_code ec;
    fs::create_directories( dir, ec );
    if ( ec )
        return "output directory '" + dir + "' cannot be created: " + ec.message();
    const fs::path probe = fs::path( dir ) / ".kmps-write-test";
    {
        std::ofstream out( probe );
        out << "kmps\n";
        if ( !out.flush() )
            return "output directory '" + dir + "' is not writable";
    }
    fs::remove( probe, ec );
    return "";
}

int runCase( const Case& c, const RunOptions& options, const Checkpoint* from )
{
    const fs::path dir( options.output_dir );
    const bool append = from && fs::exists( dir / "case.resolved.toml" ) &&
                        fs::equivalent( dir, fs::path( options.restart_dir ) );
    // On several ranks the root alone writes (and prints: the others' stdout is closed by their caller).
    const bool root = options.root;
    auto anyRank = [&]( const bool flag ) { return options.any_rank ? options.any_rank( flag ) : flag; };
    if ( root )
    {
        if ( options.overwrite && !append )
            for ( const char* marker : run_markers )
                fs::remove_all( dir / marker );
        fs::create_directories( dir / "frames" );
        std::ofstream resolved( dir / "case.resolved.toml" );
        resolved << resolvedCaseToml( c );
    }

    // A continued run whose particles were fewer at its checkpoint (some left the domain) starts from those.
    HostParticles initial = generateParticles( c );
    if ( from && from->state.size() != initial.size() )
        initial = particlesOf( from->state );
    int nfluid = 0;
    for ( int t : initial.type )
        nfluid += t == Fluid;
    auto solver = options.make_solver ? options.make_solver( c, initial ) : createSolver( options.backend, c, initial );
    const int threads = Kokkos::DefaultHostExecutionSpace().concurrency();
    if ( from )
    {
        solver->restore( from->state );
        if ( from->backend != options.backend || from->threads != threads )
            std::printf( "kmps: note: the checkpoint was written by %s on %d threads, this run is %s on %d: it goes "
                         "on from the same state, but not to the same bits\n",
                         from->backend.c_str(), from->threads, options.backend.c_str(), threads );
    }
    std::printf( "kmps: %s, %dD, %d particles (%d fluid, %d wall and dummy), backend %s%s%s\n", c.title.c_str(), c.dim,
                 initial.size(), nfluid, initial.size() - nfluid, options.backend.c_str(),
                 options.ranks_note.empty() ? "" : ( ", " + options.ranks_note ).c_str(),
                 from ? ( ", continued from step " + std::to_string( from->state.step ) + " (t = " +
                          std::to_string( from->state.time ) + " s)" )
                            .c_str()
                      : "" );

    XdmfIndex xdmf( ( dir / "kmps.xdmf" ).string() );
    int frame_count = 0; // the root's count names the frames (on several ranks the writer takes rank 0's name)
    if ( append && root )
        for ( const auto& [name, summary] : keptFrames( dir, *from ) )
        {
            xdmf.addExisting( name, summary );
            ++frame_count;
        }
    // The surface is computed by the writer from the snapshot it writes, on the run's backend.
    std::unique_ptr<SurfaceExtractor> surface;
    if ( c.surface && root )
        surface = createSurfaceExtractor( options.backend, surfaceParams( c ) );
    double surface_seconds = 0.0;
    auto writeOutput = [&]( const long step ) {
        char name[64];
        std::snprintf( name, sizeof name, "frames/frame_%05d.h5", frame_count++ );
        const std::string path = ( dir / name ).string();
        SurfaceMesh mesh;
        auto extract = [&]( const HostParticles& h ) {
            const auto start = std::chrono::steady_clock::now();
            mesh = surface->extract( h );
            surface_seconds += std::chrono::duration<double>( std::chrono::steady_clock::now() - start ).count();
        };
        if ( options.write_frame )
        {
            // Several ranks: the surface from the fluid gathered to the root, then every rank writes its rows.
            if ( c.surface )
            {
                const HostParticles fluid = options.surface_fluid( *solver ); // collective
                if ( surface )
                    extract( fluid );
            }
            options.write_frame( *solver, path, step, surface ? &mesh : nullptr ); // collective
        }
        else
        {
            const HostParticles h = solver->snapshot();
            if ( surface )
                extract( h );
            writeFrame( path, h, solver->time(), step, surface ? &mesh : nullptr );
        }
        if ( root )
            xdmf.add( name, solver->time(), solver->numParticles(), surface ? &mesh : nullptr );
    };

    std::vector<std::string> probe_columns{ "step", "t" };
    for ( const auto& p : c.probes )
    {
        probe_columns.push_back( p.name + "_average" );
        probe_columns.push_back( p.name + "_particle" );
    }
    // A continued run keeps the rows up to its checkpoint's step and appends after them.
    const long kept_rows = append ? from->state.step : -1;
    // The root alone has the CSV files (the other ranks' rows are dropped).
    std::unique_ptr<CsvWriter> steps, fronts, probes;
    if ( root )
    {
        steps = std::make_unique<CsvWriter>( ( dir / "steps.csv" ).string(),
                                             std::vector<std::string>{ "step", "t", "dt", "u_max", "cg_iterations",
                                                                       "cg_residual", "cg_converged", "unknowns",
                                                                       "escaped" },
                                             kept_rows );
        fronts = std::make_unique<CsvWriter>(
            ( dir / "front.csv" ).string(),
            std::vector<std::string>{ "step", "t", "T", "x_max", "x_connected", "Z", "Z_connected" }, kept_rows );
        probes = std::make_unique<CsvWriter>( ( dir / "probes.csv" ).string(), probe_columns, kept_rows );
    }
    const auto row = []( const std::unique_ptr<CsvWriter>& w, const std::vector<double>& values ) {
        if ( w )
            w->row( values );
    };

    double g = 0.0;
    for ( double gd : c.gravity )
        g += gd * gd;
    g = std::sqrt( g );
    const double a = c.column_width;
    auto record = [&]( const long step ) {
        const double t = solver->time();
        const Front f = solver->front();
        // Z measures the front edge, half a spacing ahead of the particle centre.
        const double Z = a > 0.0 ? ( f.x_max + 0.5 * c.l0 ) / a : 0.0;
        const double Zc = a > 0.0 ? ( f.x_connected + 0.5 * c.l0 ) / a : 0.0;
        const double T = a > 0.0 ? t * std::sqrt( 2.0 * g / a ) : 0.0;
        row( fronts, { double( step ), t, T, f.x_max, f.x_connected, Z, Zc } );
        std::vector<double> values{ double( step ), t };
        for ( const auto& r : solver->probes() )
        {
            values.push_back( r.average );
            values.push_back( r.particle );
        }
        row( probes, values );
    };

    // Checkpoints: DIR/checkpoint.h5 when the run ends, and every checkpoint_interval into DIR/checkpoints/,
    // of which the two latest are kept.
    // A continued run keeps the checkpoint's frame schedule (the frames of a run that never stopped); where --set
    // changed output.interval, the new interval's, from the first multiple of it past the checkpoint's time.
    double next_output = c.output_interval;
    if ( from )
    {
        next_output = from->next_output;
        if ( readCaseText( from->case_toml, "the checkpoint's case" ).output_interval != c.output_interval )
            next_output =
                ( std::floor( from->state.time / c.output_interval * ( 1.0 + 1.0e-12 ) ) + 1.0 ) * c.output_interval;
    }
    auto checkpoint = [&]( const fs::path& path ) {
        Checkpoint k;
        k.state = solver->state(); // collective on several ranks
        if ( !root )
            return;
        k.case_toml = resolvedCaseToml( c );
        k.frames = frame_count;
        k.next_output = next_output;
        k.backend = options.backend;
        k.threads = threads;
        writeCheckpoint( path.string(), k );
    };
    std::vector<fs::path> periodic;
    auto periodicCheckpoint = [&]( const long step ) {
        if ( root )
            fs::create_directories( dir / "checkpoints" );
        char name[64];
        std::snprintf( name, sizeof name, "checkpoint_%09ld.h5", step );
        periodic.push_back( dir / "checkpoints" / name );
        checkpoint( periodic.back() );
        while ( periodic.size() > 2 )
        {
            if ( root )
                fs::remove( periodic.front() );
            periodic.erase( periodic.begin() );
        }
    };
    const double t0 = solver->time();
    double next_checkpoint = c.checkpoint_interval > 0.0 ? t0 + c.checkpoint_interval : HUGE_VAL;

    const long first_step = from ? from->state.step : 0;
    if ( !append )
    {
        writeOutput( first_step );
        record( first_step );
    }
    stop_signal = 0;
    std::signal( SIGINT, onStopSignal );
    std::signal( SIGTERM, onStopSignal );
    const auto start = std::chrono::steady_clock::now();
    long step = first_step, cg_total = 0, escaped_total = 0;
    bool written = true;
    while ( solver->time() < c.end_time * ( 1.0 - 1.0e-12 ) && ( c.max_steps == 0 || step < c.max_steps ) &&
            ( options.steps == 0 || step - first_step < options.steps ) && !anyRank( stop_signal != 0 ) )
    {
        StepInfo info;
        try
        {
            info = solver->step();
        }
        catch ( const BlowUp& e )
        {
            std::signal( SIGINT, SIG_DFL );
            std::signal( SIGTERM, SIG_DFL );
            std::fprintf( stderr, "kmps: %s; stopped, the last good frame is frame_%05d.h5%s\n", e.what(),
                          frame_count - 1,
                          periodic.empty() ? "" : ( ", the last checkpoint " + periodic.back().string() ).c_str() );
            return 3;
        }
        step = info.step;
        cg_total += info.cg.iterations;
        row( steps, { double( step ), info.time, info.dt, info.u_max, double( info.cg.iterations ), info.cg.residual,
                      info.cg.converged ? 1.0 : 0.0, double( info.unknowns ), double( info.escaped.size() ) } );
        if ( !info.escaped.empty() )
        {
            // tank.on_escape = "remove": the run goes on without them (a splash over the headroom, a particle
            // through a wall); the step's rows and frame below are of the particles that remain.
            escaped_total += static_cast<long>( info.escaped.size() );
            std::string ids;
            for ( std::size_t k = 0; k < info.escaped.size() && k < 5; ++k )
                ids += ( k ? ", " : "" ) + std::to_string( info.escaped[k] );
            std::printf( "kmps: step %ld, t = %.5f s: %zu fluid particles left the domain (ids %s%s): removed "
                         "(tank.on_escape), %ld so far\n",
                         step, info.time, info.escaped.size(), ids.c_str(), info.escaped.size() > 5 ? ", ..." : "",
                         escaped_total );
            if ( !options.make_solver ) // a solver on ranks has taken them out itself
                solver->removeParticles( info.escaped );
        }
        if ( !info.cg.converged )
            std::fprintf( stderr, "kmps: warning: step %ld: CG stopped at residual %.3g after %d iterations\n", step,
                          info.cg.residual, info.cg.iterations );
        record( step );
        written = false;
        if ( info.time >= next_output * ( 1.0 - 1.0e-12 ) )
        {
            while ( next_output <= info.time * ( 1.0 + 1.0e-12 ) )
                next_output += c.output_interval;
            writeOutput( step );
            written = true;
        }
        if ( info.time >= next_checkpoint * ( 1.0 - 1.0e-12 ) )
        {
            while ( next_checkpoint <= info.time * ( 1.0 + 1.0e-12 ) )
                next_checkpoint += c.checkpoint_interval;
            periodicCheckpoint( step );
        }
        if ( step % c.progress_interval == 0 )
        {
            const double wall = std::chrono::duration<double>( std::chrono::steady_clock::now() - start ).count();
            const double rate = ( step - first_step ) * double( solver->numParticles() ) / wall;
            const double eta = wall / ( info.time - t0 ) * ( c.end_time - info.time );
            std::printf( "step %7ld  t = %.5f s  dt = %.3e s  CG %4d it (res %.1e%s)  %.3e particle-steps/s  ETA %.0f s\n",
                         step, info.time, info.dt, info.cg.iterations, info.cg.residual,
                         info.cg.converged ? "" : ", NOT CONVERGED", rate, eta );
            std::fflush( stdout );
        }
    }
    // The last step is always a frame, and every run ends with a checkpoint to continue from.
    if ( !written )
        writeOutput( step );
    checkpoint( dir / "checkpoint.h5" );
    std::signal( SIGINT, SIG_DFL );
    std::signal( SIGTERM, SIG_DFL );
    const long taken = step - first_step;
    const double wall = std::chrono::duration<double>( std::chrono::steady_clock::now() - start ).count();
    if ( options.on_finish )
        options.on_finish( *solver, wall );
    if ( anyRank( stop_signal != 0 ) )
    {
        if ( !stop_signal )
            stop_signal = SIGTERM; // another rank's
        std::fprintf( stderr,
                      "kmps: stopped by %s after step %ld (t = %.6g s); the last frame is frame_%05d.h5 and the "
                      "checkpoint %s; go on with: %s run --restart %s\n",
                      stop_signal == SIGINT ? "SIGINT" : "SIGTERM", step, solver->time(), frame_count - 1,
                      ( dir / "checkpoint.h5" ).string().c_str(), options.program.c_str(), dir.string().c_str() );
        return 128 + stop_signal;
    }
    std::printf( "kmps: done: %ld steps to t = %.4f s in %.2f s wall, %.1f CG iterations per step, %.3e "
                 "particle-steps/s; output in %s\n",
                 taken, solver->time(), wall, taken ? double( cg_total ) / taken : 0.0,
                 taken ? taken * double( solver->numParticles() ) / wall : 0.0, dir.string().c_str() );
    if ( escaped_total > 0 )
        std::printf( "kmps: %ld fluid particles left the domain and were removed (steps.csv, column escaped)\n",
                     escaped_total );
    if ( surface )
        std::printf( "kmps: free surface in every frame: %.3f s for %d frames (%.1f ms per frame)\n", surface_seconds,
                     frame_count, 1.0e3 * surface_seconds / frame_count );
    std::printf( "kmps: to look at it: open %s in ParaView (particles%s), or draw PNGs with\n"
                 "      %s render %s   (into %s)\n",
                 ( dir / "kmps.xdmf" ).string().c_str(), surface ? " and the free surface" : "",
                 options.program.c_str(), dir.string().c_str(), ( dir / "render" ).string().c_str() );
    std::printf( "kmps: to go on past t = %.4g s: %s run --restart %s --set time.end='\"T s\"'\n", solver->time(),
                 options.program.c_str(), dir.string().c_str() );
    return 0;
}

} // namespace kmps
