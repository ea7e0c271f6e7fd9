#pragma once
// `kmps bench`: a case run through the solver's own step with every stage fenced and timed, no output files.
#include <kmps/io/Case.hpp>
#include <kmps/io/Checkpoint.hpp>

#include <string>

namespace kmps
{

struct BenchOptions
{
    std::string backend;
    int steps = 20;  // timed steps per repeat
    int warmup = 5;  // untimed steps before them
    int repeat = 3;  // each repeat starts again from the same state; figures are medians over repeats
    std::string json; // also write the figures here ("" : no)
};

// Prints the stage profile, throughput, CG bandwidth against a STREAM triad measured in the same run, and memory.
// Each repeat starts from the case's initial particles, or from `from` (a checkpoint's state: the part of a run
// that costs, e.g. after the impact). Returns the process exit code (0, or 3 after a blow-up).
int benchCase( const Case& c, const BenchOptions& options, const SolverState* from = nullptr );

} // namespace kmps
