// kmps: the command line. Everything is checked (arguments, case, output directory) before Kokkos starts and
// before anything is written.
#include "KmpsGitHash.hpp"
#include <kmps/io/Bench.hpp>
#include <kmps/io/Case.hpp>
#include <kmps/io/Checkpoint.hpp>
#include <kmps/io/Compare.hpp>
#include <kmps/KokkosCompat.hpp>
#include <kmps/io/Run.hpp>
#include <kmps/Solver.hpp>
#include <kmps/render/Render.hpp>
#if defined( KMPS_HAVE_MPI )
#include <kmps/mpi/RunOnRanks.hpp>

#include <mpi.h>
#endif

#include <Kokkos_Core.hpp>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace
{

const char* const usage = R"(kmps - free-surface incompressible flow by MPS (Kakuda, Tochikubo & Toyotani), on Kokkos

usage:
  kmps run CASE.toml [--output-dir DIR] [--set KEY=VALUE ...] [--backend serial|openmp|cuda] [--overwrite]
                     [--steps N]
  kmps run --restart RUN_DIR [--output-dir NEW_DIR] [--steps N] [--set KEY=VALUE ...] [--backend ...]
  kmps bench CASE.toml [--steps N] [--warmup M] [--repeat R] [--json FILE] [--set KEY=VALUE ...] [--backend ...]
  kmps bench --restart RUN_DIR|CHECKPOINT.h5 [the same options]
  kmps compare RUN_A RUN_B [--tolerance TOL]
  kmps render RUN_DIR [--frame K | --time T | --all] [--size WxH] [--out DIR] [--movie] [--export-only]
                      [--remesh]
  kmps --help | --version

run       runs a case; writes DIR/case.resolved.toml, DIR/frames/frame_NNNNN.h5, DIR/kmps.xdmf (open it in
          ParaView), DIR/steps.csv, DIR/front.csv, DIR/probes.csv and DIR/kokkos_configuration.txt.
            --output-dir DIR   default: output/<case file name without .toml>
            --set KEY=VALUE    overrides a case value before validation, e.g. --set method.weight=standard
                               --set time.end='"0.3 s"'  (VALUE is TOML; a bare word is taken as a string)
            --backend NAME     default: the first enabled of cuda, openmp, serial
            --overwrite        replace an earlier run in DIR (refused otherwise)
            --steps N          stop after N steps (or at time.end, whichever comes first); the last step is
                               written as a frame
            --restart RUN_DIR  go on from RUN_DIR's latest checkpoint (every run writes RUN_DIR/checkpoint.h5
                               when it ends, also on SIGINT/SIGTERM, and RUN_DIR/checkpoints/ every
                               output.checkpoint_interval): appended to RUN_DIR (rows and frames after the
                               checkpoint dropped, the XDMF one series), or into --output-dir NEW_DIR. --set may
                               change time.end, time.max_steps and output.* only. Same backend and thread count:
                               the same bits as a run that never stopped.
bench     runs a case with no output files, every stage fenced and timed, and prints ms per step by stage
          (neighbor search, number density, PPE assembly, CG, gradient + correction, prediction, reorder), CG
          iterations, particle-steps/s, wall seconds per simulated second, the CG's bandwidth next to a STREAM
          triad measured in the same run, and memory. Each repeat starts from t = 0; figures are medians.
            --steps N (20)  --warmup M (5)  --repeat R (3)  --json FILE (the figures as JSON)
            --restart RUN_DIR|FILE  each repeat starts from that checkpoint (a run directory's latest, or one
                               file of RUN_DIR/checkpoints/) instead of t = 0: the part of a run that costs;
                               --set may change the method (e.g. the solver) but not the particles
