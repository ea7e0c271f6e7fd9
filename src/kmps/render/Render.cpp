#include <kmps/render/Render.hpp>

#include <kmps/io/Case.hpp>
#include <kmps/io/Output.hpp>
#include <kmps/Solver.hpp>
#include <kmps/render/Image.hpp>
#include <kmps/render/MeshExport.hpp>
#include <kmps/surface/Surface.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <stdexcept>

namespace kmps::render
{
namespace fs = std::filesystem;

namespace
{

std::string quote( const std::string& s )
{
    std::string q = "'";
    for ( char ch : s )
        q += ch == '\'' ? std::string( "'\\''" ) : std::string( 1, ch );
    return q + "'";
}

bool haveProgram( const char* name )
{
    return std::system( ( std::string( "command -v " ) + name + " >/dev/null 2>&1" ).c_str() ) == 0;
}

std::string frameName( const char* prefix, const int k, const char* suffix )
{
    char name[64];
    std::snprintf( name, sizeof name, "%s%05d%s", prefix, k, suffix );
    return name;
}

std::string tail( const std::string& path, const std::size_t lines )
{
    std::ifstream in( path );
    std::vector<std::string> all;
    for ( std::string line; std::getline( in, line ); )
        all.push_back( line );
    std::string out;
    for ( std::size_t k = all.size() > lines ? all.size() - lines : 0; k < all.size(); ++k )
        out += "  " + all[k] + "\n";
    return out;
}

// The default scene, written once; the user's edits are kept.
const char* const default_scene = R"(// kmps render: the POV-Ray scene for every 3D frame. Edit it freely: kmps render never overwrites it (delete it to
// get this default back). Each frame's surface_NNNNN.inc is read before this file (povray +HI) and declares
//   kmps_time       the frame's time [s]
//   kmps_tank       the tank's inner size <length, height, width> [m]: POV-Ray's y is kmps' vertical axis
//   kmps_has_water  false when the frame has no surface
//   kmps_water      the free surface, a closed mesh2 (from the origin of the tank)
// Render one frame by hand: povray +Iscene.pov +HIsurface_00015.inc +Oframe.png +W1280 +H720 -D +A
#version 3.7;
global_settings { assumed_gamma 1.0 max_trace_level 12 }

#declare L = kmps_tank.x;
#declare H = kmps_tank.y;
#declare W = kmps_tank.z;

camera {
  location <0.8 * L, 1.6 * H + 0.45 * L, -1.25 * L - 0.6 * W>
  look_at <0.5 * L, 0.0 * H, 0.5 * W>
  angle 44
  right x * image_width / image_height
}
light_source { <-0.6 * L, 4 * H + L, -1.5 * L> rgb 1.0 }
light_source { <1.8 * L, 2 * H + L, -0.5 * L> rgb 0.45 shadowless }
background { rgb <0.86, 0.86, 0.84> }

// The floor the tank stands on.
plane { y, -0.012
  pigment { checker rgb 0.78 rgb 0.62 scale 0.1 }
  finish { ambient 0.12 diffuse 0.75 }
}

// The tank: glass walls 12 mm thick, open at the top, with dark edges to read its shape.
#declare T = 0.012;
difference {
  box { <-T, -T, -T>, <L + T, H, W + T> }
  box { <0, 0, 0>, <L, H + 1, W> }
  material {
    texture {
      pigment { rgbf <0.97, 0.98, 0.97, 0.93> }
      finish { ambient 0 diffuse 0.03 specular 0.4 roughness 0.003 reflection { 0.02, 0.2 fresnel on } conserve_energy }
    }
    interior { ior 1.5 }
  }
}
#macro Edge( A, B ) cylinder { A, B, 0.003 pigment { rgb 0.25 } finish { ambient 0.2 } } #end
union {
  Edge( <-T, H, -T>, <L + T, H, -T> ) Edge( <-T, H, W + T>, <L + T, H, W + T> )
  Edge( <-T, H, -T>, <-T, H, W + T> ) Edge( <L + T, H, -T>, <L + T, H, W + T> )
  Edge( <-T, -T, -T>, <-T, H, -T> ) Edge( <L + T, -T, -T>, <L + T, H, -T> )
  Edge( <-T, -T, W + T>, <-T, H, W + T> ) Edge( <L + T, -T, W + T>, <L + T, H, W + T> )
  Edge( <-T, -T, -T>, <L + T, -T, -T> ) Edge( <-T, -T, W + T>, <L + T, -T, W + T> )
}

// The water: refracting (ior 1.33), with a blue tint that deepens with the distance travelled in it.
#if ( kmps_has_water )
object { kmps_water
  material {
    texture {
      pigment { rgbf <0.55, 0.78, 1.0, 0.75> }
      finish { ambient 0.02 diffuse 0.12 specular 0.7 roughness 0.002 reflection { 0.03, 1.0 fresnel on } conserve_energy }
    }
    interior { ior 1.33 fade_distance 0.25 fade_power 1001 fade_color <0.15, 0.45, 0.8> }
  }
}
#end
)";

// The pressure scale of the 2D pictures: the hydrostatic pressure at the foot of the tallest water block (one
// scale for every frame of the run).
double pressureScale( const Case& c )
{
    double g = 0.0, height = 0.0;
    for ( double v : c.gravity )
        g += v * v;
    for ( const auto& b : c.water )
        height = std::max( height, b.hi[c.dim - 1] - b.lo[c.dim - 1] );
    return c.density * std::sqrt( g ) * height;
}

std::string fixed( const double v, const int digits )
{
    char buf[32];
    std::snprintf( buf, sizeof buf, "%.*f", digits, v );
    return buf;
}

// The 2D picture: particles as disks coloured by pressure, the iso-line, a colour bar and the time.
void draw2D( const Frame& f, const Case& c, const int width, const int height, const std::string& path )
{
    const HostParticles& h = f.particles;
    const Rgb white{ 1.0, 1.0, 1.0 }, black{ 0.0, 0.0, 0.0 };
    Image img( width, height, white );
    double lo[2] = { 1e300, 1e300 }, hi[2] = { -1e300, -1e300 };
    for ( int i = 0; i < h.size(); ++i )
        for ( int d = 0; d < 2; ++d )
        {
            lo[d] = std::min( lo[d], h.x[3 * i + d] );
            hi[d] = std::max( hi[d], h.x[3 * i + d] );
        }
    // The tank (walls included) up to its height, and any fluid above it.
    hi[1] = std::min( hi[1], std::max( c.tank_size[1] + c.l0, lo[1] ) );
    for ( int i = 0; i < h.size(); ++i )
        if ( h.type[i] == Fluid )
            hi[1] = std::max( hi[1], h.x[3 * i + 1] );
    const int scale = std::max( 1, height / 240 );
    const int title = 12 * scale, margin = 6 * scale;
    const int bar_w = std::max( 8, width / 50 ), labels = Image::textWidth( "00.0", scale ) + 4 * scale;
    const double plot_w = width - 3 * margin - bar_w - labels, plot_h = height - title - 2 * margin;
    const double s = std::min( plot_w / ( hi[0] - lo[0] + c.l0 ), plot_h / ( hi[1] - lo[1] + c.l0 ) );
    const double x0 = margin + 0.5 * ( plot_w - s * ( hi[0] - lo[0] ) ),
                 y0 = title + margin + 0.5 * ( plot_h + s * ( hi[1] - lo[1] ) );
    auto px = [&]( double x ) { return x0 + s * ( x - lo[0] ); };
    auto py = [&]( double y ) { return y0 - s * ( y - lo[1] ); };
    const double pmax = pressureScale( c ) > 0.0 ? pressureScale( c ) : 1.0;
    const double r = std::max( 0.5, 0.5 * c.l0 * s );
    for ( int i = 0; i < h.size(); ++i )
    {
        const Rgb color = h.type[i] == Fluid ? jet( h.p[i] / pmax )
                          : h.type[i] == Wall ? Rgb{ 0.45, 0.45, 0.45 }
                                              : Rgb{ 0.72, 0.72, 0.72 };
        img.fillDisk( px( h.x[3 * i] ), py( h.x[3 * i + 1] ), r, color );
    }
    if ( f.has_surface )
    {
        const SurfaceMesh& m = f.surface;
        const double w = std::max( 1.5, 0.2 * c.l0 * s );
        for ( int k = 0; k < m.numCells(); ++k )
        {
            const double* a = &m.vertices[3 * m.cells[2 * k]];
            const double* b = &m.vertices[3 * m.cells[2 * k + 1]];
            img.line( px( a[0] ), py( a[1] ), px( b[0] ), py( b[1] ), w, Rgb{ 0.05, 0.05, 0.3 } );
        }
    }
    // Colour bar: 0 at the bottom, the hydrostatic scale at the top, five labels in kPa.
    const int bx = width - margin - labels - bar_w, by0 = title + margin + 2 * title, by1 = height - margin - 4 * scale;
    for ( int y = by0; y < by1; ++y )
        img.fillRect( bx, y, bx + bar_w, y + 1, jet( double( by1 - 1 - y ) / ( by1 - 1 - by0 ) ) );
    for ( int k = 0; k <= 4; ++k )
    {
        const int y = by1 - 1 - ( by1 - 1 - by0 ) * k / 4;
        img.fillRect( bx + bar_w, y, bx + bar_w + 3 * scale, y + std::max( 1, scale / 2 ), black );
        img.text( bx + bar_w + 4 * scale, y - 3 * scale, fixed( pmax * k / 4 / 1000.0, 1 ), scale, black );
    }
    img.text( std::min( bx - 2 * scale, width - 1 - Image::textWidth( "p [kPa]", scale ) ), by0 - 2 * title + 2 * scale,
              "p [kPa]", scale, black );
    img.text( margin, margin, "t = " + fixed( f.time, 3 ) + " s", scale + 1, black );
    img.writePng( path );
}

} // namespace

