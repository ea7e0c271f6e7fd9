#pragma once
// A run: case -> particles -> step loop -> writers, in an output directory.
#include <kmps/Case.hpp>

#include <string>

namespace kmps
{

struct RunOptions
{
    std::string case_path;
    std::string output_dir;
    std::string backend;
    bool overwrite = false;
    std::string program = "kmps"; // as invoked, for the closing message
};

// Refuses (with the reason) an output directory that holds an earlier run, unless overwrite; "" when usable.
std::string checkOutputDir( const std::string& dir, bool overwrite );

// Runs the case; returns the process exit code (0, or 3 after a blow-up).
int runCase( const Case& c, const RunOptions& options );

} // namespace kmps
