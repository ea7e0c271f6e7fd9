#pragma once
// The frames of a run on ranks, written by every rank at once: the file of writeFrame() (io/Output.hpp: the same
// datasets and attributes, rows ordered by id), so that ParaView, kmps compare and kmps render read it as a frame
// of one rank. No rank holds the whole state:
//   1. each particle goes to the rank that writes it: the ids are cut into one equal range per rank, and an
//      all-to-all brings each rank the particles of its range, which it orders by id;
//   2. the ranges follow each other in id order, so rank r writes one contiguous block of rows, from the sum of
//      the counts of ranks < r, into each dataset of one shared file (parallel HDF5 over MPI-IO, collective).
// The free surface is extracted on rank 0 from the fluid gathered there (gatherFluidToRoot: positions and ids,
// 32 B per fluid particle) and written into the same file by rank 0.
#include <kmps/Particles.hpp>
#include <kmps/surface/Mesh.hpp>

#include <mpi.h>

#include <string>

namespace kmps::mpi
{

// `owned`: this rank's particles, in any order. `surface`: the mesh on rank 0 when the frame has one (nullptr on
// the other ranks, and on rank 0 when it has none). `path`: rank 0's is taken. Collective; the file appears whole
// (written as path + ".part", renamed by rank 0) or not at all.
void writeFrameOnRanks( MPI_Comm comm, const std::string& path, const HostParticles& owned, double time, long step,
                        const SurfaceMesh* surface );

// The particles each rank writes (step 1 above): this rank's range of ids, ordered by id, and the row of the file
// its first particle goes to. Collective.
struct FrameBlock
{
    HostParticles particles;
    long first_row = 0;
    long rows = 0; // of the whole frame
};
FrameBlock frameBlock( MPI_Comm comm, const HostParticles& owned );

// The fluid of every rank on rank 0 (positions, type and id, ordered by id), empty elsewhere: what the free
// surface is extracted from. Collective.
HostParticles gatherFluidToRoot( MPI_Comm comm, const HostParticles& owned );

} // namespace kmps::mpi
