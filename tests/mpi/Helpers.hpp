#pragma once
// What the MPI tests share: the backend, the cases, and the whole particle set gathered onto every rank.
#include <kmps/io/Case.hpp>
#include <kmps/Geometry.hpp>
#include <kmps/mpi/DistributedParticles.hpp>

#include <Kokkos_Core.hpp>
#include <gtest/gtest.h>
#include <mpi.h>

#include <cstdint>
#include <string>
#include <vector>

namespace kmps::test
{

using Exec = Kokkos::DefaultExecutionSpace;
using Mem = Exec::memory_space;

inline Case loadCase( const std::string& name, const std::vector<std::string>& overrides = {} )
{
    return readCase( std::string( KMPS_CASES_DIR ) + "/" + name, overrides );
}

// The 2D dam break as it is, and the 3D one on a coarser lattice (13k particles instead of 89k).
inline Case case2d() { return loadCase( "dam_break_2d.toml" ); }
inline Case case3d() { return loadCase( "dam_break_3d.toml", { "particles.spacing=\"0.045 m\"" } ); }

inline int worldRank()
{
    int r = 0;
    MPI_Comm_rank( MPI_COMM_WORLD, &r );
    return r;
}

inline int worldSize()
{
    int s = 1;
    MPI_Comm_size( MPI_COMM_WORLD, &s );
    return s;
}

// A test fails on every rank when it fails on one, so that rank 0's report (the one printed) shows it.
class RankCollective : public ::testing::Test
{
  protected:
    void TearDown() override
    {
        int failed = HasFailure() ? 1 : 0, anywhere = 0;
        MPI_Allreduce( &failed, &anywhere, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD );
        if ( anywhere && !failed )
            ADD_FAILURE() << "failed on another rank (its messages above start with [rank N])";
    }
};

// Everyone's copy of a vector of every rank's values, rank by rank.
template <class T>
std::vector<T> allgather( const std::vector<T>& mine, MPI_Datatype type, std::vector<int>* counts_out = nullptr )
{
    const int size = worldSize();
    int n = static_cast<int>( mine.size() );
    std::vector<int> counts( size ), displs( size, 0 );
    MPI_Allgather( &n, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD );
    for ( int r = 1; r < size; ++r )
        displs[r] = displs[r - 1] + counts[r - 1];
    std::vector<T> all( displs[size - 1] + counts[size - 1] );
    MPI_Allgatherv( mine.data(), n, type, all.data(), counts.data(), displs.data(), type, MPI_COMM_WORLD );
    if ( counts_out )
        *counts_out = counts;
    return all;
}

// The owned particles of every rank, on every rank (in rank order).
inline HostParticles allgatherOwned( const HostParticles& mine, std::vector<int>* counts = nullptr )
{
    HostParticles all;
    all.dim = mine.dim;
    all.x = allgather( mine.x, MPI_DOUBLE );
    all.u = allgather( mine.u, MPI_DOUBLE );
    all.p = allgather( mine.p, MPI_DOUBLE );
    all.density = allgather( mine.density, MPI_DOUBLE );
    all.type = allgather( mine.type, MPI_INT );
    all.id = allgather( mine.id, MPI_INT64_T, counts );
    return all;
}

} // namespace kmps::test
