#pragma once
// A checkpoint: everything the next step needs, so that a run continued from it gives the same bits as one that
// never stopped (on the same backend and thread count), and what the writers need to go on with the same run.
#include <cstdint>
#include <string>
#include <vector>

namespace kmps
{

// The solver's state in the solver's own particle order (the order its sums run in), with the positions its
// neighbor lists were last built at: rebuilt there, the lists are the ones the run had.
struct SolverState
{
    int dim = 2;
    long step = 0;      // steps completed
    double time = 0.0;  // [s]
    double u_max = 0.0; // [m/s] for the CFL condition of the next step
    std::vector<double> x, u, x_ref; // 3 per particle; x_ref: where the pressure list was built
    std::vector<double> x_ref_velocity; // where the velocity list was built (empty: at x_ref)
    double velocity_skin = -1.0;        // [m] the skin it was built with (negative: the case's neighbor_skin)
    std::vector<double> p;
    std::vector<double> density, density_prev; // n^k and n^{k-1} (Eq. 7)
    std::vector<int> type;
    std::vector<std::int64_t> id;
    int size() const { return static_cast<int>( type.size() ); }
};

struct Checkpoint
{
    SolverState state;
    std::string case_toml;    // the resolved case of the run
    int frames = 0;           // frames written so far: the next one is frame_<frames>
    double next_output = 0.0; // [s] the time of the next frame
    std::string backend;      // where it was written: bits repeat on the same backend and thread count
    int threads = 1;
};

// Written under a temporary name and renamed, so that the file is either whole or absent (also after SIGKILL).
void writeCheckpoint( const std::string& path, const Checkpoint& c );
// Throws std::runtime_error naming the file and what is wrong with it.
Checkpoint readCheckpoint( const std::string& path );
// The step a checkpoint file holds, or -1 when it cannot be read (absent, partial, not a checkpoint).
long checkpointStep( const std::string& path );

// The checkpoint a restart of RUN_DIR continues from: the one with the most steps among RUN_DIR/checkpoint.h5
// and RUN_DIR/checkpoints/*.h5; "" when there is none.
std::string latestCheckpoint( const std::string& run_dir );

} // namespace kmps
