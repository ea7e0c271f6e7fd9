#pragma once
// `kmps run` on several MPI ranks (mpirun -np N kmps run CASE): the run of io/Run.cpp with the step loop of
// DistributedSolver on every rank and the output written by rank 0, one series as on one rank.
#include <kmps/io/Case.hpp>
#include <kmps/io/Checkpoint.hpp>
#include <kmps/io/Run.hpp>

#include <string>

namespace kmps::mpi
{

// Why this case cannot run on the ranks of MPI_COMM_WORLD with `backend` (a rank count its domain cannot be split
// into, an option the distributed step does not run, a backend other than the default), or "". Collective.
std::string checkRanks( const Case& c, const std::string& backend );

// runCase on every rank of MPI_COMM_WORLD (MPI and Kokkos initialized). Returns runCase's exit code, the same on
// every rank.
int runCaseOnRanks( const Case& c, RunOptions options, const Checkpoint* from );

} // namespace kmps::mpi
