#pragma once
// A small RGB raster for the 2D pictures: anti-aliased disks and lines, rectangles, a 5 x 7 bitmap font for labels,
// and a PNG writer (zlib). Host code only.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace kmps::render
{

using Rgb = std::array<double, 3>; // components in [0, 1]

class Image
{
  public:
    Image( int width, int height, const Rgb& background );
    int width() const { return _w; }
    int height() const { return _h; }
    // Blends `color` into pixel (x, y) with weight `alpha` (ignored outside the image).
    void blend( int x, int y, const Rgb& color, double alpha );
    Rgb at( int x, int y ) const;
    // Pixel coordinates: x right, y down, pixel centres at integer + 0.5.
    void fillDisk( double cx, double cy, double radius, const Rgb& color );
    void line( double x0, double y0, double x1, double y1, double width, const Rgb& color );
    void fillRect( int x0, int y0, int x1, int y1, const Rgb& color ); // [x0, x1) x [y0, y1)
    // Text of the glyphs 0-9 . - = + [ ] ( ) space and a few letters (see Image.cpp), `scale` pixels per font dot,
    // with its top left corner at (x, y). Returns the width drawn.
    int text( int x, int y, const std::string& s, int scale, const Rgb& color );
    static int textWidth( const std::string& s, int scale );
    // Throws std::runtime_error when the file cannot be written.
    void writePng( const std::string& path ) const;

  private:
    int _w, _h;
    std::vector<double> _px; // 3 per pixel, row by row from the top
};

// The "jet" colour map of the paper's pressure plots: blue - cyan - green - yellow - red over s in [0, 1].
Rgb jet( double s );

} // namespace kmps::render
