#pragma once
// An optional pressure solver: hypre's PCG preconditioned by BoomerAMG (algebraic multigrid), through hypre's IJ
// interface, on the host (Debian's hypre is built with MPI and neither OpenMP nor CUDA), on one rank or across the ranks of a run.
// The matrix changes every step, so the AMG hierarchy is set up anew each solve; that setup is timed apart. Host
// code only: it sees no Kokkos header.
#include <string>

namespace kmps
{

struct HypreResult
{
    int iterations = 0;
    double residual = 0.0; // ||b - A x|| / ||b||
    bool converged = false;
    double setup_seconds = 0.0; // matrix transfer and AMG setup
    double solve_seconds = 0.0; // the PCG iterations
};

// Whether this build has hypre; "" if so, else what to install.
std::string hypreMissing();

class HyprePCG
{
  public:
    // strong_threshold: BoomerAMG's strength of connection (0.25 suits 2D, 0.5 3D).
    HyprePCG( double tolerance, int max_iterations, double strong_threshold );
    // Solves the CRS system (n rows, 32-bit indices) from the initial guess in x.
    HypreResult solve( int n, const int* row_map, const int* columns, const double* values, const double* b,
                       double* x ) const;
    // The same across the ranks of a communicator (given by its Fortran handle, MPI_Comm_c2f, so that this header
    // needs no MPI): this rank holds the rows [first_row, first_row + n) of the global system, its columns global
    // row ids. Collective.
    HypreResult solve( int fortran_comm, int first_row, int n, const int* row_map, const int* global_columns,
                       const double* values, const double* b, double* x ) const;

  private:
    double _tolerance;
    int _max_iterations;
    double _strong_threshold;
};

} // namespace kmps
