#pragma once
// Stage 3, the pressure Poisson equation. With A = -(1/rho0) <lap>  (Eq. 6 at the pressure radius), each
// pressure unknown i (fluid or wall, not on the free surface) has the row
//     (2d / (n0 lambda rho0)) sum_j w_ij (p_i - p_j) + (alpha / dt^2) p_i = S_i
// where S_i is the source below, alpha the optional compressibility, and the sum runs over the neighbors that
// carry a pressure (fluid and wall); a surface neighbor has p_j = 0. Surface particles (n* < beta_s n0) and dummy
// particles have p = 0 and no row. The matrix is symmetric positive definite. Options beside the paper
// (PressureParameters): wall particles beside the free surface have p = 0 too; rows with a free-surface
// neighbor can leave out the density term of Eq. 7; Eq. 6's first-order term for the hydrostatic gradient can
// go into the source (where the neighborhood is cut, Eq. 6 of a linear field is not zero); a free-surface
// fluid particle can carry the pressure of the half spacing of water above its centre, a known p_j in the rows;
// and the source can take its number densities with the weight whose slope is Eq. 5's kernel (compatible).
#include <kmps/HugePages.hpp>
#include <kmps/io/Case.hpp>
#include <kmps/Lattice.hpp>
#include <kmps/NeighborList.hpp>
#include <kmps/Particles.hpp>
#include <kmps/WeightedRow.hpp>

#include <KokkosSparse_CrsMatrix.hpp>

