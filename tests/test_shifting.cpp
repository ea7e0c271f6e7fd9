// Particle shifting (Shifting.hpp): K0 from the lattice makes a displaced particle go back by the fraction A of
// its offset; a perfect lattice does not move; free-surface particles do not move; no shift exceeds the cap.
#include <kmps/Lattice.hpp>
#include <kmps/Shifting.hpp>

#include "Harness.hpp"

#include <cmath>

using namespace kmps;

// The shifting of fraction A at radius rs (in l0), capped at `cap` l0, the free surface where n < 0.97 n0 at rs.
ShiftingParameters shiftingOf( const int dim, const double l0, const double rs, const double A, const double cap = 0.1 )
{
    return { A, shiftingStiffness( dim, l0, rs ), rs * l0, cap * l0, makeOperator( WeightKind::Logarithmic, dim, l0, rs ),
             0.97 };
}

template <class ExecutionSpace>
class Shifting : public ::testing::Test
{
};
TYPED_TEST_SUITE( Shifting, test::Backends, test::BackendName );

TYPED_TEST( Shifting, DisplacedParticleGoesBackByTheFractionA )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    const double l0 = 0.012;
    for ( int dim : { 2, 3 } )
        for ( double rs : { 2.0, 2.5 } )
            for ( int direction : { 0, 1 } ) // along x, and along the diagonal of the lattice
            {
                const int n = 9, c = n / 2;
                auto h = test::lattice( dim, n, l0 );
                const int np = h.size();
                const int i = dim == 3 ? ( c * n + c ) * n + c : c * n + c;
                const double eps = 1.0e-4 * l0;
                double e[3] = { 1.0, 0.0, 0.0 };
                if ( direction == 1 )
                {
                    const double f = 1.0 / std::sqrt( double( dim ) );
                    e[0] = e[1] = f;
                    e[2] = dim == 3 ? f : 0.0;
                }
                for ( int a = 0; a < 3; ++a )
                    h.x[3 * i + a] += eps * e[a];
                auto [s, list] = test::withNeighbors<exec>( h, dim, n, l0, rs );
                const double A = 0.25;
                const ShiftingParameters par = shiftingOf( dim, l0, rs, A );
                Kokkos::View<double* [3], mem> dr( "dr", np );
                shiftParticles( exec(), par, s, list, dr, np );
                const auto d = test::toHostView( dr );
                for ( int a = 0; a < 3; ++a )
                    EXPECT_NEAR( d( i, a ), -A * eps * e[a], 1.0e-3 * A * eps )
                        << dim << "D rs " << rs << " direction " << direction << " axis " << a;
            }
}

TYPED_TEST( Shifting, LatticeStaysSurfaceStaysCapHolds )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    const double l0 = 0.012;
    for ( int dim : { 2, 3 } )
    {
        const int n = 9, c = n / 2;
        auto h = test::lattice( dim, n, l0 );
        const int np = h.size();
        // A particle two cells from the faces (its neighborhood full), pushed by 0.3 l0: its shift is capped.
        const int k = dim == 3 ? ( 2 * n + 2 ) * n + 2 : 2 * n + 2;
        h.x[3 * k] += 0.3 * l0;
        auto [s, list] = test::withNeighbors<exec>( h, dim, n, l0, 2.0 );
        const double cap = 0.05 * l0;
        const ShiftingParameters par = shiftingOf( dim, l0, 2.0, 1.0, cap / l0 );
        Kokkos::View<double* [3], mem> dr( "dr", np );
        // A copy (a host mirror of a host View would be the View itself).
        auto before = Kokkos::create_mirror( Kokkos::HostSpace(), s.x );
        Kokkos::deep_copy( before, s.x );
        shiftParticles( exec(), par, s, list, dr, np );
        const auto d = test::toHostView( dr );
        const auto after = test::toHostView( s.x );
        const int centre = dim == 3 ? ( c * n + c ) * n + c : c * n + c;
        const int face = dim == 3 ? ( ( n - 1 ) * n + c ) * n + c : ( n - 1 ) * n + c; // the top face: n < 0.97 n0
        double len2 = 0.0;
        for ( int a = 0; a < 3; ++a )
        {
            // The centre's neighbors are on the lattice (the pushed particle is out of its reach at rs = 2 l0).
            EXPECT_NEAR( d( centre, a ), 0.0, 1.0e-14 * l0 ) << dim << "D";
            EXPECT_EQ( d( face, a ), 0.0 ) << dim << "D";
            EXPECT_EQ( after( face, a ), before( face, a ) );
            EXPECT_DOUBLE_EQ( after( k, a ), before( k, a ) + d( k, a ) );
            len2 += d( k, a ) * d( k, a );
        }
        EXPECT_NEAR( std::sqrt( len2 ), cap, 1.0e-12 * l0 ) << dim << "D";
    }
}

