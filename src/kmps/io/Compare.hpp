#pragma once
// Cross-run comparison: particles matched by id, differences of position, velocity and pressure.
#include <cstdio>
#include <string>

namespace kmps
{

struct FieldDifference
{
    double max = 0.0;   // largest |a - b| over particles
    double l2 = 0.0;    // sqrt(mean |a - b|^2)
    double scale = 0.0; // largest |a| (for the relative figures)
    double relative() const { return scale > 0.0 ? max / scale : max; }
};

struct Comparison
{
    std::string frame_a, frame_b;
    double time_a = 0.0, time_b = 0.0;
    long particles = 0;
    FieldDifference position, velocity, pressure;
    double relative_max() const;
};

// RUN_A / RUN_B: run directories (their last frames are compared) or frame files.
Comparison compareRuns( const std::string& a, const std::string& b );
void printComparison( const Comparison& d, std::FILE* out );

} // namespace kmps
