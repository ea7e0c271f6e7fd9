#pragma once
// The one layout of a frame file (io/Output.hpp: datasets, attributes, the surface group), written into an open
// HDF5 file by one writer (writeFrame) or, a block of rows each, by several ranks at once (mpi/FramesOnRanks.hpp).
#include <kmps/Particles.hpp>
#include <kmps/io/Hdf5.hpp>
#include <kmps/surface/Mesh.hpp>

namespace kmps
{

struct FrameRows
{
    hsize_t total = 0; // rows of the whole frame
    hsize_t first = 0; // this writer's particles go to rows first .. first + size - 1
};

// The frame's surface: `mesh` gives its dimension and attributes (nullptr: no surface group); its arrays, of
// `vertices` and `cells` rows in all, are written by the writer with `writes_arrays`.
struct FrameSurface
{
    const SurfaceMesh* mesh = nullptr;
    hsize_t vertices = 0, cells = 0;
    bool writes_arrays = true;
};

void writeFrameInto( hid_t file, hid_t transfer, const HostParticles& h, const FrameRows& rows, double time, long step,
                     int dim, const FrameSurface& surface );

} // namespace kmps