std::string parseRenderArgs( const std::vector<std::string>& args, RenderOptions& o )
{
    int selections = 0;
    for ( std::size_t i = 0; i < args.size(); ++i )
    {
        const std::string& a = args[i];
        const bool valued = a == "--frame" || a == "--time" || a == "--size" || a == "--out";
        if ( valued && i + 1 >= args.size() )
            return a + " needs a value";
        if ( a == "--frame" )
        {
            const std::string& v = args[++i];
            char* end = nullptr;
            const long k = std::strtol( v.c_str(), &end, 10 );
            if ( v.empty() || *end != '\0' || k < 0 || k > 99999 )
                return "--frame: '" + v + "' is not a frame number (0, 1, ...)";
            o.frame = static_cast<int>( k );
            o.select = RenderOptions::Select::Frame;
            ++selections;
        }
        else if ( a == "--time" )
        {
            const std::string& v = args[++i];
            char* end = nullptr;
            const double t = std::strtod( v.c_str(), &end );
            if ( v.empty() || ( *end != '\0' && std::string( end ) != "s" && std::string( end ) != " s" ) ||
                 !( t >= 0.0 ) )
                return "--time: '" + v + "' is not a time in seconds (e.g. 0.3)";
            o.time = t;
            o.select = RenderOptions::Select::Time;
            ++selections;
        }
        else if ( a == "--all" )
        {
            o.select = RenderOptions::Select::All;
            ++selections;
        }
        else if ( a == "--size" )
        {
            const std::string& v = args[++i];
            std::smatch m;
            if ( !std::regex_match( v, m, std::regex( "([0-9]{1,5})x([0-9]{1,5})" ) ) )
                return "--size: '" + v + "' is not WIDTHxHEIGHT (e.g. 1280x720)";
            o.width = std::stoi( m[1] );
            o.height = std::stoi( m[2] );
            if ( o.width < 16 || o.height < 16 || o.width > 16384 || o.height > 16384 )
                return "--size: " + v + " is outside 16x16 .. 16384x16384";
        }
        else if ( a == "--out" )
            o.out_dir = args[++i];
        else if ( a == "--movie" )
            o.movie = true;
        else if ( a == "--export-only" )
            o.export_only = true;
        else if ( a == "--remesh" )
            o.remesh = true;
        else if ( a.rfind( "--", 0 ) == 0 )
            return "render: unknown option '" + a + "' (see kmps --help)";
        else if ( o.run_dir.empty() )
            o.run_dir = a;
        else
            return "render takes one run directory; '" + a + "' is a second";
    }
    if ( o.run_dir.empty() )
        return "render needs a run directory (see kmps --help)";
    if ( selections > 1 )
        return "render: give one of --frame, --time and --all";
    if ( o.movie && o.select != RenderOptions::Select::All )
        return "--movie needs --all";
    if ( o.movie && o.export_only )
        return "--movie makes pictures; it cannot go with --export-only";
    if ( o.out_dir.empty() )
        o.out_dir = ( fs::path( o.run_dir ) / "render" ).string();
    return "";
}

