#pragma once
// The MPS solver behind a small virtual base, so that the backend is chosen at run time by name.
#include <kmps/io/Case.hpp>
#include <kmps/io/Checkpoint.hpp>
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
    // Fluid particles that left the domain in this step (ids), with tank.on_escape = "remove": the caller takes
    // them out (withoutParticles); until then they are still in the solver.
    std::vector<std::int64_t> escaped;
};

// Wall time per stage [s], summed over the steps taken while profiling was on (each stage fenced).
struct StageTimes
{
    static constexpr int count = 7;
    enum Stage
    {
        Neighbors,  // neighbor search: Verlet checks and list rebuilds
        Density,    // number density n* and n^{k+1}
        Assembly,   // PPE: free surface, numbering, matrix and source
        Solve,      // scaled CG
        Correction, // pressure gradient and the correction of u and x
        Prediction, // viscosity, gravity, collisions, CFL
        Reorder,    // particles renumbered by cell
    };
    double seconds[count] = {};
    long steps = 0;
    long cg_iterations = 0;
    double cg_iteration_seconds = 0.0; // inside the CG iterations alone
    double cg_setup_seconds = 0.0;     // setup inside the CG stage: AMG, deflation, the single-launch CG's slices
    double cg_bytes = 0.0;             // bytes the iterations must move, summed
    long cg_solves = 0;                // pressure solves (one a step)
    double cg_unknowns = 0.0;          // their unknowns, summed
    long velocity_list_builds = 0, pressure_list_builds = 0;
    long velocity_list_builds_without_skin = 0; // of velocity_list_builds: at re itself (the skin would not pay)
    static const char* name( int stage )
    {
        static const char* const names[count] = { "neighbor search", "number density", "PPE assembly", "CG",
                                                  "gradient + correction", "prediction", "reorder" };
        return names[stage];
    }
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
    // Everything the next step needs (see SolverState), and its way back in: a solver built for the same case
    // and given a state continues as the run it came from did, to the bit on the same backend and thread count.
    // restore() throws std::runtime_error if the state is not one of this case's. A state with no density (empty)
    // gets n^k from its positions (a perturbed state: kmps-stability).
    virtual SolverState state() const = 0;
    virtual void restore( const SolverState& s ) = 0;
    // Takes fluid particles out (ids, those a step reported as escaped) in place: every other particle keeps its
    // state and the solver its arrays, the neighbor lists rebuilt as a solver built from the remaining state
    // (withoutParticles) rebuilds them, so that both go on to the same bits.
    virtual void removeParticles( const std::vector<std::int64_t>& ids )
    {
        (void)ids;
        throw std::logic_error( "this solver takes escaped particles out itself" );
    }
    virtual std::vector<ProbeReading> probes() const = 0;

    // Benchmarking: with profiling on, every stage is fenced and timed into stageTimes().
    virtual void setProfiling( bool on ) = 0;
    virtual StageTimes stageTimes() const = 0;
    // Bytes the solver holds in its memory space (particles, lists, matrix, CG vectors).
    virtual std::size_t memoryBytes() const = 0;
    // STREAM triad a = b + s c on this backend with arrays of `n` doubles: the best bandwidth of `repeat` [B/s].
    virtual double streamTriad( long n, int repeat ) const = 0;
    // The single-launch CG's meeting of all threads (ScaledCG::meetingSeconds), `count` in a row: seconds per
    // meeting; 0 where that CG does not run (GPUs, one thread).
    virtual double meetingSeconds( int count ) const = 0;
};

// The backends compiled into this build, in order of preference ("cuda", "openmp", "serial").
std::vector<std::string> enabledBackends();

// Throws std::invalid_argument, saying how to enable it, for a backend not compiled in.
std::unique_ptr<SolverBase> createSolver( const std::string& backend, const Case& c, const HostParticles& initial );

// A solver that goes on from `solver`'s state without the particles `ids` (fluid particles that left the domain):
// the same state for every other particle, the neighbor lists rebuilt without them.
std::unique_ptr<SolverBase> withoutParticles( const std::string& backend, const Case& c, const SolverBase& solver,
                                              const std::vector<std::int64_t>& ids );

// The state without the particles `ids`, the others in their order.
SolverState withoutIds( const SolverState& all, const std::vector<std::int64_t>& ids );

// The particles of a state, as a solver is built from them.
HostParticles particlesOf( const SolverState& s );

} // namespace kmps
