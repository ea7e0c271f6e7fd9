#pragma once
// The names of the weight functions, without Kokkos: the case reader (compiled for the host alone) needs them.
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