namespace kmps
{

// The standard source: (1/rho0) <lap p>_i = -(n*_i - n0) / (dt^2 n0), i.e. S_i = (n*_i - n0) / (dt^2 n0).
KOKKOS_INLINE_FUNCTION
double standardSource( const double n_star, const double n0, const double dt )
{
    return ( n_star - n0 ) / ( dt * dt * n0 );
}

// Eq. 7 (Kondo & Koshizuka 2011), as three terms blended with weights that sum to one:
//   S_i = [ (1-beta)(n* - 2 n^k + n^{k-1}) + (beta-gamma)(n* - n^k) + gamma (n* - n0) ] / (dt^2 n0).
// beta = gamma = 1 is the standard source exactly.
KOKKOS_INLINE_FUNCTION
double improvedSource( const double n_star, const double n_k, const double n_prev, const double n0,
                       const double beta, const double gamma, const double dt )
{
    const double numerator = ( 1.0 - beta ) * ( n_star - 2.0 * n_k + n_prev ) + ( beta - gamma ) * ( n_star - n_k ) +
                             gamma * ( n_star - n0 );
    return numerator / ( dt * dt * n0 );
}

// Tanaka & Masunaga's mixed source (J. Comput. Phys. 229, 2010; not in the paper): the velocity divergence of the
// predicted velocity and the density deviation of the current positions,
//   (1/rho0) <lap p>_i = <div u*>_i / dt - gamma (n^k_i - n0) / (dt^2 n0),  i.e.
//   S_i = -<div u*>_i / dt + gamma (n^k_i - n0) / (dt^2 n0).
// Eq. 7's density-change terms, (n* - n^k) / (dt^2 n0), are the continuity equation's -<div u*> / dt taken from the
// number density; here the divergence itself (Operators.hpp, divergence) takes their place. gamma = 0 and a uniform
// u* give S = 0; u* = 0 gives the density term alone. `density_dt`: the density term's dt (dt itself; with the
// compatible source density, dt with that density's scale folded in, as the other sources take it).
KOKKOS_INLINE_FUNCTION
double mixedSource( const double div_u_star, const double n_k, const double n0, const double gamma, const double dt,
                    const double density_dt )
{
    return -div_u_star / dt + gamma * ( n_k - n0 ) / ( density_dt * density_dt * n0 );
}

// One neighbor j (within re) of the row of unknown i, by the row formula above: w = coef w_ij goes on the
// diagonal when j carries a pressure (fluid or wall, not dummy), and -w into j's column unless p_j = 0 there
// (column < 0: a free-surface neighbor). The one place both assemblies (single rank, mpi/) take a term from.
template <class Emit>
KOKKOS_INLINE_FUNCTION void pressureRowTerm( const int type_j, const int column, const double coef, const double w_ij,
                                             double& diag, Emit&& emit )
{
    if ( type_j == Dummy )
        return;
    const double w = coef * w_ij;
    diag += w;
    if ( column >= 0 )
        emit( column, -w );
}

// The row's diagonal: the Laplacian's `diag` plus the compressibility alpha / dt^2 (`shift`), which
// method.compressibility_walls = false leaves off the wall particles' rows. The one place both assemblies take it.
KOKKOS_INLINE_FUNCTION double rowDiagonal( const double diag, const double shift, const bool shift_walls,
                                           const int type_i )
{
    return shift_walls || type_i == Fluid ? diag + shift : diag;
}

// A row whose particle has no pressure-carrying neighbor within re (a fluid particle that went through a wall
// into the dummy layers, where only dummies surround it) has no Laplacian: its row would be zero and the matrix
// singular. It becomes p_i = 0, as at the free surface: the diagonal `coef n0` (any positive value) and a zero
// source. (Without the rule the scaled CG breaks down at its first iteration: the 3D dam break did so at t =
// 0.45 s.) Returns whether the row is such a row.
KOKKOS_INLINE_FUNCTION
bool isolatedRow( const double diag, const double coef, const double n0, double& diagonal, double& source )
{
    if ( diag > 0.0 )
        return false;
    diagonal = coef * n0;
    source = 0.0;
    return true;
}

// f(j, w_ij) for each neighbor j within re of particle i's list row, in the list's order: from the weights
// numberDensity kept (`stored`, -1 at re and beyond) or computed here.
template <class Weights, class Offsets, class Neighbors, class Positions, class F>
KOKKOS_INLINE_FUNCTION void forEachRowWeight( const bool stored, const Weights& weights, const WeightKind kind,
                                              const double re, const int dim, const Offsets& offsets,
                                              const Neighbors& neighbors, const Positions& x, const int i, F&& f )
{
    if ( stored )
    {
        for ( int k = offsets( i ); k < offsets( i + 1 ); ++k )
            if ( weights( k ) >= 0.0 )
                f( neighbors( k ), weights( k ) );
    }
    else
        forEachWeightedNeighbor( kind, re, dim, offsets, neighbors, x, i,
                                 [&]( const int j, const double*, const double r2, const double w ) {
                                     if ( r2 < re * re )
                                         f( j, w );
                                 } );
}

// The free surface's normal from the weights: d = sum_j w_ij (r_j - r_i) over every neighbor within re (the
// outward normal is -d / |d|), and m, the same sum over the wall and dummy neighbors alone.
template <class Weights, class Offsets, class Neighbors, class Positions, class Types>
KOKKOS_INLINE_FUNCTION void weightedOffsetSums( const bool stored, const Weights& weights, const WeightKind kind,
                                                const double re, const int dim, const Offsets& offsets,
                                                const Neighbors& neighbors, const Positions& x, const Types& type,
                                                const int i, double* d, double* m )
{
    for ( int a = 0; a < 3; ++a )
        d[a] = m[a] = 0.0;
    forEachRowWeight( stored, weights, kind, re, dim, offsets, neighbors, x, i, [&]( const int j, const double w ) {
        const bool solid = type( j ) != Fluid;
        for ( int a = 0; a < 3; ++a )
        {
            const double r = w * ( x( j, a ) - x( i, a ) );
            d[a] += r;
            m[a] += solid ? r : 0.0;
        }
    } );
}

struct PressureParameters
{
    SourceKind source;
    double beta, gamma;
    double surface_threshold; // beta_s
    double density;           // rho0
    double compressibility;   // alpha [1/Pa]
    // Not in the paper (Case.hpp): a wall particle with a free-surface fluid particle closer than this [m] is on
    // the free surface (0: none is); whether Eq. 7's gamma term acts in rows that have a free-surface neighbor.
    double wall_surface_distance = 0.0;
    bool surface_density_term = true;
    // method.surface_cover (not in the paper) [m]: a fluid particle with n* < beta_s n0 is still inside the water
    // (an unknown) where another fluid particle within this distance lies within 45 degrees of its outward normal
    // -sum_j w_ij r_ij (over every neighbor within re); 0: n* alone decides, as the paper has it.
    double surface_cover = 0.0;
    // method.laplacian = "hydrostatic" (Case.hpp): rho g [Pa/m], whose first-order term a cut neighborhood leaves
    // in Eq. 6 goes into the source; zero: Eq. 6 as it is.
    double hydrostatic_gradient[3] = { 0.0, 0.0, 0.0 };
    // method.surface_pressure = "hydrostatic": rho g l0 / 2 [Pa]; a free-surface fluid particle then has
    // p = max(0, -head.n), n its outward normal from the weights; zero: p = 0 there, as the paper has it.
    double surface_head[3] = { 0.0, 0.0, 0.0 };
    // method.dry_wall_pressure = "hydrostatic" (with the surface pressure and the hydrostatic Laplacian): a wall
    // particle above every fluid particle within re has no unknown (whatever n* says), and a wall particle without
    // an unknown (above the water) enters the rows with the hydrostatic extrapolation of the free-surface fluid
    // within re of it, sum_k w_jk (p_k + rho g.(r_j - r_k)) / sum_k w_jk (negative above the water), where the
    // paper's p = 0 is no value of the hydrostatic field; "zero": p = 0 there.
    bool dry_wall_hydrostatic = false;
    // method.source_density = "compatible": n~0 and the scale of the source of n~ (Lattice.hpp); n~*, n~^k and
    // n~^{k-1} come in place of n*, n^k and n^{k-1} (assemble's source_star; n* still marks the free surface).
    // source_n0 = 0: the paper's source of n.
    double source_n0 = 0.0;
    double source_scale = 1.0;
    // method.source_reference = "water" (with the compatible source density; not in the paper): the reference of
    // the source's density term, n~0, taken from the water itself each step as n0 sum n~*_i / sum n*_i over the
    // fluid rows with no free-surface neighbor within re: the n~ that a packing of these particles has where
    // Eq. 4's n is n0. On the lattice it is the lattice's n~0; a disordered packing, whose n~ exceeds n~0 at the
    // same n (w~ is the more singular weight), then keeps its volume instead of spreading until n~ = n~0.
    bool source_reference_water = false;
    // method.compressibility_walls = false (not in the paper): alpha on the fluid's rows only. A wall particle's
    // number density changes only as fluid comes closer, so the compression alpha p / gamma that the diagonal
    // term asks of every row at rest cannot be the wall's own; true: alpha on every row (MPS-Basic's).
    bool compressibility_walls = true;
};

template <class ExecutionSpace, class MemorySpace>
struct PressureSystem
{
    using device = Kokkos::Device<ExecutionSpace, typename MemorySpace::memory_space>;
    using matrix = KokkosSparse::CrsMatrix<double, int, device, void, int>;
    matrix A;                                   // unknowns x unknowns
    Kokkos::View<double*, MemorySpace> b;       // one entry per unknown
    Kokkos::View<int*, MemorySpace> row_of;     // particle -> its row, -1 where p = 0 (surface or dummy)
    Kokkos::View<int*, MemorySpace> particle_of; // row -> particle
    // Per particle, the pressure of a free-surface fluid particle (surface_head) and, with dry_wall_hydrostatic,
    // the value the rows take for a wall particle without an unknown; empty where it is zero.
    Kokkos::View<double*, MemorySpace> surface_p;
    int unknowns = 0;
    double source_n0 = 0.0; // the source's reference density this step (n0, the lattice's n~0, or the water's)
};

// Assembles the PPE at the predicted positions x* with their neighbor list (pressure radius, possibly with a
// skin). Only the pressure unknowns get a row (compact numbering, in particle order); each row holds the diagonal
// first, then the unknown neighbors within re in the neighbor list's order, so that its structure is the neighbor
// list's less the particles whose pressure is zero. The arrays keep their capacity from step to step.
template <class ExecutionSpace, class MemorySpace>
class PressureAssembly
{
  public:
    using system_type = PressureSystem<ExecutionSpace, MemorySpace>;
    using int_view = Kokkos::View<int*, MemorySpace>;
    using double_view = Kokkos::View<double*, MemorySpace>;

