#pragma once
// Writers: one HDF5 file per output time, an XDMF index so that ParaView opens the whole run, and CSV series.
// They read the particle state on the host and never reach back into the solver.
#include <kmps/Particles.hpp>
#include <kmps/surface/Mesh.hpp>

#include <fstream>
#include <string>
#include <vector>

namespace kmps
{

struct Frame
{
    HostParticles particles;
    double time = 0.0;
    long step = 0;
    bool has_surface = false;
    SurfaceMesh surface;
};

// Datasets: position (N x 3), velocity (N x 3), pressure, number_density (N), type (int32), id (int64);
// attributes time [s], step, dimension. Rows are ordered by id. With a surface, the group /surface holds
// vertices (V x 3), normals (V x 3) and triangles (T x 3, 3D) or segments (S x 2, 2D) as int32 vertex indices
// from 0, with attributes level, spacing [m] and radius [m].
void writeFrame( const std::string& path, const HostParticles& h, double time, long step,
                 const SurfaceMesh* surface = nullptr );
Frame readFrame( const std::string& path );
// The time attribute of a frame file alone [s].
double readFrameTime( const std::string& path );

// What the XDMF index says of a frame, read without its arrays.
struct FrameSummary
{
    double time = 0.0;
    long step = 0;
    int n = 0;
    int dim = 3;
    int surface_vertices = 0, surface_cells = 0;
    bool has_surface = false;
};
FrameSummary readFrameSummary( const std::string& path );

class XdmfIndex
{
  public:
    explicit XdmfIndex( std::string path )
        : _path( std::move( path ) )
    {
    }
    // Adds a frame (its path relative to the XDMF file) and rewrites the index, so that it is valid even if the
    // run stops later. Each time is a spatial collection of the particles and, where the frame has a non-empty
    // one, the surface (triangles in 3D, a polyline of segments in 2D), so that ParaView shows both.
    void add( const std::string& relative_h5, double time, int n, const SurfaceMesh* surface = nullptr );
    // A frame already written (a run continued from a checkpoint): listed at the next add().
    void addExisting( const std::string& relative_h5, const FrameSummary& f );

  private:
    struct Entry
    {
        std::string file;
        double time;
        int n;
        int dim = 3;
        int surface_vertices = 0;
        int surface_cells = 0;
    };
    std::string _path;
    std::vector<Entry> _entries;
};

// A CSV file with a header line, flushed row by row. With `after_step` >= 0 an existing file is continued: its
// rows of later steps (the first column) are dropped, also a last line cut short by a killed run.
class CsvWriter
{
  public:
    CsvWriter( const std::string& path, const std::vector<std::string>& columns, long after_step = -1 );
    void row( const std::vector<double>& values );

  private:
    std::string _path;
    std::ofstream _out;
};

} // namespace kmps