// The lattice's shear mode: every column of the lattice moved along the vertical by +-e, alternately (the
// displacement of the growing modes of still water, README, Still water). A particle's neighbours then sit in the
// columns moved the other way, and the shift of the centre is -A (K / K0) e, K = sum_j H_j (1 - cos(pi i_j)) the
// lattice sum of Wendland's Hessian H = W'' r^ r^T + (W' / r)(I - r^ r^T) over the neighbours (i_j their column
// offset), its vertical component, summed here by hand (Python, W'' and W' from the kernel's formula): 2D +0.05241
// at rs = 2.0 l0 and -0.09772 at 2.5 l0, 3D +0.06799 and -0.23767. At 2.5 l0 the shift moves the columns further
// from their sites (the tangential W' / r < 0 of each neighbour wins), at 2.0 l0 back.
TYPED_TEST( Shifting, ColumnShearOfTheLatticeBackAtTwoAwayAtTwoAndAHalf )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    const double l0 = 0.012;
    for ( int dim : { 2, 3 } )
        for ( double rs : { 2.0, 2.5 } )
        {
            const double ratio = dim == 2 ? ( rs == 2.0 ? 0.05241 : -0.09772 ) : ( rs == 2.0 ? 0.06799 : -0.23767 );
            const int n = 9, c = n / 2;
            auto h = test::lattice( dim, n, l0 );
            const int np = h.size();
            const double eps = 1.0e-4 * l0;
            const int vertical = dim - 1;
            for ( int i = 0; i < np; ++i )
            {
                const int column = i % n; // x index: the particles are numbered x fastest
                h.x[3 * i + vertical] += ( column % 2 == 0 ? eps : -eps );
            }
            auto [s, list] = test::withNeighbors<exec>( h, dim, n, l0, rs );
            const double A = 0.25;
            const ShiftingParameters par = shiftingOf( dim, l0, rs, A );
            Kokkos::View<double* [3], mem> dr( "dr", np );
            shiftParticles( exec(), par, s, list, dr, np );
            const auto d = test::toHostView( dr );
            const int centre = dim == 3 ? ( c * n + c ) * n + c : c * n + c;
            const double e = c % 2 == 0 ? eps : -eps;
            for ( int a = 0; a < 3; ++a )
                EXPECT_NEAR( d( centre, a ), a == vertical ? -A * ratio * e : 0.0, 1.0e-3 * A * eps )
                    << dim << "D rs " << rs << " axis " << a;
        }
}

// method.shifting_surface = "tangential": a free-surface particle is shifted along the surface only. On the lattice
// the top face's concentration gradient is along the normal, so the face stays where it is (without the projection
// it would move by the capped shift); a face particle moved along the surface by e goes back along it.
TYPED_TEST( Shifting, TangentialSurfaceShiftKeepsTheFaceAndTakesBackAnOffsetAlongIt )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    const double l0 = 0.012;
    for ( int dim : { 2, 3 } )
    {
        const int n = 9, c = n / 2;
        const int face = dim == 3 ? ( ( n - 1 ) * n + c ) * n + c : ( n - 1 ) * n + c; // the top face's middle
        const int other = face + 2;                                                     // two sites along x
        const double eps = 1.0e-3 * l0, A = 0.25;
        auto h = test::lattice( dim, n, l0 );
        const int np = h.size();
        h.x[3 * other] += eps;
        auto [s, list] = test::withNeighbors<exec>( h, dim, n, l0, 2.0 );
        ShiftingParameters par = shiftingOf( dim, l0, 2.0, A );
        par.surface_tangential = true;
        Kokkos::View<double* [3], mem> dr( "dr", np );
        shiftParticles( exec(), par, s, list, dr, np );
        const auto d = test::toHostView( dr );
        for ( int a = 0; a < 3; ++a )
            EXPECT_NEAR( d( face, a ), 0.0, 1.0e-12 * l0 ) << dim << "D axis " << a;
        EXPECT_LT( d( other, 0 ), -0.1 * A * eps ) << dim << "D";
        EXPECT_GT( d( other, 0 ), -2.0 * A * eps ) << dim << "D";
        for ( int a = 1; a < 3; ++a )
            EXPECT_LT( std::abs( d( other, a ) ), 0.05 * std::abs( d( other, 0 ) ) ) << dim << "D axis " << a;
    }
}
