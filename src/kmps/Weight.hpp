#pragma once
// Weight functions of MPS: w(r) for r < re, and 0 for r >= re (strict).
#include <kmps/KokkosCompat.hpp>

#include <optional>
#include <string>

namespace kmps
{

enum class WeightKind
{
    Standard,       // Koshizuka & Oka (1996): re/r - 1
    Logarithmic,    // Kakuda et al., Eq. 3: log(re/r)
    KondoKoshizuka, // Kondo & Koshizuka (2011): re/r + r/re - 2
};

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

inline std::optional<WeightKind> weightFromName( const std::string& name )
{
    if ( name == "standard" )
        return WeightKind::Standard;
    if ( name == "log" )
        return WeightKind::Logarithmic;
    if ( name == "kondo_koshizuka" )
        return WeightKind::KondoKoshizuka;
    return std::nullopt;
}

inline const char* weightName( const WeightKind kind )
{
    switch ( kind )
    {
    case WeightKind::Standard:
        return "standard";
    case WeightKind::Logarithmic:
        return "log";
    case WeightKind::KondoKoshizuka:
        return "kondo_koshizuka";
    }
    return "?";
}

} // namespace kmps
