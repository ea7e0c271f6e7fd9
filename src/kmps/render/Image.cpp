#include <kmps/render/Image.hpp>

#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <stdexcept>

namespace kmps::render
{
namespace
{

// 5 x 7 glyphs, one string of 7 rows of 5 dots each ('#' set).
const std::map<char, const char*>& font()
{
    static const std::map<char, const char*> glyphs{
        { '0', ".###.#...##..###.#.###..##...#.###." }, { '1', "..#...##....#....#....#....#...###." },
        { '2', ".###.#...#....#...#...#...#...#####" }, { '3', "#####...#...#.....#.....##...#.###." },
        { '4', "...#...##..#.#.#..#.#####...#....#." }, { '5', "######....####.....#....##...#.###." },
        { '6', "..##..#...#....####.#...##...#.###." }, { '7', "#####....#...#...#...#....#....#..." },
        { '8', ".###.#...##...#.###.#...##...#.###." }, { '9', ".###.#...##...#.####....#...#..##.." },
        { '.', "..........................##...##.." }, { '-', "...............#####..............." },
        { '+', ".......#....#..#####..#....#......." }, { '=', "..........#####.....#####.........." },
        { ' ', "..................................." }, { '[', ".###..#....#....#....#....#....###." },
        { ']', ".###....#....#....#....#....#..###." }, { '(', "...#...#...#....#....#.....#.....#." },
        { ')', ".#.....#.....#....#....#...#...#..." }, { 't', ".#....#...###...#....#....#..#..##." },
        { 'p', "..........####.#...#####.#....#...." }, { 'k', "#....#....#..#.#.#..##...#.#..#..#." },
        { 'P', "####.#...##...#####.#....#....#...." }, { 'a', "...........###.....#.#####...#.####" },
        { 's', "...........#####.....###.....#####." }, { 'm', "..........##.#.#.#.##.#.##...##...#" },
        { 'e', "...........###.#...#######.....###." }, { 'x', "..........#...#.#.#...#...#.#.#...#" },
        { 'y', "..........#...##...#.####....#.###." }, { 'z', "..........#####...#...#...#...#####" },
    };
    return glyphs;
}

} // namespace

Image::Image( const int width, const int height, const Rgb& background )
    : _w( width )
    , _h( height )
    , _px( 3 * std::size_t( width ) * height )
{
    for ( std::size_t p = 0; p < _px.size(); p += 3 )
        for ( int k = 0; k < 3; ++k )
            _px[p + k] = background[k];
}

void Image::blend( const int x, const int y, const Rgb& color, double alpha )
{
    if ( x < 0 || y < 0 || x >= _w || y >= _h || alpha <= 0.0 )
        return;
    alpha = std::min( alpha, 1.0 );
    double* p = &_px[3 * ( std::size_t( y ) * _w + x )];
    for ( int k = 0; k < 3; ++k )
        p[k] = ( 1.0 - alpha ) * p[k] + alpha * color[k];
}

Rgb Image::at( const int x, const int y ) const
{
    const double* p = &_px[3 * ( std::size_t( y ) * _w + x )];
    return { p[0], p[1], p[2] };
}

void Image::fillDisk( const double cx, const double cy, const double radius, const Rgb& color )
{
    const int x0 = static_cast<int>( std::floor( cx - radius - 1 ) ), x1 = static_cast<int>( std::ceil( cx + radius + 1 ) );
    const int y0 = static_cast<int>( std::floor( cy - radius - 1 ) ), y1 = static_cast<int>( std::ceil( cy + radius + 1 ) );
    for ( int y = std::max( y0, 0 ); y <= std::min( y1, _h - 1 ); ++y )
        for ( int x = std::max( x0, 0 ); x <= std::min( x1, _w - 1 ); ++x )
        {
            // Coverage from the distance of the pixel centre to the rim, over one pixel.
            const double d = std::hypot( x + 0.5 - cx, y + 0.5 - cy );
            blend( x, y, color, std::clamp( radius - d + 0.5, 0.0, 1.0 ) );
        }
}

void Image::line( const double x0, const double y0, const double x1, const double y1, const double width,
                  const Rgb& color )
{
    const double dx = x1 - x0, dy = y1 - y0, len2 = dx * dx + dy * dy, half = 0.5 * width;
    const int bx0 = static_cast<int>( std::floor( std::min( x0, x1 ) - half - 1 ) );
    const int bx1 = static_cast<int>( std::ceil( std::max( x0, x1 ) + half + 1 ) );
    const int by0 = static_cast<int>( std::floor( std::min( y0, y1 ) - half - 1 ) );
    const int by1 = static_cast<int>( std::ceil( std::max( y0, y1 ) + half + 1 ) );
    for ( int y = std::max( by0, 0 ); y <= std::min( by1, _h - 1 ); ++y )
        for ( int x = std::max( bx0, 0 ); x <= std::min( bx1, _w - 1 ); ++x )
        {
            const double px = x + 0.5 - x0, py = y + 0.5 - y0;
            const double t = len2 > 0.0 ? std::clamp( ( px * dx + py * dy ) / len2, 0.0, 1.0 ) : 0.0;
            const double d = std::hypot( px - t * dx, py - t * dy );
            blend( x, y, color, std::clamp( half - d + 0.5, 0.0, 1.0 ) );
        }
}

void Image::fillRect( const int x0, const int y0, const int x1, const int y1, const Rgb& color )
{
    for ( int y = std::max( y0, 0 ); y < std::min( y1, _h ); ++y )
        for ( int x = std::max( x0, 0 ); x < std::min( x1, _w ); ++x )
            blend( x, y, color, 1.0 );
}

int Image::textWidth( const std::string& s, const int scale ) { return static_cast<int>( s.size() ) * 6 * scale; }

int Image::text( const int x, const int y, const std::string& s, const int scale, const Rgb& color )
{
    const auto& glyphs = font();
    int cx = x;
    for ( const char ch : s )
    {
        const auto it = glyphs.find( ch );
        if ( it != glyphs.end() )
            for ( int r = 0; r < 7; ++r )
                for ( int c = 0; c < 5; ++c )
                    if ( it->second[5 * r + c] == '#' )
                        fillRect( cx + c * scale, y + r * scale, cx + ( c + 1 ) * scale, y + ( r + 1 ) * scale, color );
        cx += 6 * scale;
    }
    return cx - x;
}

namespace
{
void put32( std::vector<unsigned char>& out, const std::uint32_t v )
{
    for ( int s = 24; s >= 0; s -= 8 )
        out.push_back( static_cast<unsigned char>( v >> s ) );
}

void chunk( std::FILE* f, const char* type, const std::vector<unsigned char>& data )
{
    std::vector<unsigned char> head;
    put32( head, static_cast<std::uint32_t>( data.size() ) );
    head.insert( head.end(), type, type + 4 );
    uLong crc = crc32( 0L, reinterpret_cast<const Bytef*>( type ), 4 );
    if ( !data.empty() )
        crc = crc32( crc, data.data(), static_cast<uInt>( data.size() ) );
    std::vector<unsigned char> tail;
    put32( tail, static_cast<std::uint32_t>( crc ) );
    std::fwrite( head.data(), 1, head.size(), f );
    if ( !data.empty() )
        std::fwrite( data.data(), 1, data.size(), f );
    std::fwrite( tail.data(), 1, tail.size(), f );
}
} // namespace

void Image::writePng( const std::string& path ) const
{
    // 8-bit RGB, no interlace; every row with filter 0 (none).
    std::vector<unsigned char> raw;
    raw.reserve( ( 3 * std::size_t( _w ) + 1 ) * _h );
    for ( int y = 0; y < _h; ++y )
    {
        raw.push_back( 0 );
        for ( int x = 0; x < 3 * _w; ++x )
            raw.push_back( static_cast<unsigned char>(
                std::lround( 255.0 * std::clamp( _px[3 * std::size_t( y ) * _w + x], 0.0, 1.0 ) ) ) );
    }
    uLongf size = compressBound( static_cast<uLong>( raw.size() ) );
    std::vector<unsigned char> packed( size );
    if ( compress2( packed.data(), &size, raw.data(), static_cast<uLong>( raw.size() ), 6 ) != Z_OK )
        throw std::runtime_error( "PNG: zlib compression failed" );
    packed.resize( size );
    std::vector<unsigned char> header;
    put32( header, static_cast<std::uint32_t>( _w ) );
    put32( header, static_cast<std::uint32_t>( _h ) );
    header.insert( header.end(), { 8, 2, 0, 0, 0 } );
    const std::string tmp = path + ".part";
    std::FILE* f = std::fopen( tmp.c_str(), "wb" );
    if ( !f )
        throw std::runtime_error( "cannot write " + tmp );
    const unsigned char signature[8] = { 0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n' };
    std::fwrite( signature, 1, 8, f );
    chunk( f, "IHDR", header );
    chunk( f, "IDAT", packed );
    chunk( f, "IEND", {} );
    const bool ok = std::fclose( f ) == 0;
    if ( !ok || std::rename( tmp.c_str(), path.c_str() ) != 0 )
        throw std::runtime_error( "cannot write " + path );
}

Rgb jet( double s )
{
    s = std::clamp( s, 0.0, 1.0 );
    auto ramp = [&]( double centre ) { return std::clamp( 1.5 - std::abs( 4.0 * s - centre ), 0.0, 1.0 ); };
    return { ramp( 3.0 ), ramp( 2.0 ), ramp( 1.0 ) };
}

} // namespace kmps::render