render    draws PNGs of a run's frames into DIR (default RUN_DIR/render), the last frame unless one of
          --frame K (0, 1, ...), --time T (the nearest frame, in s) or --all; --size WxH (1280x720).
          3D: the free surface rendered by POV-Ray (Debian package povray) in DIR/scene.pov, an editable scene
          (camera, lights, glass tank, refracting water) written once and then kept; 2D: the particles coloured by
          pressure with a colour bar, the time and the free surface line. Beside each PNG: surface_NNNNN.ply
          (binary PLY) and, in 3D, surface_NNNNN.inc (a POV-Ray mesh2). --movie (with --all) also writes
          DIR/movie.mp4 by ffmpeg (Debian package ffmpeg); --export-only writes the PLY and POV-Ray files alone;
          --remesh computes the surface again from the frame's particles (timed, best of 3).
compare   matches the particles of two runs (directories: their last frames; or two frame files) by id and
          prints max and L2 differences of position, velocity and pressure; exit code 1 when the largest
          relative difference exceeds --tolerance (default 1e-10).

Kokkos options (--kokkos-threads=N on Kokkos 3, --kokkos-num-threads=N on 4, ...) are passed to Kokkos.
exit codes: 0 success, 1 compare above tolerance, 2 bad input, 3 blow-up, 4 povray or ffmpeg missing or failed.
)";

int fail( const std::string& message )
{
    std::fprintf( stderr, "kmps: %s\n", message.c_str() );
    return 2;
}

