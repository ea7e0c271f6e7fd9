// Weights (Eq. 3 and the two others) and the lattice constants n0 and lambda.
#include <kmps/Density.hpp>
#include <kmps/Lattice.hpp>
#include <kmps/NeighborList.hpp>

#include "Harness.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <cstring>
#include <vector>

using namespace kmps;

TEST( Weight, Formulas )
{
    const double re = 4.0;
    EXPECT_DOUBLE_EQ( weight( WeightKind::Logarithmic, 1.0, re ), std::log( 4.0 ) );
    EXPECT_DOUBLE_EQ( weight( WeightKind::Standard, 1.0, re ), 3.0 );
    EXPECT_DOUBLE_EQ( weight( WeightKind::KondoKoshizuka, 1.0, re ), 4.0 + 0.25 - 2.0 );
    for ( auto kind : { WeightKind::Standard, WeightKind::Logarithmic, WeightKind::KondoKoshizuka } )
    {
        EXPECT_EQ( weight( kind, re, re ), 0.0 ) << "strict r < re";
        EXPECT_EQ( weight( kind, 1.5 * re, re ), 0.0 );
        EXPECT_NEAR( weight( kind, re * ( 1.0 - 1.0e-12 ), re ), 0.0, 1.0e-10 ) << "continuous at re";
        EXPECT_TRUE( std::isfinite( weight( kind, 0.0, re ) ) ) << "a coincident pair gives no inf";
        EXPECT_GT( weight( kind, 0.5, re ), weight( kind, 1.0, re ) ) << "decreasing";
    }
}

// The table log that vectorized rows use: within 1 ulp of the math library's over the range the log weight needs
// (r^2 / re^2 from the floor 1e-16 to 1) and beyond, 2 ulp (below 1e-18) where |log x| < 0.01, and exact at 1,
// where the weight must vanish.
TEST( Weight, InlinedLogWithinOneUlp )
{
    std::mt19937_64 rng( 7 );
    std::uniform_real_distribution<double> exponent( std::log( 1.0e-17 ), std::log( 1.0e16 ) );
    std::uniform_real_distribution<double> near_one( 0.98, 1.02 );
    double worst = 0.0, worst_near_one = 0.0;
    for ( int k = 0; k < 400000; ++k )
    {
        const double x = k < 1000 ? 1.0 + ( k - 500 ) * 1.0e-9 : k < 200000 ? near_one( rng ) : std::exp( exponent( rng ) );
        const double exact = static_cast<double>( std::log( static_cast<long double>( x ) ) );
        const double ulp = std::nextafter( std::fabs( exact ), 1.0e300 ) - std::fabs( exact );
        if ( exact == 0.0 )
            continue;
        double& worst_here = std::fabs( exact ) < 0.01 ? worst_near_one : worst;
        worst_here = std::max( worst_here, std::fabs( logOfPositive( x ) - exact ) / ulp );
    }
    EXPECT_LE( worst, 1.0 );
    EXPECT_LE( worst_near_one, 2.0 );
    EXPECT_EQ( logOfPositive( 1.0 ), 0.0 );
    EXPECT_EQ( logWeightOfSquared( 4.0, 4.0, 1.0e-16 ), 0.0 ) << "zero at re";
    EXPECT_EQ( logWeightOfSquared( 9.0, 4.0, 1.0e-16 ), 0.0 ) << "zero beyond re";
    EXPECT_NEAR( logWeightOfSquared( 1.0, 4.0, 1.0e-16 ), std::log( 2.0 ), 1.0e-15 );
}

