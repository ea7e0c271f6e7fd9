#pragma once
// Every difference between Kokkos / Kokkos Kernels 3.4 and 4.x that kmps meets lives here, so that the
// physics reads the same on both.
#include <Kokkos_Core.hpp>

#include <string>

namespace kmps
{
namespace math
{
#if KOKKOS_VERSION >= 30700
using Kokkos::fabs;
using Kokkos::floor;
using Kokkos::log;
using Kokkos::sqrt;
#else
using Kokkos::Experimental::fabs;
using Kokkos::Experimental::floor;
using Kokkos::Experimental::log;
using Kokkos::Experimental::sqrt;
#endif
} // namespace math

// Kokkos::Profiling::ScopedRegion only arrived in Kokkos 4.1.
class ScopedRegion
{
  public:
    explicit ScopedRegion( const std::string& name )
    {
        Kokkos::Profiling::pushRegion( name );
    }
    ~ScopedRegion() { Kokkos::Profiling::popRegion(); }
    ScopedRegion( const ScopedRegion& ) = delete;
    ScopedRegion& operator=( const ScopedRegion& ) = delete;
};

// Two sums from one parallel_reduce (the CG's r.z and r.r). Kokkos 3 joins through volatile references, which
// Kokkos 4 deprecates.
struct SumPair
{
    double first = 0.0;
    double second = 0.0;
    KOKKOS_INLINE_FUNCTION void operator+=( const SumPair& o )
    {
        first += o.first;
        second += o.second;
    }
#if KOKKOS_VERSION < 40000
    KOKKOS_INLINE_FUNCTION void operator+=( const volatile SumPair& o ) volatile
    {
        first += o.first;
        second += o.second;
    }
#endif
};

} // namespace kmps

// Kokkos::Sum<SumPair> (also in nested, team-level reductions) starts from the pair of zeros.
namespace Kokkos
{
template <>
struct reduction_identity<kmps::SumPair>
{
    KOKKOS_FORCEINLINE_FUNCTION static kmps::SumPair sum() { return kmps::SumPair(); }
};
} // namespace Kokkos

namespace kmps
{

// The command-line flag that sets the host thread count: renamed in Kokkos 3.7.
inline const char* kokkosThreadsFlag()
{
#if KOKKOS_VERSION >= 30700
    return "--kokkos-num-threads";
#else
    return "--kokkos-threads";
#endif
}

inline std::string kokkosVersionString()
{
    const int v = KOKKOS_VERSION;
    return std::to_string( v / 10000 ) + "." + std::to_string( v / 100 % 100 ) + "." +
           std::to_string( v % 100 );
}

} // namespace kmps
