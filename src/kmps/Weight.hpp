#pragma once
// Weight functions of MPS: w(r) for r < re, and 0 for r >= re (strict).
#include <kmps/KokkosCompat.hpp>
#include <kmps/WeightKind.hpp>

#include <cmath>
#include <cstring>
#if defined( __AVX2__ ) && defined( __FMA__ ) && !defined( __CUDA_ARCH__ )
#include <immintrin.h>
#endif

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

// The weight of the source's number density with method.source_density = "compatible" (not in the paper):
//   w~(r) = integral from r to re of w(s) / s ds,   so that   -dw~/dr = w(r) / r,
// log: log^2(re/r) / 2; standard: re/r - 1 - log(re/r); Kondo-Koshizuka: re/r - r/re - 2 log(re/r); zero at re.
// A displacement dx of the particles then changes n~_i = sum_j w~_ij by sum_j (w_ij / r_ij^2) r_ij.(dx_i - dx_j):
// pair by pair the kernel r_ij w_ij / r_ij^2 of Eq. 5, so that the PPE's source responds to the positions as the
// transpose of the gradient that moves them (README, Still water).
KOKKOS_INLINE_FUNCTION
double sourceWeight( const WeightKind kind, const double r, const double re )
{
    if ( r >= re )
        return 0.0;
    const double rr = r > min_weight_distance_fraction * re ? r : min_weight_distance_fraction * re;
    const double l = math::log( re / rr );
    switch ( kind )
    {
    case WeightKind::Standard:
        return re / rr - 1.0 - l;
    case WeightKind::Logarithmic:
        return 0.5 * l * l;
    case WeightKind::KondoKoshizuka:
        return re / rr - rr / re - 2.0 * l;
    }
    return 0.0;
}

// r dw/dr for r < re (the lattice's response to a uniform compression, Lattice.hpp).
inline double weightSlope( const WeightKind kind, const double r, const double re )
{
    switch ( kind )
    {
    case WeightKind::Standard:
        return -re / r;
    case WeightKind::Logarithmic:
        return -1.0;
    case WeightKind::KondoKoshizuka:
        return -re / r + r / re;
    }
    return 0.0;
}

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

// log x for finite normal x > 0, within 1 ulp of the libm log (2 ulp, below 1e-18 absolute, where |log x| < 0.01),
// as straight-line arithmetic with one table read, for CPUs with AVX2 (with FMA as well, rows take their weights
// four at a time by logWeightsOfSquared below; GPUs and older CPUs use the math library's log). x = 2^e m with m in [c0, 2 c0), c0 =
// 0.708984375, taken from the bits; m's interval among 128 of equal width in the bits (the 7 bits after the
// exponent) gives 1 / c and log c from a table, c the interval's middle (1 exactly in the interval around 1);
// then log x = e ln 2 + log c + log1p(r), r = m / c - 1 formed by one fused multiply-add, |r| <= 2^-8, log1p by
// its Taylor series to r^7. e ln 2 + log c and r are added with their rounding error kept (|log c| >= |r| in
// every interval but 1's, where log c = 0). The exponent is biased by 1024 before it is taken from the bits, so
// that it comes out by an unsigned shift also below c0 (no 64-bit arithmetic shift in AVX2). The table: 1 / c
// rounded, log c of that rounded value by the long double log (x87: 64 bits), rounded.
namespace impl
{
struct LogTable
{
    static constexpr unsigned long long c0_bits = 0x3fe6b00000000000ull; // 0.708984375
    static constexpr int interval_bits = 7, unit_interval = 74;          // 1 is the middle of interval 74
    alignas( 64 ) double entry[2 << interval_bits];                    // 1 / c, log c for each interval

    LogTable()
    {
        for ( int i = 0; i < ( 1 << interval_bits ); ++i )
        {
            const unsigned long long lo_bits = c0_bits + ( static_cast<unsigned long long>( i ) << ( 52 - interval_bits ) );
            const unsigned long long hi_bits = lo_bits + ( 1ull << ( 52 - interval_bits ) );
            double lo, hi;
            std::memcpy( &lo, &lo_bits, sizeof( lo ) );
            std::memcpy( &hi, &hi_bits, sizeof( hi ) );
            const double inv_c =
                i == unit_interval ? 1.0 : static_cast<double>( 2.0L / ( static_cast<long double>( lo ) + hi ) );
            entry[2 * i] = inv_c;
            entry[2 * i + 1] = static_cast<double>( -std::log( static_cast<long double>( inv_c ) ) );
        }
    }
};
#if !defined( __CUDA_ARCH__ )
inline const LogTable log_table;
#endif
} // namespace impl