#if KMPS_LOG_WEIGHT_AVX2
// The four-wide weights that rows use are the scalar ones to the bit (the kept weights and the probes' and
// diagnostics' own must agree), also for the floor, re itself, beyond it and not-a-number.
// Four lanes at a time by AVX2, eight by AVX-512 where the build has it: an even count of four-lane vectors runs
// eight-wide only, an odd one ends with a four-wide vector (the first seven entries hold the special cases).
TEST( Weight, VectorLogWeightsAreTheScalarOnesToTheBit )
{
    std::mt19937_64 rng( 11 );
    std::uniform_real_distribution<double> r( 0.0, 4.5 );
    const double re2 = 16.0, floor2 = 1.0e-16 * re2;
    std::vector<double> r2( 4096 ), w( r2.size() + 1 );
    for ( auto& v : r2 )
        v = r( rng ) * r( rng );
    r2[0] = 0.0, r2[1] = re2, r2[2] = 1.0e300, r2[3] = std::nan( "" ), r2[4] = re2 * ( 1.0 - 1.0e-16 ), r2[5] = 1.0;
    r2[6] = 1.0e-300;
    for ( const int vectors : { 1024, 1023, 1 } )
    {
        std::fill( w.begin(), w.end(), -1.0 );
        logWeightsOfSquared( r2.data(), w.data(), vectors, re2, floor2 );
        int differ = 0;
        for ( int q = 0; q < 4 * vectors; ++q )
        {
            const double s = logWeightOfSquared( r2[q], re2, floor2 );
            differ += std::memcmp( &s, &w[q], sizeof( s ) ) != 0;
        }
        EXPECT_EQ( differ, 0 ) << vectors << " vectors";
        EXPECT_EQ( w[4 * vectors], -1.0 ) << "nothing written past them";
    }
    logWeightsOfSquared( r2.data(), w.data(), 1024, re2, floor2 );
    EXPECT_EQ( w[1], 0.0 );
    EXPECT_EQ( w[3], 0.0 );
    EXPECT_NEAR( w[5], std::log( 4.0 ), 1.0e-15 );
}
#endif

TEST( Lattice, ConstantsFromTheIssue )
{
    // Square lattice, log weight, re = 4 l0; cubic lattice, log weight, re = 2 l0 (values in units of l0).
    const auto a = latticeConstants( WeightKind::Logarithmic, 2, 1.0, 4.0 );
    EXPECT_NEAR( a.n0, 22.376847, 5.0e-7 );
    EXPECT_NEAR( a.lambda, 4.435862, 5.0e-7 );
    const auto b = latticeConstants( WeightKind::Logarithmic, 3, 1.0, 2.0 );
    EXPECT_NEAR( b.n0, 9.468494, 5.0e-7 );
    EXPECT_NEAR( b.lambda, 1.682299, 5.0e-7 );
}

TEST( Lattice, HandCountedStandardWeight )
{
    // 2D, re = 2 l0, standard weight: 4 neighbors at 1 (w = 1), 4 at sqrt 2 (w = sqrt2 - 1); r = 2 excluded.
    const auto c = latticeConstants( WeightKind::Standard, 2, 1.0, 2.0 );
    const double w2 = 2.0 / std::sqrt( 2.0 ) - 1.0;
    EXPECT_NEAR( c.n0, 4.0 + 4.0 * w2, 1.0e-14 );
    EXPECT_NEAR( c.lambda, ( 4.0 + 4.0 * 2.0 * w2 ) / ( 4.0 + 4.0 * w2 ), 1.0e-14 );
    // lambda scales with l0^2, n0 not at all.
    const auto d = latticeConstants( WeightKind::Standard, 2, 0.012, 2.0 );
    EXPECT_NEAR( d.n0, c.n0, 1.0e-12 );
    EXPECT_NEAR( d.lambda, c.lambda * 0.012 * 0.012, 1.0e-18 );
}

// method.source_density = "compatible": the source's weight w~ has the slope -w / r (so that its number density
// responds to the positions as the transpose of Eq. 5's kernel) and vanishes at re, for each weight; by hand for
// the log weight in 2D at 2 l0: 4 neighbors at 1 (w = log 2) and 4 at sqrt 2 (w = log sqrt 2).
TEST( Weight, SourceWeightHasTheSlopeOfTheGradientsKernel )
{
    const double re = 0.03;
    for ( auto kind : { WeightKind::Standard, WeightKind::Logarithmic, WeightKind::KondoKoshizuka } )
    {
        for ( double r : { 0.004, 0.01, 0.017, 0.025, 0.0299 } )
        {
            const double h = 1.0e-7 * r;
            const double slope = ( sourceWeight( kind, r + h, re ) - sourceWeight( kind, r - h, re ) ) / ( 2.0 * h );
            EXPECT_NEAR( -slope, weight( kind, r, re ) / r, 1.0e-6 * weight( kind, 0.004, re ) / 0.004 )
                << weightName( kind ) << " r = " << r;
        }
        EXPECT_NEAR( sourceWeight( kind, re * ( 1.0 - 1.0e-9 ), re ), 0.0, 1.0e-15 ) << weightName( kind );
        EXPECT_EQ( sourceWeight( kind, re, re ), 0.0 );
    }
    const auto c = sourceDensityConstants( WeightKind::Logarithmic, 2, 1.0, 2.0 );
    const double a = std::log( 2.0 ), b = std::log( std::sqrt( 2.0 ) );
    EXPECT_NEAR( c.n0, 4.0 * a * a / 2.0 + 4.0 * b * b / 2.0, 1.0e-14 );
    // (sum_j -r w') n~0 / n0^2, -r w' = 1 for the log weight: 8 neighbors.
    EXPECT_NEAR( c.scale, 8.0 * c.n0 / ( ( 4.0 * a + 4.0 * b ) * ( 4.0 * a + 4.0 * b ) ), 1.0e-14 );
}

