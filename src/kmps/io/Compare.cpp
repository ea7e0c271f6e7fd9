#include <kmps/io/Compare.hpp>
#include <kmps/io/Output.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>
#include <unordered_map>
#include <vector>

namespace kmps
{
namespace fs = std::filesystem;

namespace
{

std::string lastFrame( const std::string& path )
{
    if ( !fs::is_directory( path ) )
        return path;
    std::vector<std::string> frames;
    if ( fs::is_directory( fs::path( path ) / "frames" ) )
        for ( const auto& e : fs::directory_iterator( fs::path( path ) / "frames" ) )
            if ( e.path().extension() == ".h5" )
                frames.push_back( e.path().string() );
    if ( frames.empty() )
        throw std::runtime_error( path + ": no frames/frame_*.h5 in this directory" );
    std::sort( frames.begin(), frames.end() );
    return frames.back();
}

void accumulate( FieldDifference& f, const double* a, const double* b, const int components, double& sum2 )
{
    double d2 = 0.0, a2 = 0.0;
    for ( int k = 0; k < components; ++k )
    {
        d2 += ( a[k] - b[k] ) * ( a[k] - b[k] );
        a2 += a[k] * a[k];
    }
    f.max = std::max( f.max, std::sqrt( d2 ) );
    f.scale = std::max( f.scale, std::sqrt( a2 ) );
    sum2 += d2;
}

} // namespace

double Comparison::relative_max() const
{
    return std::max( { position.relative(), velocity.relative(), pressure.relative() } );
}

Comparison compareRuns( const std::string& a, const std::string& b )
{
    Comparison d;
    d.frame_a = lastFrame( a );
    d.frame_b = lastFrame( b );
    const Frame fa = readFrame( d.frame_a );
    const Frame fb = readFrame( d.frame_b );
    d.time_a = fa.time;
    d.time_b = fb.time;
    if ( fa.particles.size() != fb.particles.size() )
        throw std::runtime_error( "the frames hold different particle counts (" +
                                  std::to_string( fa.particles.size() ) + " and " +
                                  std::to_string( fb.particles.size() ) + ")" );
    std::unordered_map<std::int64_t, int> index_b;
    for ( int i = 0; i < fb.particles.size(); ++i )
        index_b[fb.particles.id[i]] = i;
    double sx = 0.0, su = 0.0, sp = 0.0;
    for ( int i = 0; i < fa.particles.size(); ++i )
    {
        const auto it = index_b.find( fa.particles.id[i] );
        if ( it == index_b.end() )
            throw std::runtime_error( "particle id " + std::to_string( fa.particles.id[i] ) + " is missing from " +
                                      d.frame_b );
        const int j = it->second;
        accumulate( d.position, &fa.particles.x[3 * i], &fb.particles.x[3 * j], 3, sx );
        accumulate( d.velocity, &fa.particles.u[3 * i], &fb.particles.u[3 * j], 3, su );
        accumulate( d.pressure, &fa.particles.p[i], &fb.particles.p[j], 1, sp );
    }
    const double n = std::max( 1, fa.particles.size() );
    d.particles = fa.particles.size();
    d.position.l2 = std::sqrt( sx / n );
    d.velocity.l2 = std::sqrt( su / n );
    d.pressure.l2 = std::sqrt( sp / n );
    return d;
}

void printComparison( const Comparison& d, std::FILE* out )
{
    std::fprintf( out, "A: %s (t = %.9g s)\nB: %s (t = %.9g s)\n%ld particles matched by id\n", d.frame_a.c_str(),
                  d.time_a, d.frame_b.c_str(), d.time_b, d.particles );
    auto line = [&]( const char* name, const FieldDifference& f, const char* unit ) {
        std::fprintf( out, "%-9s max %.6e %s   L2 %.6e %s   relative max %.6e\n", name, f.max, unit, f.l2, unit,
                      f.relative() );
    };
    line( "position", d.position, "m" );
    line( "velocity", d.velocity, "m/s" );
    line( "pressure", d.pressure, "Pa" );
    std::fprintf( out, "largest relative difference %.6e\n", d.relative_max() );
}

} // namespace kmps