std::string checkRender( RenderOptions& o, int& code )
{
    code = 2;
    const fs::path dir( o.run_dir );
    if ( !fs::is_directory( dir ) )
        return "render: run directory '" + o.run_dir + "' not found";
    if ( !fs::is_regular_file( dir / "case.resolved.toml" ) || !fs::is_directory( dir / "frames" ) )
        return "render: '" + o.run_dir + "' is not a kmps run directory (no case.resolved.toml and frames/)";
    o.frame_files.clear();
    for ( int k = 0;; ++k )
    {
        const fs::path p = dir / "frames" / frameName( "frame_", k, ".h5" );
        if ( !fs::is_regular_file( p ) )
            break;
        o.frame_files.push_back( p.string() );
    }
    const int n = static_cast<int>( o.frame_files.size() );
    if ( n == 0 )
        return "render: '" + o.run_dir + "' has no frames (frames/frame_00000.h5 ...)";
    o.frames.clear();
    switch ( o.select )
    {
    case RenderOptions::Select::Last:
        o.frames = { n - 1 };
        break;
    case RenderOptions::Select::Frame:
        if ( o.frame >= n )
            return "--frame: " + std::to_string( o.frame ) + " is out of range (the run has " + std::to_string( n ) +
                   " frames, 0.." + std::to_string( n - 1 ) + ")";
        o.frames = { o.frame };
        break;
    case RenderOptions::Select::Time:
    {
        int best = 0;
        double best_d = 1e300, last = 0.0, first = 0.0;
        for ( int k = 0; k < n; ++k )
        {
            const double t = readFrameTime( o.frame_files[k] );
            if ( k == 0 )
                first = t;
            last = t;
            if ( std::abs( t - o.time ) < best_d )
            {
                best_d = std::abs( t - o.time );
                best = k;
            }
        }
        const double spacing = n > 1 ? ( last - first ) / ( n - 1 ) : 0.0;
        if ( o.time > last + 0.5 * spacing + 1e-9 )
            return "--time: " + fixed( o.time, 4 ) + " s is out of range (the run's frames span " + fixed( first, 4 ) +
                   " to " + fixed( last, 4 ) + " s)";
        o.frames = { best };
        break;
    }
    case RenderOptions::Select::All:
        for ( int k = 0; k < n; ++k )
            o.frames.push_back( k );
        break;
    }
    Case c;
    try
    {
        c = readCase( ( dir / "case.resolved.toml" ).string() );
    }
    catch ( const CaseError& e )
    {
        return std::string( "render: " ) + e.what();
    }
    code = 4;
    if ( c.dim == 3 && !o.export_only && !haveProgram( "povray" ) )
        return "render: povray not found: 3D pictures are rendered by POV-Ray; install the Debian package povray "
               "(apt-get install povray), or pass --export-only for the PLY and POV-Ray mesh files alone";
    if ( o.movie && !haveProgram( "ffmpeg" ) )
        return "render: ffmpeg not found: --movie needs it; install the Debian package ffmpeg (apt-get install ffmpeg)";
    code = 0;
    return "";
}