// The scale makes a uniform compression of the lattice, x -> (1 - e) x, change the source of n~ as much as Eq. 4's
// n changes the paper's: (n~(e) - n~0) / n~0 scale = (n(e) - n0) / n0 to first order in e.
TEST( Lattice, SourceDensityScaleMatchesAUniformCompression )
{
    for ( int dim : { 2, 3 } )
        for ( double re : { 2.1, 2.5, 3.1 } )
            for ( auto kind : { WeightKind::Standard, WeightKind::Logarithmic, WeightKind::KondoKoshizuka } )
            {
                const double e = 1.0e-6;
                const auto plain = latticeConstants( kind, dim, 1.0, re );
                const auto source = sourceDensityConstants( kind, dim, 1.0, re );
                // the compressed lattice seen from re / (1 - e): the same pairs, each at (1 - e) of its distance
                const int m = static_cast<int>( std::ceil( re ) );
                double n = 0.0, ns = 0.0;
                for ( int k = dim == 3 ? -m : 0; k <= ( dim == 3 ? m : 0 ); ++k )
                    for ( int j = -m; j <= m; ++j )
                        for ( int i = -m; i <= m; ++i )
                        {
                            const double q = std::sqrt( double( i * i + j * j + k * k ) );
                            if ( q == 0.0 || q >= re )
                                continue;
                            n += weight( kind, ( 1.0 - e ) * q, re );
                            ns += sourceWeight( kind, ( 1.0 - e ) * q, re );
                        }
                const double dn = ( n - plain.n0 ) / plain.n0, dns = ( ns - source.n0 ) / source.n0 * source.scale;
                EXPECT_GT( dn, 0.0 );
                EXPECT_NEAR( dns, dn, 1.0e-5 * dn ) << dim << "D re = " << re << " " << weightName( kind );
            }
}

template <class ExecutionSpace>
class Density : public ::testing::Test
{
};
TYPED_TEST_SUITE( Density, test::Backends, test::BackendName );

// Eq. 4 by the kernels at an interior lattice particle equals the lattice n0, for each weight, radius and dim.
TYPED_TEST( Density, InteriorOfALatticeIsN0 )
{
    using exec = TypeParam;
    const double l0 = 0.01;
    for ( int dim : { 2, 3 } )
        for ( double re : { 2.0, 4.0 } )
            for ( auto kind : { WeightKind::Standard, WeightKind::Logarithmic, WeightKind::KondoKoshizuka } )
            {
                const int n = 11;
                auto [s, list] = test::withNeighbors<exec>( test::lattice( dim, n, l0 ), dim, n, l0, re );
                const Operator op = makeOperator( kind, dim, l0, re );
                numberDensity( exec(), op, s.x, list, s.density, s.n );
                const auto density = test::toHostView( s.density );
                const int c = n / 2;
                const int centre = dim == 3 ? ( c * n + c ) * n + c : c * n + c;
                EXPECT_NEAR( density( centre ), op.n0, 1.0e-12 * op.n0 )
                    << dim << "D re = " << re << " " << weightName( kind );
                EXPECT_LT( density( 0 ), op.n0 ) << "a corner particle sees fewer neighbors";
                // The compatible source's density there is n~0, by the positions and by numberDensity's weights.
                Kokkos::View<double*, test::Memory<exec>> source( "n~", s.n ), kept( "kept", list.neighbors.extent( 0 ) ),
                    n_kept( "n", s.n ), source_kept( "n~ kept", s.n );
                sourceNumberDensity( exec(), op, s.x, list, source, s.n );
                numberDensity( exec(), op, s.x, list, n_kept, s.n, kept );
                sourceNumberDensity( exec(), op, s.x, list, source_kept, s.n, kept );
                const auto ns = test::toHostView( source );
                const auto nk = test::toHostView( source_kept );
                const double n0_source = sourceDensityConstants( kind, dim, l0, re ).n0;
                EXPECT_NEAR( ns( centre ), n0_source, 1.0e-12 * n0_source ) << dim << "D re = " << re << " " << weightName( kind );
                for ( int i = 0; i < s.n; ++i )
                    ASSERT_NEAR( nk( i ), ns( i ), 1.0e-13 * n0_source ) << "particle " << i;
            }
}
