#pragma once
// Weight functions of MPS: w(r) for r < re, and 0 for r >= re (strict).
#include <kmps/KokkosCompat.hpp>
#include <kmps/WeightKind.hpp>

#include <cstring>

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

// log x for finite normal x > 0, within 1 ulp of the libm log, as straight-line arithmetic that a compiler
// vectorizes (the libm call does not): x = 2^e m with m in [sqrt(2)/2, sqrt(2)) taken from the bits, then
// log m = 2 atanh(s), s = (m - 1) / (m + 1), |s| < 0.172, by its Taylor series to s^23, written as fdlibm writes
// it (f - (f^2/2 - s (f^2/2 + R))) for accuracy near m = 1. The exponent is biased by 1024 before it is taken
// from the bits, so that it comes out by an unsigned shift also below sqrt(2)/2 (no 64-bit arithmetic shift in
// AVX2). Where the CPU has FMA the series is evaluated with fused multiply-adds (half the operations, and no less
// accurate; -ffp-contract=off keeps the compiler from fusing anything on its own).
// a t + c, fused where the CPU has FMA (one rounding: the same bits on every CPU backend).
KOKKOS_INLINE_FUNCTION
double mulAdd( const double a, const double t, const double c )
{
#if defined( __FMA__ ) && !defined( __CUDA_ARCH__ )
    return __builtin_fma( a, t, c );
#else
    return a * t + c;
#endif
}

KOKKOS_INLINE_FUNCTION
double logOfPositive( const double x )
{
    constexpr unsigned long long half_sqrt2 = 0x3fe6a09e667f3bcdull; // the bits of sqrt(2)/2
    unsigned long long bits;
    memcpy( &bits, &x, sizeof( bits ) );
    const unsigned long long u = bits - half_sqrt2 + ( 1024ull << 52 );
    // e + 1024 = u >> 52 as a double: the integer placed in the mantissa of 2^52, then 2^52 + 1024 taken away.
    const unsigned long long e_bits = ( u >> 52 ) | 0x4330000000000000ull;
    const unsigned long long m_bits = ( u & 0x000fffffffffffffull ) + half_sqrt2;
    double e, m;
    memcpy( &e, &e_bits, sizeof( e ) );
    memcpy( &m, &m_bits, sizeof( m ) );
    e -= 4503599627371520.0;
    const double f = m - 1.0, s = f / ( 2.0 + f ), z = s * s;
    double p = 1.0 / 23.0;
    p = mulAdd( p, z, 1.0 / 21.0 );
    p = mulAdd( p, z, 1.0 / 19.0 );
    p = mulAdd( p, z, 1.0 / 17.0 );
    p = mulAdd( p, z, 1.0 / 15.0 );
    p = mulAdd( p, z, 1.0 / 13.0 );
    p = mulAdd( p, z, 1.0 / 11.0 );
    p = mulAdd( p, z, 1.0 / 9.0 );
    p = mulAdd( p, z, 1.0 / 7.0 );
    p = mulAdd( p, z, 1.0 / 5.0 );
    p = mulAdd( p, z, 1.0 / 3.0 );
    const double half_f2 = 0.5 * f * f;
    const double log_m = f - ( half_f2 - s * ( half_f2 + 2.0 * z * p ) );
    constexpr double ln2_hi = 6.93147180369123816490e-01, ln2_lo = 1.90821492927058770002e-10; // hi + lo = ln 2
    return e * ln2_hi + ( log_m + e * ln2_lo );
}

// The log weight of a squared distance, without a branch: 0.5 log(re^2 / r^2) for r < re (r2 floored), else 0. On a
// CPU with AVX2 the inlined log above, which a loop over a row vectorizes, as -0.5 log(r^2 / re^2) with 1 / re^2
// taken once (a product for a quotient: the division was half the cost of the weight); elsewhere (GPUs, older
// CPUs, where it would not pay) the math library's. GCC moves the log under the r2 < re2 branch; it vectorizes
// that with AVX2 only under -fno-trapping-math (CMakeLists.txt), with AVX-512 also without.
KOKKOS_INLINE_FUNCTION
double logWeightOfSquared( const double r2, const double re2, const double floor2 )
{
#if defined( __AVX2__ ) && !defined( __CUDA_ARCH__ )
    const double w = -0.5 * logOfPositive( ( r2 > floor2 ? r2 : floor2 ) * ( 1.0 / re2 ) );
#else
    const double ratio = re2 / ( r2 > floor2 ? r2 : floor2 );
    const double w = r2 < re2 ? 0.5 * math::log( ratio ) : 0.0;
#endif
    return r2 < re2 ? w : 0.0;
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
        return logWeightOfSquared( r2, re2, min_weight_distance_fraction * min_weight_distance_fraction * re2 );
    return weight( kind, math::sqrt( r2 ), re );
}

} // namespace kmps
