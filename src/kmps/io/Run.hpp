#pragma once
// A run: case -> particles -> step loop -> writers, in an output directory.
#include <kmps/io/Case.hpp>
#include <kmps/io/Checkpoint.hpp>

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
