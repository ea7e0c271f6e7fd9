#pragma once
// The constants of the MPS operators, n0 and lambda, taken on the initial lattice (square in 2D, cubic in 3D,
// spacing l0) for one weight and one radius.
#include <kmps/Weight.hpp>

#include <cmath>

namespace kmps
{

struct LatticeConstants
{
    double n0;     // Eq. 4 on the lattice: sum_j w(|r_j|)
    double lambda; // Eq. 6: sum_j |r_j|^2 w(|r_j|) / sum_j w(|r_j|)  [m^2]
};

// f(q) for the distance q (in l0) of each site of the lattice (square in 2D, cubic in 3D) from the origin with
// 0 < q < re_over_l0. re is given in units of l0 (the case file's radii are), so that lattice points on the circle
// r = re are excluded exactly, as the strict r < re of the weight asks.
template <class F>
inline void forEachLatticeDistance( const int dim, const double re_over_l0, F&& f )
{
    const int m = static_cast<int>( std::ceil( re_over_l0 ) );
    const int mz = dim == 3 ? m : 0;
    for ( int k = -mz; k <= mz; ++k )
        for ( int j = -m; j <= m; ++j )
            for ( int i = -m; i <= m; ++i )
            {
                const double q2 = double( i * i + j * j + k * k );
                if ( q2 == 0.0 || q2 >= re_over_l0 * re_over_l0 )
                    continue;
                f( std::sqrt( q2 ) );
            }
}

inline LatticeConstants latticeConstants( const WeightKind kind, const int dim, const double l0,
                                          const double re_over_l0 )
{
    const double re = re_over_l0 * l0;
    double n0 = 0.0;
    double r2w = 0.0;
    forEachLatticeDistance( dim, re_over_l0, [&]( const double q ) {
        const double r = q * l0;
        const double w = weight( kind, r, re );
        n0 += w;
        r2w += r * r * w;
    } );
    return { n0, r2w / n0 };
}

// method.source_density = "compatible": n~0 = sum_j w~(|r_j|) on the lattice (Weight.hpp, sourceWeight), and the
// scale that gives a uniform compression of the lattice, x -> (1 - e) x, the source Eq. 4's n gives it:
// dn / n0 = e sum_j (-r w') / n0 and dn~ / n~0 = e sum_j w / n~0 = e n0 / n~0, so scale = sum_j (-r w') n~0 / n0^2.
struct SourceDensityConstants
{
    double n0;    // n~0
    double scale; // the source of n~ is multiplied by it
};

inline SourceDensityConstants sourceDensityConstants( const WeightKind kind, const int dim, const double l0,
                                                      const double re_over_l0 )
{
    const double re = re_over_l0 * l0;
    double n0 = 0.0, n0_source = 0.0, slope = 0.0;
    forEachLatticeDistance( dim, re_over_l0, [&]( const double q ) {
        const double r = q * l0;
        n0 += weight( kind, r, re );
        n0_source += sourceWeight( kind, r, re );
        slope -= weightSlope( kind, r, re );
    } );
    return { n0_source, slope * n0_source / ( n0 * n0 ) };
}

} // namespace kmps

namespace kmps
{

// One MPS operator: its weight, radius and lattice constants, as the kernels of Eq. 4-6 need them.
struct Operator
{
    WeightKind weight;
    int dim;
    double re;     // [m]
    double n0;     // Eq. 4 on the lattice
    double lambda; // Eq. 6 [m^2]
};

inline Operator makeOperator( const WeightKind kind, const int dim, const double l0, const double re_over_l0 )
{
    const auto lattice = latticeConstants( kind, dim, l0, re_over_l0 );
    return { kind, dim, re_over_l0 * l0, lattice.n0, lattice.lambda };
}

} // namespace kmps