int renderRun( const RenderOptions& o )
{
    const fs::path dir( o.run_dir ), out( o.out_dir );
    const Case c = readCase( ( dir / "case.resolved.toml" ).string() );
    fs::create_directories( out );
    const fs::path scene = out / "scene.pov";
    if ( c.dim == 3 && !o.export_only )
    {
        if ( !fs::exists( scene ) )
        {
            std::ofstream( scene ) << default_scene;
            std::printf( "kmps render: wrote the scene %s (edit it: camera, lights, materials; it is kept)\n",
                         scene.string().c_str() );
        }
        else
            std::printf( "kmps render: using the scene %s\n", scene.string().c_str() );
    }
    std::unique_ptr<SurfaceExtractor> extractor;
    double povray_seconds = 0.0;
    for ( const int k : o.frames )
    {
        Frame f = readFrame( o.frame_files[k] );
        if ( !f.has_surface || o.remesh )
        {
            // A run written with output.surface = false, or --remesh: the surface from the frame's particles, on
            // the first enabled backend (Kokkos' default threads).
            if ( !extractor )
                extractor = createSurfaceExtractor( enabledBackends().front(), surfaceParams( c ) );
            double best = 1e300;
            SurfaceTimes parts;
            for ( int repeat = 0; repeat < ( o.remesh ? 3 : 1 ); ++repeat )
            {
                const auto start = std::chrono::steady_clock::now();
                f.surface = extractor->extract( f.particles );
                const double seconds =
                    std::chrono::duration<double>( std::chrono::steady_clock::now() - start ).count();
                if ( seconds < best )
                {
                    best = seconds;
                    parts = extractor->lastTimes();
                }
            }
            f.has_surface = true;
            std::printf( "kmps render: frame %d surface on %s: %d grid nodes (spacing %.4g m, radius %.4g m), %d "
                         "vertices, %d %s in %.3f s (upload %.3f, colour field %.3f, marching %.3f; best of %d)\n",
                         k, enabledBackends().front().c_str(), parts.nodes, c.surface_spacing, c.surface_radius,
                         f.surface.numVertices(), f.surface.numCells(), c.dim == 3 ? "triangles" : "segments", best,
                         parts.upload, parts.field, parts.march, o.remesh ? 3 : 1 );
        }
        const std::string png = ( out / frameName( "frame_", k, ".png" ) ).string();
        writePly( ( out / frameName( "surface_", k, ".ply" ) ).string(), f.surface, f.time );
        if ( c.dim == 2 )
        {
            if ( !o.export_only )
            {
                draw2D( f, c, o.width, o.height, png );
                std::printf( "kmps render: frame %d (t = %.4f s): %s\n", k, f.time, png.c_str() );
            }
            continue;
        }
        char tank[160];
        std::snprintf( tank, sizeof tank, "#declare kmps_tank = <%.9g, %.9g, %.9g>;\n", c.tank_size[0],
                       c.tank_size[2], c.tank_size[1] );
        const std::string inc = ( out / frameName( "surface_", k, ".inc" ) ).string();
        writePovMesh( inc, f.surface, f.time, tank );
        if ( o.export_only )
        {
            std::printf( "kmps render: frame %d (t = %.4f s): %s and .ply\n", k, f.time, inc.c_str() );
            continue;
        }
        const std::string log = ( out / frameName( "povray_", k, ".log" ) ).string();
        const std::string cmd = "povray +I" + quote( scene.string() ) + " +HI" + quote( inc ) + " +O" + quote( png ) +
                                " +W" + std::to_string( o.width ) + " +H" + std::to_string( o.height ) +
                                " -D -P +A0.3 +FN >" + quote( log ) + " 2>&1";
        const auto start = std::chrono::steady_clock::now();
        const int status = std::system( cmd.c_str() );
        const double seconds = std::chrono::duration<double>( std::chrono::steady_clock::now() - start ).count();
        povray_seconds += seconds;
        if ( status != 0 || !fs::is_regular_file( png ) )
        {
            std::fprintf( stderr, "kmps render: povray failed on frame %d (exit status %d); its messages (%s):\n%s",
                          k, status, log.c_str(), tail( log, 25 ).c_str() );
            return 4;
        }
        fs::remove( log );
        std::printf( "kmps render: frame %d (t = %.4f s): %s (povray %.1f s)\n", k, f.time, png.c_str(), seconds );
        std::fflush( stdout );
    }
    if ( o.movie )
    {
        const std::string mp4 = ( out / "movie.mp4" ).string(), log = ( out / "ffmpeg.log" ).string();
        const double fps = std::clamp( std::round( 1.0 / c.output_interval ), 1.0, 60.0 );
        const std::string cmd = "ffmpeg -y -loglevel error -framerate " + fixed( fps, 0 ) + " -start_number 0 -i " +
                                quote( ( out / "frame_%05d.png" ).string() ) +
                                " -vf 'scale=trunc(iw/2)*2:trunc(ih/2)*2' -c:v libx264 -pix_fmt yuv420p " +
                                quote( mp4 ) + " >" + quote( log ) + " 2>&1";
        if ( std::system( cmd.c_str() ) != 0 || !fs::is_regular_file( mp4 ) )
        {
            std::fprintf( stderr, "kmps render: ffmpeg failed; its messages (%s):\n%s", log.c_str(),
                          tail( log, 25 ).c_str() );
            return 4;
        }
        fs::remove( log );
        std::printf( "kmps render: movie %s (%d frames at %.0f per second: real time)\n", mp4.c_str(),
                     int( o.frames.size() ), fps );
    }
    if ( c.dim == 3 && !o.export_only )
        std::printf( "kmps render: %d frame(s), povray %.1f s in all\n", int( o.frames.size() ), povray_seconds );
    return 0;
}

} // namespace kmps::render
