#pragma once
// The MPS solver behind a small virtual base, so that the backend is chosen at run time by name.
#include <kmps/Case.hpp>
#include <kmps/Diagnostics.hpp>
#include <kmps/Particles.hpp>
#include <kmps/ScaledCG.hpp>

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace kmps
{

struct StepInfo
{
    long step = 0;      // steps completed
    double time = 0.0;  // [s] after the step
    double dt = 0.0;    // [s] of the step
    double u_max = 0.0; // largest fluid speed after the step [m/s]
    int unknowns = 0;   // pressure unknowns of the PPE
    SolveInfo cg;
};

// The run cannot go on: non-finite or runaway values. Nothing of the failed step is written.
class BlowUp : public std::runtime_error
{
  public:
    using std::runtime_error::runtime_error;
};

class SolverBase
{
  public:
    virtual ~SolverBase() = default;
    // One time step: the five stages of MPS.
    virtual StepInfo step() = 0;
    virtual double time() const = 0;
    virtual int numParticles() const = 0;
    // The particle state on the host, ordered by id.
    virtual HostParticles snapshot() const = 0;
    virtual Front front() const = 0;
    virtual std::vector<ProbeReading> probes() const = 0;
};

// The backends compiled into this build, in order of preference ("cuda", "openmp", "serial").
std::vector<std::string> enabledBackends();

// Throws std::invalid_argument, saying how to enable it, for a backend not compiled in.
std::unique_ptr<SolverBase> createSolver( const std::string& backend, const Case& c, const HostParticles& initial );

} // namespace kmps
