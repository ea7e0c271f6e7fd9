#pragma once
// A case: everything a run needs, resolved from a TOML case file (SI units inside, whatever the file used).
#include <kmps/WeightKind.hpp>

#include <array>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace kmps
{

enum class SourceKind
{
    Standard, // (n* - n0) / (dt^2 n0)
    Improved, // Eq. 7 of Kakuda et al. (after Kondo & Koshizuka 2011)
    Mixed,    // not in the paper: -<div u*> / dt + gamma (n^k - n0) / (dt^2 n0) (Tanaka & Masunaga 2010)
};

// The pressure gradient of stage 4: Eq. 5 as the paper writes it, or with Khayyer & Gotoh's corrective matrix on
// its consistent part (Operators.hpp), not in the paper.
enum class GradientKind
{
    Standard,
    Corrected,
};

// The pressure solver: the paper's scaled CG, the CG preconditioned by block symmetric SOR (SsorCG.hpp), or
// hypre's BoomerAMG-preconditioned CG (where built with hypre).
enum class PressureSolver
{
    ScaledCG,
    SsorPcg,
    AmgPcg,
};

// How the scaled CG is carried out (the same iteration every way; see ScaledCG.hpp).
enum class CGKernels
{
    Auto,          // single-launch on CPU backends, three-kernel on GPUs
    SingleLaunch,  // the whole iteration loop in one kernel: one team, barriers between the phases
    ThreeKernel,   // three kernels and two reductions per iteration
    KokkosKernels, // Kokkos Kernels' spmv, dot, axpby, mult
};

using Vec3 = std::array<double, 3>;

struct Box
{
    Vec3 lo{ 0.0, 0.0, 0.0 };
    Vec3 hi{ 0.0, 0.0, 0.0 };
};

struct Probe
{
    std::string name;
    Vec3 position{ 0.0, 0.0, 0.0 };
};

struct Case
{
    std::string title;
    int dim = 2;

    // [particles]
    double l0 = 0.0; // initial particle spacing [m]

    // [fluid]
    double density = 0.0;   // rho0 [kg/m^3]
    double viscosity = 0.0; // kinematic viscosity nu [m^2/s]
    Vec3 gravity{ 0.0, 0.0, 0.0 };

    // [method]. `preset` sets the defaults of the keys below: "paper" is Kakuda et al. as written; "stabilised"
    // (not in the paper) is the paper's weight and Eq. 7 with pressure_radius = 2.5 and shifting = 0.03, chosen
    // from still water (README, Validation); "still_water" (not in the paper) is "stabilised" with the corrected
    // gradient, surface_threshold = 0.9, the repulsion over every neighbor, shifting_radius = 2, the three
    // hydrostatic options, the compatible source density, no surface density term, the fall out of the source and
    // the dry walls' hydrostatic pressure: a tank at rest stays at rest, 2D and 3D (README, Still water).
    // A key given in the case overrides its preset.
    std::string preset = "paper";
    GradientKind gradient = GradientKind::Standard;
    WeightKind weight = WeightKind::Logarithmic;
    SourceKind source = SourceKind::Improved;
    double velocity_radius = 4.0; // re / l0 for the viscosity Laplacian
    double pressure_radius = 2.0; // re_bar / l0 for density, PPE and gradient
    double beta = 0.5;            // Eq. 7
    double gamma = 0.05;          // Eq. 7
    double surface_threshold = 0.97;
    // Not in the paper (0 and false and true keep it; README, Still water). In l0: a wall particle with a
    // free-surface fluid particle closer than this is on the free surface too (p = 0), as the fluid beside it is;
    // by n* alone the wall particle at the waterline has a pressure unknown (its dummies fill its neighborhood).
    double wall_surface_distance = 0.0;
    // Not in the paper (0 keeps it). In l0: a fluid particle that n* puts on the free surface is kept inside the
    // water (a pressure unknown) where another fluid particle lies closer than this within 45 degrees of its
    // outward normal (a scan cone, after Marrone et al. 2010): it is covered. The second criterion of issue 8.
    double surface_cover = 0.0;
    // Whether Eq. 7's density term gamma (n* - n0) acts in the rows that have a free-surface neighbor, where n* is
    // short of n0 because the neighborhood is cut by the surface, not because the fluid expanded.
    bool surface_density_term = true;
    // Whether this step's fall under gravity, dt^2 g, is in x* and so in n* and the source (the paper: yes). With
    // method.laplacian = "hydrostatic" the rows hold the hydrostatic pressure themselves (Update.hpp, predict).
    bool gravity_in_source = true;
    // method.dry_wall_pressure = "hydrostatic" (not in the paper; needs the surface pressure and the hydrostatic
    // Laplacian): a wall particle above every fluid particle within re has no unknown, and the wall particles
    // without one enter the PPE's rows at the hydrostatic extrapolation of the surface fluid beside them.
    bool dry_wall_hydrostatic = false;
    // method.turbulence = "sps" (not in the paper; default "none"): the sub-particle-scale model's Smagorinsky eddy
    // viscosity (C_s l0)^2 |S| added to nu in the viscosity term, C_s = method.smagorinsky (Update.hpp, predict).
    bool turbulence_sps = false;
    double smagorinsky = 0.12;
    // The corrected gradient's repulsion over every neighbor within re (dummies and wall particles without a
    // pressure unknown too), not over the pressure carriers alone (Operators.hpp).
    bool repulsion_from_all = false;
    // Not in the paper (false keeps it; README, Still water): the hydrostatic gradient rho g in the two places where
    // a cut neighborhood makes a fluid at rest under gravity no solution of the step. method.laplacian =
    // "hydrostatic": Eq. 6 less its first-order term, (2d/(lambda n0)) (sum_j w_ij r_ij).grad p, with grad p taken
    // as rho g and moved into the source, so that the PPE's Laplacian of a hydrostatic field is zero in every row
    // (at the free surface and beside the dummies, whom the Laplacian leaves out, as well as in the bulk).
    // method.repulsion_reference = "hydrostatic" (corrected gradient): the repulsion's p_hat the local minimum of
    // p_j - rho g.(r_j - r_i), which a hydrostatic field does not have: the repulsion vanishes at rest.
    bool laplacian_hydrostatic = false;
    bool repulsion_hydrostatic = false;
    // Not in the paper (false keeps it): method.surface_pressure = "hydrostatic" gives a free-surface fluid particle,
    // whose centre lies half a spacing inside the water, the pressure of that half spacing, rho (l0/2) max(0, -g.n)
    // with n the outward normal from the weights of n (-sum_j w_ij r_ij, every neighbor), instead of the paper's
    // p = 0: the Dirichlet value of its PPE neighbors' rows, and its pressure in the gradient.
    bool surface_pressure_hydrostatic = false;
    // Not in the paper (false keeps it): method.source_density = "compatible" takes n*, n^k, n^{k-1} and n0 of the
    // source (Eq. 7, or the standard one) with the weight w~(r) = integral_r^re w(s)/s ds instead of w (Weight.hpp),
    // scaled so that a uniform compression of the lattice gives the same source: the source's response to the
    // particles' positions is then the transpose of the gradient that moves them. The free-surface test, the
    // Laplacian and the gradient keep Eq. 4's n and w.
    bool source_density_compatible = false;
    // method.source_reference (with the compatible density; not in the paper): "lattice" (the default), n~0 of the
    // lattice; "water" (the still-water preset's), n~0 taken each step from the interior water, n0 sum n~* / sum n*
    // (PressurePoisson.hpp).
    bool source_reference_water = false;
    bool clamp_negative_pressure = true;
    // method.compressibility [1/Pa] (not in the paper; default 0): MPS-Basic's alpha, alpha/dt^2 on the PPE's
    // diagonal.
    double compressibility = 0.0;
    // method.compressibility_walls (not in the paper; default true, MPS-Basic's; the still-water preset's false):
    // false puts alpha on the fluid's rows only, not on the wall particles' (PressurePoisson.hpp).
    bool compressibility_walls = true;
    bool collision = true;
    double collision_distance = 0.5; // in l0
    // In l0, against a wall or dummy particle (the case reader's default: collision_distance). In 3D a fluid
    // particle above the middle of a square of wall particles is l0/sqrt(2) from each: at 0.5 l0 it can fall
    // through the wall (see README).
    double wall_collision_distance = 0.5;
    double restitution = 0.2;
    // In l0 (not in the paper; 0: off): fluid centres are held at least this far inside the tank's wall planes
    // (Update.hpp, holdInsideTank), so that no fluid sinks through the wall lattice (see README).
    double wall_clearance = 0.0;
    // Particle shifting (Shifting.hpp), not in the paper: the fraction of a particle's offset from a uniform
    // arrangement removed per step (0: off), each shift at most shifting_max_shift l0.
    double shifting = 0.0;
    double shifting_max_shift = 0.1;
    // The radius rs of the shifting kernel, in l0 (0: the pressure radius, as before this key). Wendland's kernel
    // sampled on the square lattice moves the lattice's shear modes away from their sites at rs = 2.5 l0 (its lattice
    // stiffness has a negative eigenvalue, -0.098 K0 at the row shear) and back at 2.0 l0 (+0.052 K0); README, Still water.
    double shifting_radius = 0.0;
    // Free-surface particles: not shifted (false, as before this key) or shifted along the surface only (true,
    // method.shifting_surface = "tangential"; the normal from the weights of n).
    bool shifting_surface_tangential = false;
    int reorder_interval = 10; // steps between reorderings of the particles by cell
    double neighbor_skin = 0.25; // in l0: the neighbor lists reach this far beyond each radius and are rebuilt only
                                // when a particle has moved half of it (0: rebuilt at every use)

    // [solver]
    double cg_tolerance = 1.0e-8;
    int cg_max_iterations = 2000;
    int max_unconverged_steps = 10; // this many consecutive steps whose CG stopped at its cap: a failed run
    CGKernels cg_kernels = CGKernels::Auto;
    PressureSolver pressure_solver = PressureSolver::ScaledCG;
    double ssor_omega = 1.7; // ssor-pcg: the relaxation factor omega, 0 < omega < 2
    int ssor_blocks = 0;     // ssor-pcg: the number of blocks of rows, 0 for the backend's default
    double deflation = 0.0;  // scg: the side of the deflation's aggregates in spacings, 0 for none (the paper)

    // [time]
    double end_time = 0.0;
    double dt_max = 0.0;
    double dt_min = 0.0; // a step the CFL condition would make shorter is a blow-up; default dt_max / 1000
    double courant = 0.2;
    double diffusion_number = 0.2;
    int max_steps = 0; // 0: no limit

    // [tank]: inner box from the origin to `tank_size`, open at the top (the last axis).
    Vec3 tank_size{ 0.0, 0.0, 0.0 };
    int wall_layers = 1;
    int dummy_layers = 3;
    double domain_top = 0.0; // how far above the tank the neighbor grid reaches [m]
    // tank.on_escape: a fluid particle that leaves the domain (the tank, its walls and the headroom) with a finite
    // state is taken out of the run and reported ("remove", the default), or stops the run as a blow-up ("stop").
    bool remove_escaped = true;

    std::vector<Box> water; // blocks of fluid, filled on the lattice

    // [parallel]: runs on several MPI ranks (mpirun -np N kmps run ...; one rank ignores it).
    int rebalance_interval = 20;     // steps between moves of the block faces to share the weight (0: never)
    double rebalance_wall_weight = 0.1; // a wall or dummy particle's weight in the balance, a fluid one's being 1

    // [output]
    double output_interval = 0.0;
    // A checkpoint into checkpoints/ every this much simulated time (the two latest are kept; 0: none), besides
    // the one every run writes when it ends. Default: ten output intervals.
    double checkpoint_interval = 0.0;
    int progress_interval = 50;
    std::vector<Probe> probes;
    double front_gap = 2.0; // in l0: a fluid particle further than this ahead of the body is a splash
    double front_band = 0.0; // 3D: the front is taken within this distance of the mid-plane y = W/2 [m]; 0: all
    double column_width = 0.0; // a, for the dimensionless front Z = z/a and time T = t sqrt(2g/a); 0: none
    // The free surface in every frame (kmps/surface): the iso-surface c = level of the colour field on a grid of
    // this spacing (default l0/2 in 3D, l0/4 in 2D) with a kernel of this radius (default 2 l0).
    bool surface = true;
    double surface_spacing = 0.0; // [m]
    double surface_radius = 0.0;  // [m]
    double surface_level = 0.5;
};

// An input error: one message naming the key and what is wrong with it.
class CaseError : public std::runtime_error
{
  public:
    using std::runtime_error::runtime_error;
};

// Limits of what a case may ask for (each refused with its key and the figure).
constexpr std::size_t max_case_bytes = 1 << 20; // a case file is a few kilobytes of TOML
constexpr double max_radius = 10.0;             // influence radii, in l0 (3D: 4,189 neighbours a row at 10 l0)
constexpr double max_frames = 1.0e5;            // time.end / output.interval
constexpr double max_steps_estimate = 1.0e8;    // time.end / dt at its largest, unless time.max_steps bounds it

// Reads and validates a case file as a whole; `overrides` are "key=value" pairs (TOML values, dotted keys)
// applied before validation. Throws CaseError with every problem found, one per line; never exits, never
// allocates for the particles (they are counted from the geometry, see footprint()).
Case readCase( const std::string& path, const std::vector<std::string>& overrides = {} );
// The same from the file's text (`path` names it in the messages): what readCase does after reading the file, and
// what a restart does with its checkpoint's case.
Case readCaseText( const std::string& text, const std::string& path,
                   const std::vector<std::string>& overrides = {} );

// What a case will hold, counted from the geometry before anything is allocated. Doubles: a count may lie far
// beyond any integer type.
struct Footprint
{
    double particles = 0.0, fluid = 0.0, wall = 0.0, dummy = 0.0;
    std::vector<double> block_fluid; // lattice points of each water block (overlaps counted in each)
    double velocity_entries = 0.0;   // neighbour-list entries at t = 0, at most
    double pressure_entries = 0.0;
    double cells = 0.0;         // neighbour grid, at most
    double surface_nodes = 0.0; // surface grid, at most (the tank, the kernel radius and a spacing around it)
    double solver_bytes = 0.0;  // the solver's arrays in the run's memory space (estimate)
    double surface_bytes = 0.0; // the surface grid, in the same space
    double host_bytes = 0.0;    // on the host besides: the initial particles and a frame's snapshot
};
Footprint footprint( const Case& c );

// The counts that do not fit the solver's int indices, as (key, message) with the counts and the memory
// estimate; empty when all fit. readCase applies it.
std::vector<std::pair<std::string, std::string>> checkLimits( const Case& c, const Footprint& f );

// Memory the host can give now (/proc/meminfo MemAvailable, else physical memory); 0 when unknown.
double hostMemoryAvailable();

// "" when the estimate fits, else the message (key particles.spacing, the count and the estimate). On a device
// backend the solver's arrays are compared with `device_available` (0: unknown, not checked) and the host part
// with the host; otherwise everything with the host.
std::string checkMemory( const Case& c, bool device_backend, double host_available, double device_available = 0.0 );

// The fully resolved case as TOML, in SI units, to be written beside the output.
std::string resolvedCaseToml( const Case& c );

const char* sourceName( SourceKind kind );
const char* cgKernelsName( CGKernels kind );
const char* gradientName( GradientKind kind );

} // namespace kmps