// The rank count an MPI launcher gave this process, from the variable it sets in every rank (Open MPI's mpirun,
// MPICH's and Intel MPI's Hydra, MVAPICH), or 1: `kmps run` and `kmps bench` run a case on one rank, and N ranks
// of them would each run the whole case into the same output directory.
std::pair<long, std::string> launchedRanks()
{
    for ( const char* name : { "OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "MV2_COMM_WORLD_SIZE" } )
        if ( const char* v = std::getenv( name ) )
        {
            const long n = std::strtol( v, nullptr, 10 );
            if ( n > 1 )
                return { n, std::string( name ) + "=" + v };
        }
    return { 1, "" };
}

// One line for the log; Kokkos' whole configuration goes into the run's directory (`dir`, none for bench).
void banner( const std::string& backend, const std::string& dir )
{
    const int threads = Kokkos::DefaultHostExecutionSpace().concurrency();
    std::string where;
    if ( !dir.empty() )
    {
        const std::string path = ( std::filesystem::path( dir ) / "kokkos_configuration.txt" ).string();
        std::ofstream out( path );
        Kokkos::print_configuration( out, true );
        if ( out.flush() )
            where = "; Kokkos' configuration in " + path;
    }
    const std::string on = backend == "openmp" ? " (" + std::to_string( threads ) + ( threads == 1 ? " thread)" : " threads)" )
                                               : std::string();
    std::printf( "kmps %s (git %s, %s build), Kokkos %s, backend %s%s%s\n", KMPS_VERSION, KMPS_GIT_HASH,
                 KMPS_BUILD_TYPE, kmps::kokkosVersionString().c_str(), backend.c_str(), on.c_str(), where.c_str() );
    std::fflush( stdout );
}

} // namespace

int main( int argc, char* argv[] )
{
    // Kokkos' own flags go to Kokkos; the rest are ours.
    std::vector<char*> kokkos_args{ argv[0] };
    std::vector<std::string> args;
    for ( int i = 1; i < argc; ++i )
    {
        if ( std::strncmp( argv[i], "--kokkos-", 9 ) == 0 )
            kokkos_args.push_back( argv[i] );
        else
            args.emplace_back( argv[i] );
    }
    if ( args.empty() )
    {
        std::fputs( usage, stderr );
        return 2;
    }
    if ( args[0] == "--help" || args[0] == "-h" || args[0] == "help" )
    {
        std::fputs( usage, stdout );
        return 0;
    }
    if ( args[0] == "--version" )
    {
        std::printf( "kmps %s (git %s, %s build, Kokkos %s)\n", KMPS_VERSION, KMPS_GIT_HASH, KMPS_BUILD_TYPE,
                     kmps::kokkosVersionString().c_str() );
        return 0;
    }

    if ( args[0] == "compare" )
    {
        std::vector<std::string> paths;
        double tolerance = 1.0e-10;
        for ( std::size_t i = 1; i < args.size(); ++i )
        {
            if ( args[i] == "--tolerance" )
            {
                if ( i + 1 >= args.size() )
                    return fail( "--tolerance needs a value" );
                char* end = nullptr;
                tolerance = std::strtod( args[++i].c_str(), &end );
                if ( *end != '\0' || !( tolerance >= 0.0 ) )
                    return fail( "--tolerance: '" + args[i] + "' is not a non-negative number" );
            }
            else if ( args[i].rfind( "--", 0 ) == 0 )
                return fail( "compare: unknown option '" + args[i] + "'" );
            else
                paths.push_back( args[i] );
        }
        if ( paths.size() != 2 )
            return fail( "compare needs two runs or frame files (see kmps --help)" );
        try
        {
            const auto d = kmps::compareRuns( paths[0], paths[1] );
            kmps::printComparison( d, stdout );
            return d.relative_max() > tolerance ? 1 : 0;
        }
        catch ( const std::exception& e )
        {
            return fail( e.what() );
        }
    }

    if ( args[0] == "render" )
    {
        kmps::render::RenderOptions options;
        if ( const auto why = kmps::render::parseRenderArgs( { args.begin() + 1, args.end() }, options );
             !why.empty() )
            return fail( why );
        int code = 0;
        try
        {
            if ( const auto why = kmps::render::checkRender( options, code ); !why.empty() )
            {
                std::fprintf( stderr, "kmps: %s\n", why.c_str() );
                return code;
            }
        }
        catch ( const std::exception& e )
        {
            return fail( e.what() );
        }
        // Kokkos only for frames written without a surface (computed on the host).
        int kargc = static_cast<int>( kokkos_args.size() );
        Kokkos::initialize( kargc, kokkos_args.data() );
        try
        {
            code = kmps::render::renderRun( options );
        }
        catch ( const std::exception& e )
        {
            std::fprintf( stderr, "kmps: render: %s\n", e.what() );
            code = 1;
        }
        Kokkos::finalize();
        return code;
    }

    if ( args[0] != "run" && args[0] != "bench" )
        return fail( "unknown command '" + args[0] + "' (use run, bench, compare or render; see kmps --help)" );
    const bool bench = args[0] == "bench";
    const auto [ranks, variable] = launchedRanks();
#if defined( KMPS_HAVE_MPI )
    // Several ranks: MPI for the rest of the process (finalized on every way out); the root alone prints.
    struct MpiSession
    {
        bool on = false;
        ~MpiSession()
        {
            if ( on )
                MPI_Finalize();
        }
    } mpi_session;
    if ( ranks > 1 )
    {
        if ( bench )
            return fail( "bench: started as " + std::to_string( ranks ) + " MPI ranks (" + variable +
                         "); kmps bench runs on one rank (a run on ranks reports its phase times)" );
        MPI_Init( &argc, &argv );
        mpi_session.on = true;
        int rank = 0;
        MPI_Comm_rank( MPI_COMM_WORLD, &rank );
        if ( rank != 0 && !std::freopen( "/dev/null", "w", stdout ) )
            return fail( "run: rank " + std::to_string( rank ) + " cannot close its standard output" );
    }
#else
    if ( ranks > 1 )
        return fail( args[0] + ": started as " + std::to_string( ranks ) + " MPI ranks (" + variable +
                     "); this kmps was built without MPI and runs a case on one rank, and each rank would run all "
                     "of it" +
                     ( bench ? "" : ", into the same output directory" ) +
                     ". Start it without mpirun, or build with -DKMPS_ENABLE_MPI=ON (README: Running on many ranks)" );
#endif

    kmps::RunOptions options;
    options.program = argv[0];
    kmps::BenchOptions bench_options;
    int steps = 0;
    std::vector<std::string> overrides;
    // A positive count for --steps, --warmup, --repeat (--warmup may be 0).
    auto count = [&]( const std::string& flag, const std::string& text, const int least, int& out ) -> bool {
        char* end = nullptr;
        const long v = std::strtol( text.c_str(), &end, 10 );
        if ( text.empty() || *end != '\0' || v < least || v > 100000000 )
            return false;
        out = static_cast<int>( v );
        (void)flag;
        return true;
    };
    for ( std::size_t i = 1; i < args.size(); ++i )
    {
        const std::string& a = args[i];
        auto value = [&]( const char* flag ) -> const std::string* {
            if ( i + 1 >= args.size() )
                return nullptr;
            (void)flag;
            return &args[++i];
        };
        const bool run_flag = !bench && a == "--output-dir";
        const bool bench_flag = bench && ( a == "--warmup" || a == "--repeat" || a == "--json" );
        if ( run_flag || bench_flag || a == "--restart" || a == "--set" || a == "--backend" || a == "--steps" )
        {
            const std::string* v = value( a.c_str() );
            if ( !v )
                return fail( a + " needs a value" );
            if ( a == "--output-dir" )
                options.output_dir = *v;
            else if ( a == "--restart" )
                options.restart_dir = *v;
            else if ( a == "--set" )
                overrides.push_back( *v );
            else if ( a == "--backend" )
                options.backend = *v;
            else if ( a == "--json" )
                bench_options.json = *v;
            else if ( a == "--steps" && !count( a, *v, 1, steps ) )
                return fail( "--steps: '" + *v + "' is not a positive integer" );
            else if ( a == "--warmup" && !count( a, *v, 0, bench_options.warmup ) )
                return fail( "--warmup: '" + *v + "' is not a non-negative integer" );
            else if ( a == "--repeat" && !count( a, *v, 1, bench_options.repeat ) )
                return fail( "--repeat: '" + *v + "' is not a positive integer" );
        }
        else if ( !bench && a == "--overwrite" )
            options.overwrite = true;
        else if ( a.rfind( "--", 0 ) == 0 )
            return fail( "unknown option '" + a + "' (see kmps --help)" );
        else if ( options.case_path.empty() )
            options.case_path = a;
        else
            return fail( args[0] + " takes one case file; '" + a + "' is a second" );
    }
    // A restart takes its case from the checkpoint; --set may change only what is written, not the motion.
    std::unique_ptr<kmps::Checkpoint> from;
    if ( !options.restart_dir.empty() )
    {
        if ( !options.case_path.empty() )
            return fail( "--restart takes the case from the checkpoint; drop '" + options.case_path + "'" );
        // A bench from a checkpoint may change the method (a solver option timed from the same state); the
        // particle set must stay the checkpoint's (restore says so otherwise).
        for ( const auto& o : overrides )
        {
            const std::string key = o.substr( 0, o.find( '=' ) );
            if ( !bench && !kmps::restartMayChange( key ) )
                return fail( "--set " + key + ": a restart cannot change it (it would not continue the same run); "
                             "it may change time.end, time.max_steps and the output.* keys of what is written" );
        }
        const bool file = bench && std::filesystem::is_regular_file( options.restart_dir );
        if ( !file && !std::filesystem::is_directory( options.restart_dir ) )
            return fail( "--restart: '" + options.restart_dir + "' is not a " +
                         ( bench ? "checkpoint file or a run directory" : "directory" ) );
        const std::string path = file ? options.restart_dir : kmps::latestCheckpoint( options.restart_dir );
        if ( path.empty() )
            return fail( "--restart: no readable checkpoint in '" + options.restart_dir +
                         "' (every run writes checkpoint.h5 when it ends, and checkpoints/ every "
                         "output.checkpoint_interval)" );
        try
        {
            from = std::make_unique<kmps::Checkpoint>( kmps::readCheckpoint( path ) );
        }
        catch ( const std::exception& e )
        {
            return fail( e.what() );
        }
        options.case_path = path;
        if ( options.output_dir.empty() && !bench )
            options.output_dir = options.restart_dir;
    }
    if ( options.case_path.empty() )
        return fail( args[0] + " needs a case file (see kmps --help)" );

    kmps::Case c;
    try
    {
        c = from ? kmps::readCaseText( from->case_toml, options.case_path + ":case", overrides )
                 : kmps::readCase( options.case_path, overrides );
    }
    catch ( const kmps::CaseError& e )
    {
        return fail( e.what() );
    }
    if ( from && !bench && !( from->state.time < c.end_time * ( 1.0 - 1.0e-12 ) ) && steps == 0 )
        return fail( "--restart: the checkpoint is at t = " + std::to_string( from->state.time ) +
                     " s, the end time; give a later one with --set time.end='\"T s\"'" );
    if ( !bench_options.json.empty() )
    {
        const auto parent = std::filesystem::path( bench_options.json ).parent_path();
        if ( !parent.empty() && !std::filesystem::is_directory( parent ) )
            return fail( "--json: directory '" + parent.string() + "' does not exist" );
    }
    if ( steps > 0 && !bench )
        options.steps = steps;
    if ( steps > 0 && bench )
        bench_options.steps = steps;
    if ( !bench )
    {
        if ( options.output_dir.empty() )
            options.output_dir = "output/" + std::filesystem::path( options.case_path ).stem().string();
        const bool continues = from && std::filesystem::exists( options.output_dir ) &&
                               std::filesystem::equivalent( options.output_dir, options.restart_dir );
        if ( const auto why = kmps::checkOutputDir( options.output_dir, options.overwrite || continues );
             !why.empty() )
            return fail( why );
    }
    const auto enabled = kmps::enabledBackends();
    if ( options.backend.empty() )
        options.backend = enabled.front();
    bool known = false;
    for ( const auto& b : enabled )
        known = known || b == options.backend;
    if ( !known )
    {
        try
        {
            kmps::createSolver( options.backend, c, {} );
        }
        catch ( const std::invalid_argument& e )
        {
            return fail( e.what() );
        }
    }

    // The particle count and the memory it needs, from the geometry, before anything is allocated. The device's
    // free memory is not known here (Kokkos is not started): pass cudaMemGetInfo's figure as the last argument to
    // compare the solver's arrays with it.
    if ( const auto why = kmps::checkMemory( c, options.backend == "cuda", kmps::hostMemoryAvailable() );
         !why.empty() )
        return fail( why );
#if defined( KMPS_HAVE_MPI )
    // The rank count and the options, before anything is written (every rank finds the same; the root says it).
    if ( ranks > 1 )
        if ( const auto why = kmps::mpi::checkRanks( c, options.backend ); !why.empty() )
        {
            int rank = 0;
            MPI_Comm_rank( MPI_COMM_WORLD, &rank );
            return rank == 0 ? fail( why ) : 2;
        }
#endif
    // Last of the checks, as it creates the (empty) output directory.
    if ( !bench )
        if ( const auto why = kmps::checkWritable( options.output_dir ); !why.empty() )
            return fail( why );

    int kargc = static_cast<int>( kokkos_args.size() );
    Kokkos::initialize( kargc, kokkos_args.data() );
    int code = 0;
    try
    {
        banner( options.backend, bench ? std::string() : options.output_dir );
        if ( bench )
        {
            bench_options.backend = options.backend;
            code = kmps::benchCase( c, bench_options, from ? &from->state : nullptr );
        }
#if defined( KMPS_HAVE_MPI )
        else if ( ranks > 1 )
            code = kmps::mpi::runCaseOnRanks( c, options, from.get() );
#endif
        else
            code = kmps::runCase( c, options, from.get() );
    }
    catch ( const std::exception& e )
    {
        std::fprintf( stderr, "kmps: %s\n", e.what() );
        code = 1;
    }
    Kokkos::finalize();
    return code;
}