constexpr double ln2_hi = 6.93147180369123816490e-01, ln2_lo = 1.90821492927058770002e-10; // hi + lo = ln 2; e hi exact

// log1p(r) = r + r^2 (-1/2 + r (1/3 - r/4 + r^2 (1/5 - r/6) + r^4 / 7)), by the same operations as the four-wide
// form below.
KOKKOS_INLINE_FUNCTION
double logOfPositive( const double x )
{
#if defined( __CUDA_ARCH__ )
    return math::log( x );
#else
    using impl::LogTable;
    unsigned long long bits;
    std::memcpy( &bits, &x, sizeof( bits ) );
    const unsigned long long u = bits - LogTable::c0_bits + ( 1024ull << 52 );
    // e + 1024 = u >> 52 as a double: the integer placed in the mantissa of 2^52, then 2^52 + 1024 taken away.
    const unsigned long long e_bits = ( u >> 52 ) | 0x4330000000000000ull;
    const unsigned long long m_bits = ( u & 0x000fffffffffffffull ) + LogTable::c0_bits;
    const int i = static_cast<int>( ( u >> ( 52 - LogTable::interval_bits ) ) & ( ( 1 << LogTable::interval_bits ) - 1 ) );
    double e, m;
    std::memcpy( &e, &e_bits, sizeof( e ) );
    std::memcpy( &m, &m_bits, sizeof( m ) );
    e -= 4503599627371520.0;
    const double inv_c = impl::log_table.entry[2 * i], log_c = impl::log_table.entry[2 * i + 1];
    const double r = mulAdd( m, inv_c, -1.0 );
    const double r2 = r * r, r4 = r2 * r2;
    double p = mulAdd( r2, mulAdd( r, -1.0 / 6.0, 1.0 / 5.0 ), mulAdd( r, -1.0 / 4.0, 1.0 / 3.0 ) );
    p = mulAdd( r4, 1.0 / 7.0, p );
    const double poly = r2 * mulAdd( r, p, -0.5 );
    const double hi = mulAdd( e, ln2_hi, log_c );
    const double t = hi + r;
    const double lo = ( hi - t ) + r;
    return t + ( mulAdd( e, ln2_lo, poly ) + lo );
#endif
}

// The log weight of a squared distance, without a branch: 0.5 log(re^2 / r^2) for r < re (r2 floored), else 0. On a
// CPU with AVX2 the table log above, as -0.5 log(r^2 / re^2) with 1 / re^2 taken once (a product for a quotient),
// and with FMA four at a time (logWeightsOfSquared: the same operations, so the same bits); elsewhere (GPUs, older
// CPUs) the math library's.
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