    // Rows are considered for the list's rows (fluid and wall); every other particle has p = 0. `weights`, where
    // given, are the list's w_ij at x as numberDensity() keeps them (-1 at re and beyond); else they are computed.
    // `div_u_star`: <div u*> of every particle of a row (the mixed source's; empty for the others).
    const system_type& assemble( const ExecutionSpace& space, const Operator& op, const PressureParameters& par,
                                 const double dt, const Kokkos::View<double* [3], MemorySpace>& x,
                                 const int_view& type, const NeighborList<MemorySpace>& list,
                                 const double_view& n_star, const double_view& n_k, const double_view& n_prev,
                                 const int n, const double_view& weights = {}, const double_view& source_star = {},
                                 const double_view& div_u_star = {} )
    {
        ScopedRegion region( "kmps::ppe::assemble" );
        const int rows = list.rows;
        grow( n, rows );
        const auto offsets = list.offsets;
        const auto neighbors = list.neighbors;
        const auto row_of = _row_of;
        const auto particle_of = _particle_of;
        const auto row_map = _row_map;

        // Free surface (n* < beta_s n0; with wall_surface_distance also the wall particles that close to a
        // free-surface fluid particle) and the compact numbering of the unknowns.
        const double n0 = op.n0;
        const double threshold = par.surface_threshold * n0;
        const double wall_surface2 = par.wall_surface_distance * par.wall_surface_distance;
        int unknowns = 0;
        // (the direction of gravity, rho g / |rho g|: the dry walls' test of height)
        const double g_norm = math::sqrt( par.hydrostatic_gradient[0] * par.hydrostatic_gradient[0] +
                                          par.hydrostatic_gradient[1] * par.hydrostatic_gradient[1] +
                                          par.hydrostatic_gradient[2] * par.hydrostatic_gradient[2] );
        const bool dry_above = par.dry_wall_hydrostatic && g_norm > 0.0;
        const double down[3] = { dry_above ? par.hydrostatic_gradient[0] / g_norm : 0.0,
                               dry_above ? par.hydrostatic_gradient[1] / g_norm : 0.0,
                               dry_above ? par.hydrostatic_gradient[2] / g_norm : 0.0 };
        const double re_wet = op.re, re2_wet = op.re * op.re;
        const double cover2 = par.surface_cover * par.surface_cover;
        const bool stored_weights = weights.extent( 0 ) > 0;
        const WeightKind weight_kind = op.weight;
        const int dims = op.dim;
        // The second criterion (surface_cover; a kernel of its own, so that the scan stays as lean without it): a
        // fluid particle that n* puts on the surface is covered where a fluid neighbor closer than surface_cover
        // lies in the cone of 45 degrees about its outward normal.
        const bool by_cover = cover2 > 0.0;
        if ( by_cover && _covered.extent( 0 ) < static_cast<std::size_t>( rows ) )
            _covered = int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::covered" ), rows );
        const auto covered = _covered;
        if ( by_cover )
            Kokkos::parallel_for(
                "kmps::ppe::surface_cover", Kokkos::RangePolicy<ExecutionSpace>( space, 0, rows ),
                KOKKOS_LAMBDA( const int i ) {
                    bool cover = false;
                    if ( type( i ) == Fluid && n_star( i ) < threshold )
                    {
                        double d[3], m[3];
                        weightedOffsetSums( stored_weights, weights, weight_kind, re_wet, dims, offsets, neighbors, x,
                                            type, i, d, m );
                        const double d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                        for ( int k = offsets( i ); k < offsets( i + 1 ) && !cover && d2 > 0.0; ++k )
                        {
                            const int j = neighbors( k );
                            if ( type( j ) != Fluid || j == i )
                                continue;
                            double r2 = 0.0, out = 0.0;
                            for ( int a = 0; a < 3; ++a )
                            {
                                const double r = x( j, a ) - x( i, a );
                                r2 += r * r;
                                out -= r * d[a];
                            }
                            // within the cone: r.n >= cos 45 |r|, n = -d / |d|
                            cover = r2 < cover2 && out > 0.0 && out * out >= 0.5 * r2 * d2;
                        }
                    }
                    covered( i ) = cover ? 1 : 0;
                } );
        Kokkos::parallel_scan(
            "kmps::ppe::free_surface", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
            KOKKOS_LAMBDA( const int i, int& sum, const bool final ) {
                bool unknown = i < rows && type( i ) != Dummy && n_star( i ) >= threshold;
                unknown = unknown || ( by_cover && i < rows && covered( i ) != 0 );
                if ( unknown && type( i ) == Wall && wall_surface2 > 0.0 )
                    for ( int k = offsets( i ); k < offsets( i + 1 ) && unknown; ++k )
                    {
                        const int j = neighbors( k );
                        if ( type( j ) != Fluid || n_star( j ) >= threshold )
                            continue;
                        double r2 = 0.0;
                        for ( int a = 0; a < 3; ++a )
                            r2 += ( x( j, a ) - x( i, a ) ) * ( x( j, a ) - x( i, a ) );
                        unknown = r2 >= wall_surface2;
                    }
                // With dry_wall_hydrostatic a wall particle above every fluid particle within re (against gravity,
                // less 0.1 re) is above the water: no unknown, whatever n* says (the tank's vertical edges, where
                // the dummies fill n* up to two spacings above the water).
                if ( dry_above && unknown && type( i ) == Wall )
                {
                    bool wet = false;
                    const double height_i = -( down[0] * x( i, 0 ) + down[1] * x( i, 1 ) + down[2] * x( i, 2 ) );
                    for ( int k = offsets( i ); k < offsets( i + 1 ) && !wet; ++k )
                    {
                        const int j = neighbors( k );
                        double r2 = 0.0;
                        for ( int a = 0; a < 3; ++a )
                            r2 += ( x( j, a ) - x( i, a ) ) * ( x( j, a ) - x( i, a ) );
                        const double height_j = -( down[0] * x( j, 0 ) + down[1] * x( j, 1 ) + down[2] * x( j, 2 ) );
                        wet = type( j ) == Fluid && r2 < re2_wet && height_j >= height_i - 0.1 * re_wet;
                    }
                    unknown = wet;
                }
                if ( final )
                {
                    row_of( i ) = unknown ? sum : -1;
                    if ( unknown )
                        particle_of( sum ) = i;
                }
                sum += unknown ? 1 : 0;
            },
            unknowns );
        _system.unknowns = unknowns;

        // The free-surface fluid particles' pressure, where it is not zero (surface_head).
        const double head[3] = { par.surface_head[0], par.surface_head[1], par.surface_head[2] };
        const bool surface_pressure = head[0] != 0.0 || head[1] != 0.0 || head[2] != 0.0;
        if ( surface_pressure && _surface_p.extent( 0 ) < static_cast<std::size_t>( n ) )
            _surface_p = double_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::surface_p" ), n );
        _system.surface_p = double_view();
        if ( surface_pressure )
            _system.surface_p = Kokkos::subview( _surface_p, Kokkos::make_pair( 0, n ) );
        const auto surface_p = _system.surface_p;
        if ( surface_pressure )
        {
            const double radius = op.re;
            Kokkos::parallel_for(
                "kmps::ppe::surface_pressure", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
                KOKKOS_LAMBDA( const int i ) {
                    double value = 0.0;
                    if ( i < rows && type( i ) == Fluid && row_of( i ) < 0 )
                    {
                        double d[3], m[3];
                        weightedOffsetSums( stored_weights, weights, weight_kind, radius, dims, offsets, neighbors, x,
                                            type, i, d, m );
                        // Beside a side wall of the tank (m along one of the horizontal axes, the tank's last axis
                        // being the vertical) the water meets the wall at a right angle: the normal has no
                        // component into it. (The wall above the water leans the normal of the weights away from
                        // the wall: 22 degrees at the contact line of a lattice, 2D, 2.5 l0.) A floor alone leaves
                        // m roundoff across the vertical; a side wall, one of m's own size.
                        const double m2 = m[0] * m[0] + m[1] * m[1] + m[2] * m[2];
                        for ( int a = 0; a < dims - 1; ++a )
                            if ( m[a] * m[a] > 1.0e-12 * m2 )
                                d[a] = 0.0;
                        const double norm = math::sqrt( d[0] * d[0] + d[1] * d[1] + d[2] * d[2] );
                        // The outward normal is -d / |d|: p = max(0, -head.n) = max(0, head.d / |d|).
                        const double along = norm > 0.0 ? ( head[0] * d[0] + head[1] * d[1] + head[2] * d[2] ) / norm : 0.0;
                        value = along > 0.0 ? along : 0.0;
                    }
                    surface_p( i ) = value;
                } );
            // With dry_wall_hydrostatic, the wall particles without an unknown (above the water) take the
            // hydrostatic extrapolation of the free-surface fluid within re (zero where none is): the value the
            // rows see for them. (A pass of its own: it reads the fluid's values above.)
            if ( par.dry_wall_hydrostatic )
            {
                const double rho_g[3] = { par.hydrostatic_gradient[0], par.hydrostatic_gradient[1],
                                          par.hydrostatic_gradient[2] };
                Kokkos::parallel_for(
                    "kmps::ppe::dry_wall_pressure", Kokkos::RangePolicy<ExecutionSpace>( space, 0, rows ),
                    KOKKOS_LAMBDA( const int j ) {
                        if ( type( j ) != Wall || row_of( j ) >= 0 )
                            return;
                        double sw = 0.0, sp = 0.0;
                        forEachRowWeight( stored_weights, weights, weight_kind, radius, dims, offsets, neighbors, x, j,
                                          [&]( const int k, const double w_jk ) {
                                              if ( type( k ) == Fluid && row_of( k ) < 0 )
                                              {
                                                  double e = surface_p( k );
                                                  for ( int a = 0; a < 3; ++a )
                                                      e += rho_g[a] * ( x( j, a ) - x( k, a ) );
                                                  sw += w_jk;
                                                  sp += w_jk * e;
                                              }
                                          } );
                        surface_p( j ) = sw > 0.0 ? sp / sw : 0.0;
                    } );
            }
        }

        // One pass over the neighbor rows fills each matrix row into a slot of its own that the neighbor list's
        // offsets bound (row r of particle i has at most 1 + the length of list row i entries, and starts at
        // offsets(i) + r: the slots of successive rows never overlap); a scan of the row lengths and a pack then
        // make the CSR. (A count pass first walked every row twice.)
        const std::size_t scratch = list.neighbors.extent( 0 ) + rows;
        if ( _scratch_entries.extent( 0 ) < scratch )
        {
            _scratch_entries =
                int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::scratch_entries" ), scratch );
            _scratch_values = double_view(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::scratch_values" ), scratch );
            adviseHugePages( _scratch_entries );
            adviseHugePages( _scratch_values );
        }
        const auto scratch_entries = _scratch_entries;
        const auto scratch_values = _scratch_values;
        const auto length = _row_length;
        const auto b = _b;

        const WeightKind kind = op.weight;
        const double re = op.re;
        const double re2 = re * re;
        const int dim = op.dim;
        const double coef = 2.0 * op.dim / ( op.n0 * op.lambda * par.density );
        const double diag_shift = par.compressibility / ( dt * dt );
        const bool shift_walls = par.compressibility_walls;
        const SourceKind source = par.source;
        const double beta = par.beta, gamma = par.gamma;
        const bool surface_density_term = par.surface_density_term;
        const bool compatible = par.source_n0 > 0.0;
        const double source_n0 =
            compatible && par.source_reference_water
                ? waterReference( space, op, x, type, list, n_star, source_star, weights, unknowns, par.source_n0 )
            : compatible ? par.source_n0
                         : n0;
        _system.source_n0 = source_n0;
        // The compatible source's scale folded into its dt^2 (the paper's: dt itself, the same bits).
        const double source_dt = compatible ? dt / math::sqrt( par.source_scale ) : dt;
        const auto n_source = compatible ? source_star : n_star;
        const bool stored = weights.extent( 0 ) > 0;
        const double rho_g[3] = { par.hydrostatic_gradient[0], par.hydrostatic_gradient[1],
                                  par.hydrostatic_gradient[2] };
        const bool hydrostatic = rho_g[0] != 0.0 || rho_g[1] != 0.0 || rho_g[2] != 0.0;
        Kokkos::parallel_for(
            "kmps::ppe::assemble", Kokkos::RangePolicy<ExecutionSpace>( space, 0, unknowns ),
            KOKKOS_LAMBDA( const int r ) {
                const int i = particle_of( r );
                const int diag_slot = offsets( i ) + r;
                int e = diag_slot + 1;
                double diag = 0.0;
                bool surface_neighbor = false; // a fluid or wall neighbor within re with p = 0
                // One term of the row: a neighbor within re that carries a pressure.
                auto term = [&]( const int j, const double w_ij ) {
                    if ( !surface_density_term )
                        surface_neighbor = surface_neighbor || ( type( j ) != Dummy && row_of( j ) < 0 );
                    pressureRowTerm( type( j ), row_of( j ), coef, w_ij, diag, [&]( const int column, const double v ) {
                        scratch_entries( e ) = column;
                        scratch_values( e ) = v;
                        ++e;
                    } );
                };
                if ( stored )
                    for ( int k = offsets( i ); k < offsets( i + 1 ); ++k )
                    {
                        const double w_ij = weights( k );
                        if ( w_ij >= 0.0 )
                            term( neighbors( k ), w_ij );
                    }
                else
                    forEachWeightedNeighbor( kind, re, dim, offsets, neighbors, x, i,
                                             [&]( const int j, const double*, const double r2, const double w_ij ) {
                                                 if ( r2 < re2 )
                                                     term( j, w_ij );
                                             } );
                double diagonal = rowDiagonal( diag, diag_shift, shift_walls, type( i ) );
                const double gamma_i = surface_density_term || !surface_neighbor ? gamma : 0.0;
                double rhs = source == SourceKind::Standard
                                 ? standardSource( n_source( i ), source_n0, source_dt )
                             : source == SourceKind::Improved
                                 ? improvedSource( n_source( i ), n_k( i ), n_prev( i ), source_n0, beta, gamma_i,
                                                   source_dt )
                                 : mixedSource( div_u_star( i ), n_k( i ), source_n0, gamma_i, dt, source_dt );
                isolatedRow( diag, coef, n0, diagonal, rhs );
                scratch_entries( diag_slot ) = r;
                scratch_values( diag_slot ) = diagonal;
                length( r ) = e - diag_slot;
                b( r ) = rhs;
            } );
        // The options' terms of the source, in a pass of their own (the paper's rows above stay as fast as they
        // were): the row is -(1/rho) Eq. 6 = S; with its first-order term (2d/(lambda n0)) (sum_j w_ij r_ij).rho g
        // taken out, coef sum_j w_ij (p_i - p_j) + coef spread = S, which a hydrostatic p solves exactly; the
        // free-surface neighbors' known p_j go to the right, and with dry_wall_hydrostatic those of the wall
        // particles above the water. (A row without carriers, p = 0, gets nothing.)
        const bool dry_walls = surface_pressure && par.dry_wall_hydrostatic;
        if ( hydrostatic || surface_pressure )
            Kokkos::parallel_for(
                "kmps::ppe::assemble_options", Kokkos::RangePolicy<ExecutionSpace>( space, 0, unknowns ),
                KOKKOS_LAMBDA( const int r ) {
                    const int i = particle_of( r );
                    double spread = 0.0, known = 0.0;
                    forEachRowWeight( stored, weights, kind, re, dim, offsets, neighbors, x, i,
                                      [&]( const int j, const double w_ij ) {
                                          if ( hydrostatic && type( j ) != Dummy )
                                              for ( int a = 0; a < 3; ++a )
                                                  spread += w_ij * ( x( j, a ) - x( i, a ) ) * rho_g[a];
                                          if ( surface_pressure && row_of( j ) < 0 &&
                                               ( type( j ) == Fluid || ( dry_walls && type( j ) == Wall ) ) )
                                              known += coef * w_ij * surface_p( j );
                                      } );
                    double rhs = b( r );
                    rhs -= coef * spread;
                    rhs += known;
                    b( r ) = rhs;
                } );
        int nnz = 0;
        Kokkos::parallel_scan(
            "kmps::ppe::row_map", Kokkos::RangePolicy<ExecutionSpace>( space, 0, unknowns + 1 ),
            KOKKOS_LAMBDA( const int r, int& sum, const bool final ) {
                const int count = r < unknowns ? length( r ) : 0;
                if ( final )
                    row_map( r ) = sum;
                sum += count;
            },
            nnz );
        if ( static_cast<int>( _entries.extent( 0 ) ) < nnz )
        {
            const int capacity = nnz + nnz / 4;
            _entries = int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::entries" ), capacity );
            _values = double_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::values" ), capacity );
            adviseHugePages( _entries );
            adviseHugePages( _values );
        }
        const auto entries = _entries;
        const auto values = _values;
        Kokkos::parallel_for(
            "kmps::ppe::pack", Kokkos::RangePolicy<ExecutionSpace>( space, 0, unknowns ), KOKKOS_LAMBDA( const int r ) {
                const int from = offsets( particle_of( r ) ) + r, to = row_map( r );
                for ( int k = 0; k < row_map( r + 1 ) - to; ++k )
                {
                    entries( to + k ) = scratch_entries( from + k );
                    values( to + k ) = scratch_values( from + k );
                }
            } );
        const auto range = Kokkos::make_pair( 0, nnz );
        _system.A = typename system_type::matrix( "kmps::ppe::matrix", unknowns, unknowns, nnz,
                                                  Kokkos::subview( _values, range ), Kokkos::subview( row_map, Kokkos::make_pair( 0, unknowns + 1 ) ),
                                                  Kokkos::subview( _entries, range ) );
        _system.b = Kokkos::subview( _b, Kokkos::make_pair( 0, unknowns ) );
        _system.row_of = _row_of;
        _system.particle_of = _particle_of;
        return _system;
    }

    const system_type& system() const { return _system; }

    // PressureParameters::source_reference_water: n0 sum n~*_i / sum n*_i over the fluid rows (numbered by the
    // free-surface pass) whose neighbors within re all carry a pressure or are dummies; the lattice's n~0 where
    // there is none.
    template <class Operator>
    double waterReference( const ExecutionSpace& space, const Operator& op,
                           const Kokkos::View<double* [3], MemorySpace>& x, const int_view& type,
                           const NeighborList<MemorySpace>& list, const double_view& n_star,
                           const double_view& source_star, const double_view& weights, const int unknowns,
                           const double lattice_n0 ) const
    {
        const auto row_of = _row_of;
        const auto particle_of = _particle_of;
        const auto offsets = list.offsets;
        const auto neighbors = list.neighbors;
        const bool stored = weights.extent( 0 ) > 0;
        const WeightKind kind = op.weight;
        const double re = op.re;
        const int dim = op.dim;
        // (a complex sum: the real part n~*, the imaginary part n*)
        Kokkos::complex<double> sums( 0.0, 0.0 );
        Kokkos::parallel_reduce(
            "kmps::ppe::water_reference", Kokkos::RangePolicy<ExecutionSpace>( space, 0, unknowns ),
            KOKKOS_LAMBDA( const int r, Kokkos::complex<double>& sum ) {
                const int i = particle_of( r );
                if ( type( i ) != Fluid )
                    return;
                bool interior = true;
                forEachRowWeight( stored, weights, kind, re, dim, offsets, neighbors, x, i,
                                  [&]( const int j, const double ) {
                                      interior = interior && ( type( j ) == Dummy || row_of( j ) >= 0 );
                                  } );
                if ( interior )
                    sum += Kokkos::complex<double>( source_star( i ), n_star( i ) );
            },
            sums );
        // (no interior fluid row: the lattice's)
        return sums.imag() > 0.0 ? op.n0 * sums.real() / sums.imag() : lattice_n0;
    }
    std::size_t bytes() const
    {
        return sizeof( int ) * ( _row_of.span() + _particle_of.span() + _row_map.span() + _row_length.span() +
                                 _entries.span() + _scratch_entries.span() + _covered.span() ) +
               sizeof( double ) * ( _values.span() + _scratch_values.span() + _b.span() + _surface_p.span() );
    }

  private:
    void grow( const int n, const int rows )
    {
        if ( static_cast<int>( _row_of.extent( 0 ) ) < n )
            _row_of = int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::row_of" ), n );
        if ( static_cast<int>( _particle_of.extent( 0 ) ) < rows )
        {
            _particle_of = int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::particle_of" ), rows );
            _row_map = int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::row_map" ), rows + 1 );
            _row_length = int_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::row_length" ), rows );
            _b = double_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::source" ), rows );
        }
    }

    system_type _system;
    int_view _row_of, _particle_of, _row_map, _row_length, _entries, _scratch_entries;
    int_view _covered; // the surface_cover criterion's flag per list row (only where it runs)
    double_view _values, _scratch_values, _b, _surface_p;
};

} // namespace kmps
