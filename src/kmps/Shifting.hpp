#pragma once
// Stage 5c (an option beside the paper): particle shifting. Each interior fluid particle is moved down the
// gradient of the particle concentration C_i = sum_j W(|r_j - r_i|), towards a uniform arrangement:
//     dr_i = -(A / K0) grad C_i,   |dr_i| <= max_shift,
// where W is a Wendland C2 kernel of radius rs and K0 = (1/d) sum_j tr Hess W on the initial lattice, so that a
// particle displaced by e from its lattice site, its neighbours in place, is moved back by A e: A is the fraction
// of its offset removed per step. Free-surface particles (n < beta_s n0 at the pressure radius, the PPE's
// criterion, at the current positions) are not moved, or (`surface_tangential`) moved along the surface only: the
// shift less its component along the normal sum_j w_ij (r_j - r_i) of n's weights (not along grad C itself, which
// would leave nothing). Every neighbour counts (fluid, wall and dummy): the wall layers continue the lattice.
// The radius: Wendland's kernel sampled on the square (cubic) lattice has a lattice stiffness with a negative
// eigenvalue at rs = 2.5 l0 (the row or column shear, -0.098 K0 in 2D, -0.238 K0 in 3D: the shift moves such a mode
// away from the sites, A times that per step) and none at 2.0 l0 (+0.052 K0, +0.068 K0); README, Still water.
#include <kmps/Lattice.hpp>
#include <kmps/NeighborList.hpp>
#include <kmps/Particles.hpp>
#include <kmps/WeightedRow.hpp>

#include <cmath>

namespace kmps
{

// Wendland C2 of radius rs (unnormalized): W(s) = (1 - s)^4 (1 + 4 s), s = r / rs. Its gradient with respect to r_i
// is  grad_i W = 20 (1 - s)^3 / rs^2 (r_j - r_i).
KOKKOS_INLINE_FUNCTION
double shiftingGradientFactor( const double r2, const double rs )
{
    if ( r2 >= rs * rs )
        return 0.0;
    const double t = 1.0 - math::sqrt( r2 ) / rs;
    return 20.0 * t * t * t / ( rs * rs );
}

// K0 on the lattice of spacing l0 (square in 2D, cubic in 3D): (1/d) sum_j [W''(r) + (d - 1) W'(r) / r].
inline double shiftingStiffness( const int dim, const double l0, const double rs_over_l0 )
{
    const int m = static_cast<int>( std::ceil( rs_over_l0 ) );
    const int mz = dim == 3 ? m : 0;
    const double rs = rs_over_l0 * l0;
    double sum = 0.0;
    for ( int k = -mz; k <= mz; ++k )
        for ( int j = -m; j <= m; ++j )
            for ( int i = -m; i <= m; ++i )
            {
                const double q2 = double( i * i + j * j + k * k );
                if ( q2 == 0.0 || q2 >= rs_over_l0 * rs_over_l0 )
                    continue;
                const double s = std::sqrt( q2 ) / rs_over_l0;
                const double second = ( 1.0 - s ) * ( 1.0 - s ) * ( 80.0 * s - 20.0 ) / ( rs * rs ); // W''
                const double first_over_r = -20.0 * ( 1.0 - s ) * ( 1.0 - s ) * ( 1.0 - s ) / ( rs * rs ); // W'/r
                sum += second + ( dim - 1 ) * first_over_r;
            }
    return sum / dim;
}

struct ShiftingParameters
{
    double coefficient;  // A, fraction of the offset removed per step
    double stiffness;    // K0 [1/m^2]
    double radius;       // rs [m]
    double max_shift;    // [m]
    Operator surface_op; // the pressure operator: n_i < threshold n0 marks the free surface
    double surface_threshold;
    bool surface_tangential = false; // free-surface particles shifted along the surface (else not at all)
};

// Shifts the fluid rows [0, rows) of `list` (a list at the current positions that reaches rs and the pressure
// radius); `dr` is scratch of at least `rows` entries.
template <class ExecutionSpace, class MemorySpace>
void shiftParticles( const ExecutionSpace& space, const ShiftingParameters& par, Particles<MemorySpace>& s,
                     const NeighborList<MemorySpace>& list, const Kokkos::View<double* [3], MemorySpace>& dr,
                     const int rows )
{
    ScopedRegion region( "kmps::shifting" );
    const auto x = s.x;
    const auto type = s.type;
    const auto offsets = list.offsets;
    const auto neighbors = list.neighbors;
    const WeightKind kind = par.surface_op.weight;
    const double re = par.surface_op.re;
    const int dim = par.surface_op.dim;
    const double threshold = par.surface_threshold * par.surface_op.n0;
    const double rs = par.radius, scale = par.coefficient / par.stiffness, max2 = par.max_shift * par.max_shift;
    const bool tangential = par.surface_tangential;
    Kokkos::parallel_for(
        "kmps::shifting::displacement", Kokkos::RangePolicy<ExecutionSpace>( space, 0, rows ),
        KOKKOS_LAMBDA( const int i ) {
            double n = 0.0, g[3] = { 0.0, 0.0, 0.0 }, inward[3] = { 0.0, 0.0, 0.0 };
            forEachWeightedNeighbor( kind, re, dim, offsets, neighbors, x, i,
                                     [&]( const int, const double* d, const double r2, const double w ) {
                                         n += w;
                                         if ( tangential ) // the surface's normal, only where it is used
                                             for ( int a = 0; a < 3; ++a )
                                                 inward[a] += w * d[a];
                                         const double f = shiftingGradientFactor( r2, rs );
                                         for ( int a = 0; a < 3; ++a )
                                             g[a] += f * d[a];
                                     } );
            double m[3] = { 0.0, 0.0, 0.0 };
            const bool surface = n < threshold;
            if ( type( i ) == Fluid && ( !surface || tangential ) )
            {
                for ( int a = 0; a < 3; ++a )
                    m[a] = -scale * g[a];
                if ( surface )
                {
                    // The normal from the weights of n (another kernel than the shift's: along it the shift's
                    // own gradient would leave nothing tangential).
                    double in2 = 0.0, mn = 0.0;
                    for ( int a = 0; a < 3; ++a )
                        in2 += inward[a] * inward[a];
                    for ( int a = 0; a < 3; ++a )
                        mn += m[a] * inward[a];
                    for ( int a = 0; a < 3; ++a )
                        m[a] = in2 > 0.0 ? m[a] - mn / in2 * inward[a] : 0.0;
                }
                double len2 = 0.0;
                for ( int a = 0; a < 3; ++a )
                    len2 += m[a] * m[a];
                if ( len2 > max2 )
                {
                    const double f = math::sqrt( max2 / len2 );
                    for ( int a = 0; a < 3; ++a )
                        m[a] *= f;
                }
            }
            for ( int a = 0; a < 3; ++a )
                dr( i, a ) = m[a];
        } );
    Kokkos::parallel_for(
        "kmps::shifting::apply", Kokkos::RangePolicy<ExecutionSpace>( space, 0, rows ), KOKKOS_LAMBDA( const int i ) {
            for ( int a = 0; a < 3; ++a )
                x( i, a ) += dr( i, a );
        } );
}

} // namespace kmps
