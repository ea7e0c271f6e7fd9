#include <kmps/Geometry.hpp>
#include <kmps/Output.hpp>
#include <kmps/Run.hpp>
#include <kmps/Solver.hpp>
#include <kmps/surface/Surface.hpp>

#include <Kokkos_Core.hpp>

#include <chrono>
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
const char* const run_markers[] = { "case.resolved.toml", "kmps.xdmf", "frames", "steps.csv" };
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

int runCase( const Case& c, const RunOptions& options )
{
    const fs::path dir( options.output_dir );
    if ( options.overwrite )
        for ( const char* marker : run_markers )
            fs::remove_all( dir / marker );
    fs::create_directories( dir / "frames" );
    {
        std::ofstream resolved( dir / "case.resolved.toml" );
        resolved << resolvedCaseToml( c );
    }

    const HostParticles initial = generateParticles( c );
    int nfluid = 0;
    for ( int t : initial.type )
        nfluid += t == Fluid;
    auto solver = createSolver( options.backend, c, initial );
    std::printf( "kmps: %s, %dD, %d particles (%d fluid, %d wall and dummy), backend %s\n", c.title.c_str(), c.dim,
                 initial.size(), nfluid, initial.size() - nfluid, options.backend.c_str() );

    XdmfIndex xdmf( ( dir / "kmps.xdmf" ).string() );
    // The surface is computed by the writer from the snapshot it writes, on the run's backend.
    std::unique_ptr<SurfaceExtractor> surface;
    if ( c.surface )
        surface = createSurfaceExtractor( options.backend, surfaceParams( c ) );
    double surface_seconds = 0.0;
    int frame_count = 0;
    auto writeOutput = [&]( const long step ) {
        char name[64];
        std::snprintf( name, sizeof name, "frames/frame_%05d.h5", frame_count++ );
        const HostParticles h = solver->snapshot();
        SurfaceMesh mesh;
        if ( surface )
        {
            const auto start = std::chrono::steady_clock::now();
            mesh = surface->extract( h );
            surface_seconds += std::chrono::duration<double>( std::chrono::steady_clock::now() - start ).count();
        }
        writeFrame( ( dir / name ).string(), h, solver->time(), step, surface ? &mesh : nullptr );
        xdmf.add( name, solver->time(), solver->numParticles(), surface ? &mesh : nullptr );
    };

    std::vector<std::string> probe_columns{ "step", "t" };
    for ( const auto& p : c.probes )
    {
        probe_columns.push_back( p.name + "_average" );
        probe_columns.push_back( p.name + "_particle" );
    }
    CsvWriter steps( ( dir / "steps.csv" ).string(),
                     { "step", "t", "dt", "u_max", "cg_iterations", "cg_residual", "cg_converged", "unknowns" } );
    CsvWriter fronts( ( dir / "front.csv" ).string(), { "step", "t", "T", "x_max", "x_connected", "Z", "Z_connected" } );
    CsvWriter probes( ( dir / "probes.csv" ).string(), probe_columns );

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
        fronts.row( { double( step ), t, T, f.x_max, f.x_connected, Z, Zc } );
        std::vector<double> row{ double( step ), t };
        for ( const auto& r : solver->probes() )
        {
            row.push_back( r.average );
            row.push_back( r.particle );
        }
        probes.row( row );
    };

    writeOutput( 0 );
    record( 0 );
    double next_output = c.output_interval;
    const auto start = std::chrono::steady_clock::now();
    long step = 0, cg_total = 0;
    bool written = true;
    while ( solver->time() < c.end_time * ( 1.0 - 1.0e-12 ) && ( c.max_steps == 0 || step < c.max_steps ) )
    {
        StepInfo info;
        try
        {
            info = solver->step();
        }
        catch ( const BlowUp& e )
        {
            std::fprintf( stderr, "kmps: %s; stopped, the last good frame is frame_%05d.h5\n", e.what(),
                          frame_count - 1 );
            return 3;
        }
        step = info.step;
        cg_total += info.cg.iterations;
        steps.row( { double( step ), info.time, info.dt, info.u_max, double( info.cg.iterations ), info.cg.residual,
                     info.cg.converged ? 1.0 : 0.0, double( info.unknowns ) } );
        if ( !info.cg.converged )
            std::fprintf( stderr, "kmps: warning: step %ld: CG stopped at residual %.3g after %d iterations\n", step,
                          info.cg.residual, info.cg.iterations );
        record( step );
        written = false;
        if ( info.time >= next_output * ( 1.0 - 1.0e-12 ) )
        {
            writeOutput( step );
            written = true;
            while ( next_output <= info.time * ( 1.0 + 1.0e-12 ) )
                next_output += c.output_interval;
        }
        if ( step % c.progress_interval == 0 )
        {
            const double wall = std::chrono::duration<double>( std::chrono::steady_clock::now() - start ).count();
            const double rate = step * double( solver->numParticles() ) / wall;
            const double eta = wall / info.time * ( c.end_time - info.time );
            std::printf( "step %7ld  t = %.5f s  dt = %.3e s  CG %4d it (res %.1e)  %.3e particle-steps/s  ETA %.0f s\n",
                         step, info.time, info.dt, info.cg.iterations, info.cg.residual, rate, eta );
            std::fflush( stdout );
        }
    }
    if ( !written )
        writeOutput( step );
    const double wall = std::chrono::duration<double>( std::chrono::steady_clock::now() - start ).count();
    std::printf( "kmps: done: %ld steps to t = %.4f s in %.2f s wall, %.1f CG iterations per step, %.3e "
                 "particle-steps/s; output in %s\n",
                 step, solver->time(), wall, step ? double( cg_total ) / step : 0.0,
                 step ? step * double( solver->numParticles() ) / wall : 0.0, dir.string().c_str() );
    if ( surface )
        std::printf( "kmps: free surface in every frame: %.3f s for %d frames (%.1f ms per frame)\n", surface_seconds,
                     frame_count, 1.0e3 * surface_seconds / frame_count );
    std::printf( "kmps: to look at it: open %s in ParaView (particles%s), or draw PNGs with\n"
                 "      %s render %s   (into %s)\n",
                 ( dir / "kmps.xdmf" ).string().c_str(), surface ? " and the free surface" : "",
                 options.program.c_str(), dir.string().c_str(), ( dir / "render" ).string().c_str() );
    return 0;
}

} // namespace kmps
