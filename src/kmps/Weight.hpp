#pragma once
// Weight functions of MPS: w(r) for r < re, and 0 for r >= re (strict).
#include <kmps/KokkosCompat.hpp>
#include <kmps/WeightKind.hpp>

namespace kmps
{

// Two particles closer than this fraction of re are treated as being at that distance: all three weights are
// singular at r = 0 and a coincident pair must not produce inf.
constexpr double min_weight_distance_fraction = 1.0e-8;

KOKKOS_INLINE_FUNCTION
double weight( const WeightKind kind, const double r, const double re )
{
    if ( r >= re )
        return 0.0;
    const double rr = r > min_weight_distance_fraction * re ? r : min_weight_distance_fraction * re;
    switch ( kind )
    {
    case WeightKind::Standard:
        return re / rr - 1.0;
    case WeightKind::Logarithmic:
        return math::log( re / rr );
    case WeightKind::KondoKoshizuka:
        return re / rr + rr / re - 2.0;
    }
    return 0.0;
}

// w for a squared distance, cut at re^2 before the square root is taken: the form every kernel uses, so that a
// neighbor list with a skin (pairs beyond re) gives the same sums as an exact one.
// The log weight takes no square root: log(re / r) = log(re^2 / r^2) / 2.
KOKKOS_INLINE_FUNCTION
double weightOfSquared( const WeightKind kind, const double r2, const double re )
{
    const double re2 = re * re;
    if ( !( r2 < re2 ) )
        return 0.0;
    if ( kind == WeightKind::Logarithmic )
    {
        const double floor2 = min_weight_distance_fraction * min_weight_distance_fraction * re2;
        return 0.5 * math::log( re2 / ( r2 > floor2 ? r2 : floor2 ) );
    }
    return weight( kind, math::sqrt( r2 ), re );
}

} // namespace kmps
