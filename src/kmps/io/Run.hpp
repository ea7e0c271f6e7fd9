#pragma once
// A run: case -> particles -> step loop -> writers, in an output directory.
#include <kmps/io/Case.hpp>
#include <kmps/io/Checkpoint.hpp>
#include <kmps/Solver.hpp>
#include <kmps/surface/Mesh.hpp>

#include <functional>
#include <memory>
#include <string>

namespace kmps
{

struct RunOptions
{
    std::string case_path;
    std::string output_dir;
    std::string backend;
    bool overwrite = false;
    long steps = 0;               // stop after this many steps of this invocation (0: at time.end)
    std::string restart_dir;      // the run a restart continues (its latest checkpoint)
    std::string program = "kmps"; // as invoked, for the closing message

    // A run on several MPI ranks (mpi/RunOnRanks.cpp sets these; one rank leaves them as they are): every rank
    // runs the step loop through `make_solver`'s collective solver, only the root writes files and prints, and
    // `any_rank` makes a rank's flag (a stop signal) every rank's.
    std::function<std::unique_ptr<SolverBase>( const Case&, const HostParticles& )> make_solver;
    bool root = true;
    std::function<bool( bool )> any_rank;
    std::string ranks_note; // for the log: "4 MPI ranks as 2 x 2 blocks ..."
    std::function<void( const SolverBase&, double wall_seconds )> on_finish; // on every rank, when the loop ends
    // The frames on several ranks (mpi/FramesOnRanks.hpp): every rank writes its part of each frame's file, and
    // the root extracts the free surface from the fluid that `surface_fluid` gathers to it. Unset (one rank): the
    // root writes a snapshot of the solver by writeFrame().
    std::function<HostParticles( const SolverBase& )> surface_fluid;
    std::function<void( const SolverBase&, const std::string& path, long step, const SurfaceMesh* )> write_frame;
};

// Refuses (with the reason) an output directory that holds an earlier run, unless overwrite; "" when usable.
std::string checkOutputDir( const std::string& dir, bool overwrite );
// Creates the directory (and its parents) and tries a file in it: the reason it cannot be written to, or "".
std::string checkWritable( const std::string& dir );

// The case keys a restart may change with --set: they change what is written, not the motion.
bool restartMayChange( const std::string& key );

// Runs the case, from t = 0 or from a checkpoint (a restart: into the run it came from when the output directory is
// that run's, appending, or into a new one). Every run ends by writing DIR/checkpoint.h5, also when stopped by
// --steps, SIGINT or SIGTERM. Returns the process exit code: 0; 3 after a blow-up; 130 after SIGINT, 143 after
// SIGTERM.
int runCase( const Case& c, const RunOptions& options, const Checkpoint* from = nullptr );

} // namespace kmps