#if defined( __AVX2__ ) && defined( __FMA__ ) && !defined( __CUDA_ARCH__ )
#define KMPS_LOG_WEIGHT_AVX2 1
#if defined( __AVX512F__ ) && defined( __AVX512DQ__ ) && !defined( KMPS_NO_AVX512_LOG )
#define KMPS_LOG_WEIGHT_AVX512 1
#else
#define KMPS_LOG_WEIGHT_AVX512 0
#endif
namespace impl
{
// Four lanes of logWeightsOfSquared (below) at r2[0 .. 3].
inline void logWeights4( const double* r2, double* w, const double re2, const double floor2 )
{
    using impl::LogTable;
    const __m256i c0 = _mm256_set1_epi64x( static_cast<long long>( LogTable::c0_bits ) );
    const __m256i bias = _mm256_set1_epi64x( 1024ll << 52 ), e_or = _mm256_set1_epi64x( 0x4330000000000000ll );
    const __m256i mantissa = _mm256_set1_epi64x( 0x000fffffffffffffll );
    const __m256i interval_mask = _mm256_set1_epi64x( ( 1 << LogTable::interval_bits ) - 1 );
    const __m256d re2v = _mm256_set1_pd( re2 ), inv_re2 = _mm256_set1_pd( 1.0 / re2 ), floor2v = _mm256_set1_pd( floor2 );
    const double* const table = impl::log_table.entry;
    const __m256d d2 = _mm256_loadu_pd( r2 );
    const __m256d x = _mm256_mul_pd( _mm256_max_pd( d2, floor2v ), inv_re2 );
    const __m256i u = _mm256_add_epi64( _mm256_sub_epi64( _mm256_castpd_si256( x ), c0 ), bias );
    const __m256d e = _mm256_sub_pd( _mm256_castsi256_pd( _mm256_or_si256( _mm256_srli_epi64( u, 52 ), e_or ) ),
                                     _mm256_set1_pd( 4503599627371520.0 ) );
    const __m256d m = _mm256_castsi256_pd( _mm256_add_epi64( _mm256_and_si256( u, mantissa ), c0 ) );
    const __m256i i = _mm256_and_si256( _mm256_srli_epi64( u, 52 - LogTable::interval_bits ), interval_mask );
    const __m128i i01 = _mm256_castsi256_si128( i ), i23 = _mm256_extracti128_si256( i, 1 );
    const __m128d a0 = _mm_load_pd( table + 2 * _mm_cvtsi128_si64( i01 ) );
    const __m128d a1 = _mm_load_pd( table + 2 * _mm_extract_epi64( i01, 1 ) );
    const __m128d a2 = _mm_load_pd( table + 2 * _mm_cvtsi128_si64( i23 ) );
    const __m128d a3 = _mm_load_pd( table + 2 * _mm_extract_epi64( i23, 1 ) );
    const __m256d a02 = _mm256_insertf128_pd( _mm256_castpd128_pd256( a0 ), a2, 1 );
    const __m256d a13 = _mm256_insertf128_pd( _mm256_castpd128_pd256( a1 ), a3, 1 );
    const __m256d inv_c = _mm256_unpacklo_pd( a02, a13 ), log_c = _mm256_unpackhi_pd( a02, a13 );
    const __m256d r = _mm256_fmadd_pd( m, inv_c, _mm256_set1_pd( -1.0 ) );
    const __m256d rr = _mm256_mul_pd( r, r ), r4 = _mm256_mul_pd( rr, rr );
    __m256d p = _mm256_fmadd_pd( rr, _mm256_fmadd_pd( r, _mm256_set1_pd( -1.0 / 6.0 ), _mm256_set1_pd( 1.0 / 5.0 ) ),
                                 _mm256_fmadd_pd( r, _mm256_set1_pd( -1.0 / 4.0 ), _mm256_set1_pd( 1.0 / 3.0 ) ) );
    p = _mm256_fmadd_pd( r4, _mm256_set1_pd( 1.0 / 7.0 ), p );
    const __m256d poly = _mm256_mul_pd( rr, _mm256_fmadd_pd( r, p, _mm256_set1_pd( -0.5 ) ) );
    const __m256d hi = _mm256_fmadd_pd( e, _mm256_set1_pd( ln2_hi ), log_c );
    const __m256d t = _mm256_add_pd( hi, r );
    const __m256d lo = _mm256_add_pd( _mm256_sub_pd( hi, t ), r );
    const __m256d log_x = _mm256_add_pd( t, _mm256_add_pd( _mm256_fmadd_pd( e, _mm256_set1_pd( ln2_lo ), poly ), lo ) );
    const __m256d inside = _mm256_cmp_pd( d2, re2v, _CMP_LT_OQ );
    _mm256_storeu_pd( w, _mm256_and_pd( inside, _mm256_mul_pd( _mm256_set1_pd( -0.5 ), log_x ) ) );
}

#if KMPS_LOG_WEIGHT_AVX512
// Eight lanes at r2[0 .. 7], by AVX-512: the same operations on wider registers (the table entries again by
// 16-byte loads, their indices through memory; AVX-512's gathers are slow on this project's AMD machines).
inline void logWeights8( const double* r2, double* w, const double re2, const double floor2 )
{
    using impl::LogTable;
    const __m512i c0 = _mm512_set1_epi64( static_cast<long long>( LogTable::c0_bits ) );
    const __m512i bias = _mm512_set1_epi64( 1024ll << 52 ), e_or = _mm512_set1_epi64( 0x4330000000000000ll );
    const __m512i mantissa = _mm512_set1_epi64( 0x000fffffffffffffll );
    const __m512i interval_mask = _mm512_set1_epi64( ( 1 << LogTable::interval_bits ) - 1 );
    const __m512d re2v = _mm512_set1_pd( re2 ), inv_re2 = _mm512_set1_pd( 1.0 / re2 ), floor2v = _mm512_set1_pd( floor2 );
    const double* const table = impl::log_table.entry;
    const __m512d d2 = _mm512_loadu_pd( r2 );
    const __m512d x = _mm512_mul_pd( _mm512_max_pd( d2, floor2v ), inv_re2 );
    const __m512i u = _mm512_add_epi64( _mm512_sub_epi64( _mm512_castpd_si512( x ), c0 ), bias );
    const __m512d e = _mm512_sub_pd( _mm512_castsi512_pd( _mm512_or_si512( _mm512_srli_epi64( u, 52 ), e_or ) ),
                                     _mm512_set1_pd( 4503599627371520.0 ) );
    const __m512d m = _mm512_castsi512_pd( _mm512_add_epi64( _mm512_and_si512( u, mantissa ), c0 ) );
    alignas( 64 ) long long i[8];
    _mm512_store_si512( i, _mm512_and_si512( _mm512_srli_epi64( u, 52 - LogTable::interval_bits ), interval_mask ) );
    // Lanes 0, 2, 4, 6 in one register and 1, 3, 5, 7 in another, a pair (1 / c, log c) per 128-bit lane.
    __m512d even = _mm512_castpd128_pd512( _mm_load_pd( table + 2 * i[0] ) );
    __m512d odd = _mm512_castpd128_pd512( _mm_load_pd( table + 2 * i[1] ) );
    even = _mm512_insertf64x2( even, _mm_load_pd( table + 2 * i[2] ), 1 );
    odd = _mm512_insertf64x2( odd, _mm_load_pd( table + 2 * i[3] ), 1 );
    even = _mm512_insertf64x2( even, _mm_load_pd( table + 2 * i[4] ), 2 );
    odd = _mm512_insertf64x2( odd, _mm_load_pd( table + 2 * i[5] ), 2 );
    even = _mm512_insertf64x2( even, _mm_load_pd( table + 2 * i[6] ), 3 );
    odd = _mm512_insertf64x2( odd, _mm_load_pd( table + 2 * i[7] ), 3 );
    const __m512d inv_c = _mm512_unpacklo_pd( even, odd ), log_c = _mm512_unpackhi_pd( even, odd );
    const __m512d r = _mm512_fmadd_pd( m, inv_c, _mm512_set1_pd( -1.0 ) );
    const __m512d rr = _mm512_mul_pd( r, r ), r4 = _mm512_mul_pd( rr, rr );
    __m512d p = _mm512_fmadd_pd( rr, _mm512_fmadd_pd( r, _mm512_set1_pd( -1.0 / 6.0 ), _mm512_set1_pd( 1.0 / 5.0 ) ),
                                 _mm512_fmadd_pd( r, _mm512_set1_pd( -1.0 / 4.0 ), _mm512_set1_pd( 1.0 / 3.0 ) ) );
    p = _mm512_fmadd_pd( r4, _mm512_set1_pd( 1.0 / 7.0 ), p );
    const __m512d poly = _mm512_mul_pd( rr, _mm512_fmadd_pd( r, p, _mm512_set1_pd( -0.5 ) ) );
    const __m512d hi = _mm512_fmadd_pd( e, _mm512_set1_pd( ln2_hi ), log_c );
    const __m512d t = _mm512_add_pd( hi, r );
    const __m512d lo = _mm512_add_pd( _mm512_sub_pd( hi, t ), r );
    const __m512d log_x = _mm512_add_pd( t, _mm512_add_pd( _mm512_fmadd_pd( e, _mm512_set1_pd( ln2_lo ), poly ), lo ) );
    const __mmask8 inside = _mm512_cmp_pd_mask( d2, re2v, _CMP_LT_OQ );
    _mm512_storeu_pd( w, _mm512_maskz_mul_pd( inside, _mm512_set1_pd( -0.5 ), log_x ) );
}
#endif
} // namespace impl

// w[q] = logWeightOfSquared(r2[q], re2, floor2) for q < 4 * vectors, by AVX2 and FMA four lanes at a time (eight
// by AVX-512 where the CPU has it), each lane by the operations of logOfPositive (the table's two entries of a lane
// read as one 16-byte load; GCC does not vectorize the table read, and the gathers are slower here): the same bits.
inline void logWeightsOfSquared( const double* r2, double* w, const int vectors, const double re2, const double floor2 )
{
    int v = 0;
#if KMPS_LOG_WEIGHT_AVX512
    for ( ; v + 2 <= vectors; v += 2 )
        impl::logWeights8( r2 + 4 * v, w + 4 * v, re2, floor2 );
#endif
    for ( ; v < vectors; ++v )
        impl::logWeights4( r2 + 4 * v, w + 4 * v, re2, floor2 );
}
#else
#define KMPS_LOG_WEIGHT_AVX2 0
#define KMPS_LOG_WEIGHT_AVX512 0
#endif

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
