#pragma once
// Writers: one HDF5 file per output time, an XDMF index so that ParaView opens the whole run, and CSV series.
// They read the particle state on the host and never reach back into the solver.
#include <kmps/Particles.hpp>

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
};

// Datasets: position (N x 3), velocity (N x 3), pressure, number_density (N), type (int32), id (int64);
// attributes time [s], step, dimension. Rows are ordered by id.
void writeFrame( const std::string& path, const HostParticles& h, double time, long step );
Frame readFrame( const std::string& path );

class XdmfIndex
{
  public:
    explicit XdmfIndex( std::string path )
        : _path( std::move( path ) )
    {
    }
    // Adds a frame (its path relative to the XDMF file) and rewrites the index, so that it is valid even if the
    // run stops later.
    void add( const std::string& relative_h5, double time, int n );

  private:
    struct Entry
    {
        std::string file;
        double time;
        int n;
    };
    std::string _path;
    std::vector<Entry> _entries;
};

// A CSV file with a header line, flushed row by row.
class CsvWriter
{
  public:
    CsvWriter( const std::string& path, const std::vector<std::string>& columns );
    void row( const std::vector<double>& values );

  private:
    std::ofstream _out;
};

} // namespace kmps
