// Stage 3: the PPE source (Eq. 7 and its limits) and the scaled CG against Eigen on the same assembled matrix.
#include <kmps/Density.hpp>
#include <kmps/Geometry.hpp>
#include <kmps/NeighborList.hpp>
#include <kmps/Operators.hpp>
#include <kmps/PressurePoisson.hpp>
#include <kmps/HyprePCG.hpp>
#include <kmps/CoarseSolver.hpp>
#include <kmps/DeflatedCG.hpp>
#include <kmps/ScaledCG.hpp>
#include <kmps/SsorCG.hpp>

#include "Harness.hpp"

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <random>

using namespace kmps;

TEST( Source, ImprovedWithBetaGammaOneIsStandardExactly )
{
    std::mt19937 rng( 3 );
    std::uniform_real_distribution<double> u( 0.8, 1.2 );
    const double n0 = 4.158883083359672;
    for ( int k = 0; k < 1000; ++k )
    {
        const double ns = u( rng ) * n0, nk = u( rng ) * n0, np = u( rng ) * n0, dt = 1.0e-4 * u( rng );
        EXPECT_EQ( improvedSource( ns, nk, np, n0, 1.0, 1.0, dt ), standardSource( ns, n0, dt ) );
    }
}

// The coarse solve by parts (DeflatedCG's iterations): two uncoupled parts, {0, 1, 2} and {3, 4}, and the slab
// {5, 6} between them (a chain 0-1-2-5-6-3-4, numbered as nested dissection numbers it), solved part by part
// equals Eigen's solve of the same factorization.
TEST( CoarseSolve, ByPartsEqualsEigen )
{
    const int k = 7;
    const std::vector<std::pair<int, int>> edges{ { 0, 1 }, { 1, 2 }, { 2, 5 }, { 5, 6 }, { 6, 3 }, { 3, 4 } };
    std::vector<std::vector<std::pair<int, double>>> rows( k );
    for ( int a = 0; a < k; ++a )
        rows[a].push_back( { a, 4.0 + 0.5 * a } );
    for ( const auto& [a, b] : edges )
    {
        rows[a].push_back( { b, -1.0 - 0.1 * ( a + b ) } );
        rows[b].push_back( { a, -1.0 - 0.1 * ( a + b ) } );
    }
    std::vector<int> start{ 0 }, columns;
    std::vector<double> values;
    for ( auto& row : rows )
    {
        std::sort( row.begin(), row.end() );
        for ( const auto& [column, value] : row )
        {
            columns.push_back( column );
            values.push_back( value );
        }
        start.push_back( static_cast<int>( columns.size() ) );
    }
    CoarseSolver coarse;
    ASSERT_TRUE( coarse.factor( k, start, columns, values ) );
    const CoarseFactor f = coarse.factorization();
    ASSERT_EQ( f.k, k );
    const int split[2] = { 3, 5 };
    const std::vector<double> c{ 1.0, -2.0, 0.5, 3.0, -1.0, 2.0, 0.25 };
    std::vector<double> eigen( k ), parts = c, slab0( 2 ), slab1( 2 );
    coarse.solve( c.data(), eigen.data() );
    coarseForwardPart( f, split, 1, parts.data(), slab1.data() ); // the parts in either order
    coarseForwardPart( f, split, 0, parts.data(), slab0.data() );
    coarseSlab( f, split, parts.data(), slab0.data(), slab1.data() );
    coarseBackwardPart( f, split, 1, parts.data() );
    coarseBackwardPart( f, split, 0, parts.data() );
    for ( int a = 0; a < k; ++a )
    {
        EXPECT_NEAR( parts[a], eigen[a], 1.0e-14 * std::abs( eigen[a] ) + 1.0e-15 ) << a;
        double Ae = 0.0; // and it solves E e = c
        for ( int p = start[a]; p < start[a + 1]; ++p )
            Ae += values[p] * parts[columns[p]];
        EXPECT_NEAR( Ae, c[a], 1.0e-13 ) << a;
    }
}

TEST( Source, LimitsOfEq7 )
{
    const double n0 = 22.0, dt = 2.0e-4;
    const double ns = 22.3, nk = 21.9, np = 21.7;
    // A particle that has sat at n0 (n^k = n^{k-1} = n0): every (beta, gamma) gives the standard source.
    for ( double beta : { 0.0, 0.5, 1.0 } )
        for ( double gamma : { 0.0, 0.05, 1.0 } )
            EXPECT_NEAR( improvedSource( ns, n0, n0, n0, beta, gamma, dt ), standardSource( ns, n0, dt ),
                         1.0e-12 * std::abs( standardSource( ns, n0, dt ) ) );
    // beta = 1, gamma = 0: only the change over the prediction, n* - n^k.
    EXPECT_NEAR( improvedSource( ns, nk, np, n0, 1.0, 0.0, dt ), ( ns - nk ) / ( dt * dt * n0 ), 1.0e-6 );
    // beta = gamma = 0: the second difference n* - 2 n^k + n^{k-1}.
    EXPECT_NEAR( improvedSource( ns, nk, np, n0, 0.0, 0.0, dt ), ( ns - 2.0 * nk + np ) / ( dt * dt * n0 ), 1.0e-6 );
    // The paper's (0.5, 0.05), term by term.
    const double expect = ( 0.5 * ( ns - 2.0 * nk + np ) + 0.45 * ( ns - nk ) + 0.05 * ( ns - n0 ) ) / ( dt * dt * n0 );
    EXPECT_NEAR( improvedSource( ns, nk, np, n0, 0.5, 0.05, dt ), expect, 1.0e-9 * std::abs( expect ) );
}

// A case's particles h on the device with their neighbor list at re l0 (the case's box), the log weight's operator
// there and n* of the particles as they stand.
template <class ExecutionSpace>
struct WithDensity
{
    Particles<test::Memory<ExecutionSpace>> s;
    NeighborList<test::Memory<ExecutionSpace>> list;
    Operator op;
    Kokkos::View<double*, test::Memory<ExecutionSpace>> n_star;
};

template <class ExecutionSpace>
WithDensity<ExecutionSpace> withDensity( const Case& c, const HostParticles& h, const int dim, const double re )
{
    using mem = test::Memory<ExecutionSpace>;
    WithDensity<ExecutionSpace> d{ toDevice<mem>( h ), {}, makeOperator( WeightKind::Logarithmic, dim, c.l0, re ), {} };
    NeighborSearch<ExecutionSpace, mem> search( domainBox( c ), dim, re * c.l0 );
    search.build( ExecutionSpace(), d.s.x, d.s.n, d.list );
    d.n_star = Kokkos::View<double*, mem>( "n_star", d.s.n );
    numberDensity( ExecutionSpace(), d.op, d.s.x, d.list, d.n_star, d.s.n );
    return d;
}

template <class ExecutionSpace>
class PressureSolve : public ::testing::Test
{
};
TYPED_TEST_SUITE( PressureSolve, test::Backends, test::BackendName );

// A fluid particle that went through the floor into the dummy layers has only dummies within re: its row would
// be zero (the matrix singular, the scaled CG broken down at its first iteration, as the 3D dam break did at
// t = 0.45 s). Its pressure is zero instead, as at the free surface, and the rest of the system solves.
TYPED_TEST( PressureSolve, AFluidParticleAmongDummiesHasZeroPressure )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    const Case c = test::stillTank( 2, Vec3{ 0.2, 0.2, 0.0 }, Vec3{ 0.2, 0.1, 0.0 }, 0.1 );
    auto h = generateParticles( c );
    // The lowest dummy near the middle of the floor; the first fluid particle goes half a spacing beside and
    // above it, more than re = 2 l0 below the wall layer.
    double lowest = 1e9;
    for ( int i = 0; i < h.size(); ++i )
        lowest = std::min( lowest, h.x[3 * i + 1] );
    int fluid = -1;
    for ( int i = 0; i < h.size() && fluid < 0; ++i )
        if ( h.type[i] == Fluid )
            fluid = i;
    h.x[3 * fluid] = 0.1 + 0.5 * c.l0;
    h.x[3 * fluid + 1] = lowest + 0.5 * c.l0;
    auto s = toDevice<mem>( h );
    NeighborSearch<exec, mem> search( domainBox( c ), 2, 2.0 * c.l0 );
    NeighborList<mem> list;
    search.build( exec(), s.x, s.n, list );
    const Operator op = makeOperator( WeightKind::Logarithmic, 2, c.l0, 2.0 );
    Kokkos::View<double*, mem> n_star( "n_star", s.n );
    numberDensity( exec(), op, s.x, list, n_star, s.n );
    const PressureParameters par{ SourceKind::Improved, 0.5, 0.05, 0.97, 1000.0, 0.0 };
    PressureAssembly<exec, mem> ppe;
    const auto& system = ppe.assemble( exec(), op, par, 1.0e-3, s.x, s.type, list, n_star, n_star, n_star, s.n );
    const auto row_of = test::toHostView( system.row_of );
    const int r = row_of( fluid );
    ASSERT_GE( r, 0 ) << "the particle among dummies has n* >= beta_s n0: an unknown";
    const auto row_map = test::toHostView( system.A.graph.row_map );
    const auto values = test::toHostView( system.A.values );
    const auto b = test::toHostView( system.b );
    EXPECT_EQ( row_map( r + 1 ) - row_map( r ), 1 ) << "no pressure-carrying neighbor: the diagonal alone";
    EXPECT_GT( values( row_map( r ) ), 0.0 );
    EXPECT_EQ( b( r ), 0.0 );
    Kokkos::View<double*, mem> x( "x", system.unknowns );
    ScaledCG<exec, mem> cg( 1.0e-10, 5000 );
    const SolveInfo info = cg.solve( system.A, system.b, x );
    EXPECT_TRUE( info.converged ) << "residual " << info.residual << " after " << info.iterations;
    EXPECT_GT( info.iterations, 5 );
    const auto xh = test::toHostView( x );
    EXPECT_EQ( xh( r ), 0.0 );
}

// A still tank on its lattice at the pressure radius 2.5 l0 (the stabilised preset's): the options beside the
// paper that concern the free surface (README, Still water), against what the lattice gives. n*/n0 of the top
// row and of the row below it are 0.647 and 0.942 in 2D, 0.695 and 0.962 in 3D: beta_s = 0.97 puts the second row
// on the free surface too, 0.9 only the top one. The wall particle level with the top row has the dummies behind
// it, and n*/n0 = 0.897 in 2D, 0.917 in 3D (it rises as the fluid beside it packs: 0.97-0.98 in the 2D tank's
// run): by n* alone it is a pressure unknown at beta_s = 0.85 (here), at 0.9 in 3D, and in 2D once the fluid
// packs. method.wall_surface_distance puts it on the surface with the fluid beside it; the wall particle one row
// lower stays an unknown. Without
// Eq. 7's density term in rows with a surface neighbor, the second row's source is Eq. 7 at gamma = 0, and a
// row deep in the tank keeps the term.
TYPED_TEST( PressureSolve, SurfaceOptionsOnAStillTank )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    for ( int dim : { 2, 3 } )
    {
        const Case c = test::stillTank( dim, dim == 2 ? Vec3{ 0.2, 0.15, 0.0 } : Vec3{ 0.08, 0.08, 0.12 },
                                        dim == 2 ? Vec3{ 0.2, 0.1, 0.0 } : Vec3{ 0.08, 0.08, 0.1 }, 0.05 );
        const auto h = generateParticles( c );
        auto s = toDevice<mem>( h );
        const double re = 2.5;
        NeighborSearch<exec, mem> search( domainBox( c ), dim, re * c.l0 );
        NeighborList<mem> list;
        search.build( exec(), s.x, s.n, list );
        const Operator op = makeOperator( WeightKind::Logarithmic, dim, c.l0, re );
        Kokkos::View<double*, mem> n_star( "n_star", s.n ), n_k( "n_k", s.n );
        numberDensity( exec(), op, s.x, list, n_star, s.n );
        // n^k = n^{k-1} 1 % above n*: every row has a source, and gamma's term differs from the others.
        Kokkos::parallel_for(
            Kokkos::RangePolicy<exec>( 0, s.n ), KOKKOS_LAMBDA( const int i ) { n_k( i ) = 1.01 * n_star( i ); } );
        const auto nh = test::toHostView( n_star );
        const int up = dim - 1;
        const double top = 0.095, mid = 0.5 * c.tank_size[0];
        // The fluid particle of a row nearest the middle, and the wall particle level with it, beside the fluid.
        auto fluidAt = [&]( const double height ) {
            int best = -1;
            for ( int i = 0; i < h.size(); ++i )
                if ( h.type[i] == Fluid && std::abs( h.x[3 * i + up] - height ) < 1e-9 &&
                     ( best < 0 || std::abs( h.x[3 * i] - mid ) + ( dim == 3 ? std::abs( h.x[3 * i + 1] - mid ) : 0.0 ) <
                                       std::abs( h.x[3 * best] - mid ) +
                                           ( dim == 3 ? std::abs( h.x[3 * best + 1] - mid ) : 0.0 ) ) )
                    best = i;
            return best;
        };
        auto wallAt = [&]( const double height ) {
            for ( int i = 0; i < h.size(); ++i )
                if ( h.type[i] == Wall && std::abs( h.x[3 * i + up] - height ) < 1e-9 &&
                     std::abs( h.x[3 * i] + 0.5 * c.l0 ) < 1e-9 &&
                     ( dim == 2 || std::abs( h.x[3 * i + 1] - ( 0.5 * c.l0 + 3 * c.l0 ) ) < 1e-9 ) )
                    return i;
            return -1;
        };
        const int top_fluid = fluidAt( top ), second = fluidAt( top - c.l0 ), deep = fluidAt( top - 5 * c.l0 );
        const int wall_top = wallAt( top ), wall_second = wallAt( top - c.l0 );
        ASSERT_TRUE( top_fluid >= 0 && second >= 0 && deep >= 0 && wall_top >= 0 && wall_second >= 0 ) << dim;
        EXPECT_NEAR( nh( top_fluid ) / op.n0, dim == 2 ? 0.647 : 0.695, 5e-4 ) << dim;
        EXPECT_NEAR( nh( second ) / op.n0, dim == 2 ? 0.942 : 0.962, 5e-4 ) << dim;
        EXPECT_NEAR( nh( wall_top ) / op.n0, dim == 2 ? 0.897 : 0.917, 5e-4 ) << dim;
        for ( const double distance : { 0.0, 1.2 * c.l0 } )
            for ( const bool density_term : { true, false } )
            {
                const PressureParameters par{ SourceKind::Improved, 0.5, 0.05, 0.85, 1000.0, 0.0, distance, density_term };
                PressureAssembly<exec, mem> ppe;
                const double dt = 1.0e-3;
                const auto& system = ppe.assemble( exec(), op, par, dt, s.x, s.type, list, n_star, n_k, n_k, s.n );
                const auto row_of = test::toHostView( system.row_of );
                const auto b = test::toHostView( system.b );
                EXPECT_LT( row_of( top_fluid ), 0 ) << dim;
                ASSERT_GE( row_of( second ), 0 ) << dim << "D: beta_s = 0.85 keeps the second row an unknown";
                ASSERT_GE( row_of( deep ), 0 );
                EXPECT_EQ( row_of( wall_top ) < 0, distance > 0.0 ) << dim << "D, distance " << distance;
                EXPECT_GE( row_of( wall_second ), 0 ) << dim << "D, distance " << distance;
                auto source = [&]( const int i, const double gamma ) {
                    return improvedSource( nh( i ), 1.01 * nh( i ), 1.01 * nh( i ), op.n0, 0.5, gamma, dt );
                };
                EXPECT_DOUBLE_EQ( b( row_of( second ) ), source( second, density_term ? 0.05 : 0.0 ) ) << dim;
                EXPECT_DOUBLE_EQ( b( row_of( deep ) ), source( deep, 0.05 ) ) << dim;
                EXPECT_NE( source( second, 0.05 ), source( second, 0.0 ) );
            }
        // The paper's threshold puts the second row on the surface at this radius.
        const PressureParameters paper{ SourceKind::Improved, 0.5, 0.05, 0.97, 1000.0, 0.0 };
        PressureAssembly<exec, mem> ppe;
        const auto& system = ppe.assemble( exec(), op, paper, 1.0e-3, s.x, s.type, list, n_star, n_k, n_k, s.n );
        EXPECT_LT( test::toHostView( system.row_of )( second ), 0 ) << dim;
        // method.surface_cover (the second criterion): at the paper's threshold the second row is covered by the
        // top row's particle one spacing above it (along its outward normal) and keeps its unknown; the top row,
        // with nothing above it, stays on the surface; a cover radius short of the spacing finds no cover.
        for ( const double cover : { 0.9, 1.5 } )
        {
            PressureParameters covered = paper;
            covered.surface_cover = cover * c.l0;
            PressureAssembly<exec, mem> by_cover;
            const auto& sys = by_cover.assemble( exec(), op, covered, 1.0e-3, s.x, s.type, list, n_star, n_k, n_k, s.n );
            const auto row_of = test::toHostView( sys.row_of );
            EXPECT_EQ( row_of( second ) >= 0, cover > 1.0 ) << dim << "D, cover " << cover;
            EXPECT_LT( row_of( top_fluid ), 0 ) << dim << "D, cover " << cover;
            EXPECT_GE( row_of( deep ), 0 ) << dim << "D, cover " << cover;
        }
    }
}

// A tank at rest under gravity on its lattice (pressure radius 2.5 l0, beta_s = 0.9): with Eq. 6's first-order
// term for rho g in the source (method.laplacian = "hydrostatic"), the hydrostatic field p = rho g (y_top - y),
// zero at the top row, satisfies every row of the PPE to roundoff; with Eq. 6 as it is, the rows whose
// neighborhood is cut do not: the second row below the free surface (its neighbors two rows up are missing) and
// the rows beside the dummies (whom Eq. 6 leaves out). The source is zero here (n* = n^k = n^{k-1}, gamma = 0),
// so that only the Laplacian is tested. Rows beside a free-surface particle above the top row (a wall particle
// above the water: p = 0 where the linear field is negative) are left out. With the surface pressure
// (method.surface_pressure = "hydrostatic") the top row's particles carry rho g l0/2 (the half spacing of water
// above their centres; at the side walls too, whose walls above the water lean the normal of the weights: the
// normal has no component into a side wall) and the field p = rho g (y_top + l0/2 - y) solves the rows too.
// With method.dry_wall_pressure = "hydrostatic" the rows beside the wall particles without an unknown are
// solved too, wherever those walls have free-surface fluid within re (their extrapolation is then the field's).
// method.source_reference = "water" (not in the paper): the source's reference n~0 taken from the water as
// n0 sum n~*_i / sum n*_i over the fluid rows without a free-surface neighbor within re. On the tank's lattice it
// is the lattice's n~0 (so rest stays a solution); with the fluid jittered by up to 0.15 l0 it is the brute-force
// sum over the same rows, and larger than the lattice's: at the same n, a disordered packing has the larger n~
// (w~ is the more singular weight; measured 1.019 in 2D, 1.012 in 3D), which is why the lattice's n~0 spreads the
// dam break's water.
TYPED_TEST( PressureSolve, WaterReferenceDensity )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    for ( const int dim : { 2, 3 } )
    {
        const Case c = test::stillTank( dim, dim == 2 ? Vec3{ 0.2, 0.15, 0.0 } : Vec3{ 0.12, 0.12, 0.12 },
                                        dim == 2 ? Vec3{ 0.2, 0.1, 0.0 } : Vec3{ 0.12, 0.12, 0.1 }, 0.05 );
        const double re = 2.5;
        const auto lattice = sourceDensityConstants( WeightKind::Logarithmic, dim, c.l0, re );
        auto h = generateParticles( c );
        for ( const bool jitter : { false, true } )
        {
            if ( jitter )
                test::jitterFluid( h, dim, 0.15 * c.l0, 7 );
            const auto [s, list, op, n_star] = withDensity<exec>( c, h, dim, re );
            Kokkos::View<double*, mem> tilde( "tilde", s.n );
            sourceNumberDensity( exec(), op, s.x, list, tilde, s.n );
            PressureParameters par{ SourceKind::Improved, 0.5, 0.05, 0.9, c.density, 0.0 };
            par.source_n0 = lattice.n0;
            par.source_scale = lattice.scale;
            par.source_reference_water = true;
            PressureAssembly<exec, mem> ppe;
            const auto& system =
                ppe.assemble( exec(), op, par, 1.0e-3, s.x, s.type, list, n_star, n_star, n_star, s.n, {}, tilde );
            const double water = system.source_n0;
            // The same sum on the host.
            const auto row_of = test::toHostView( system.row_of );
            const auto offsets = test::toHostView( list.offsets );
            const auto neighbors = test::toHostView( list.neighbors );
            const auto nh = test::toHostView( n_star );
            const auto th = test::toHostView( tilde );
            double sum_tilde = 0.0, sum_n = 0.0;
            int interior = 0;
            for ( int i = 0; i < h.size(); ++i )
            {
                if ( h.type[i] != Fluid || row_of( i ) < 0 )
                    continue;
                bool inside = true;
                for ( int k = offsets( i ); k < offsets( i + 1 ); ++k )
                {
                    const int j = neighbors( k );
                    double r2 = 0.0;
                    for ( int a = 0; a < 3; ++a )
                        r2 += ( h.x[3 * j + a] - h.x[3 * i + a] ) * ( h.x[3 * j + a] - h.x[3 * i + a] );
                    if ( r2 < op.re * op.re && h.type[j] != Dummy && row_of( j ) < 0 )
                        inside = false;
                }
                if ( inside )
                {
                    sum_tilde += th( i );
                    sum_n += nh( i );
                    ++interior;
                }
            }
            ASSERT_GT( interior, dim == 2 ? 40 : 100 );
            const double expect = op.n0 * sum_tilde / sum_n;
            EXPECT_NEAR( water, expect, 1.0e-12 * expect ) << dim << "D, jitter " << jitter;
            if ( !jitter )
                EXPECT_NEAR( water, lattice.n0, 1.0e-12 * lattice.n0 ) << dim << "D: the lattice's n~0";
            else
                EXPECT_GT( water / lattice.n0, 1.005 )
                    << dim << "D: n~ / n of the jittered water against the lattice's, " << water / lattice.n0 << " ("
                    << interior << " rows)";
        }
    }
}

// method.compressibility (alpha, MPS-Basic's form) adds alpha / dt^2 to the diagonal of every row;
// method.compressibility_walls = false to the fluid's rows only: the wall rows are then the incompressible ones to
// the bit, the fluid rows the same as with alpha on every row, and the off-diagonals and sources never change.
TYPED_TEST( PressureSolve, CompressibilityOnTheFluidRowsOnly )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    const Case c = test::stillTank( 2, Vec3{ 0.2, 0.15, 0.0 }, Vec3{ 0.2, 0.1, 0.0 }, 0.05 );
    const auto h = generateParticles( c );
    const auto d = withDensity<exec>( c, h, 2, 2.5 ); // (no structured binding: the lambda below captures it)
    const double dt = 1.0e-3, alpha = 1.0e-7;
    struct Rows
    {
        std::vector<int> row_map, entries, particle;
        std::vector<double> values, b;
    };
    auto assemble = [&]( const double compressibility, const bool walls ) {
        PressureParameters par{ SourceKind::Improved, 0.5, 0.05, 0.9, c.density, compressibility };
        par.compressibility_walls = walls;
        PressureAssembly<exec, mem> ppe;
        const auto& system =
            ppe.assemble( exec(), d.op, par, dt, d.s.x, d.s.type, d.list, d.n_star, d.n_star, d.n_star, d.s.n );
        auto copy = [&]( const auto& v ) {
            const auto m = test::toHostView( v );
            using value = typename std::decay_t<decltype( m )>::non_const_value_type;
            return std::vector<value>( m.data(), m.data() + m.extent( 0 ) );
        };
        Rows rows{ copy( system.A.graph.row_map ), copy( system.A.graph.entries ), {}, copy( system.A.values ),
                   copy( system.b ) };
        rows.particle = copy( Kokkos::subview( system.particle_of, Kokkos::make_pair( 0, system.unknowns ) ) );
        return rows;
    };
    const Rows none = assemble( 0.0, true ), all = assemble( alpha, true ), fluid = assemble( alpha, false );
    ASSERT_EQ( none.row_map, all.row_map );
    ASSERT_EQ( none.row_map, fluid.row_map );
    EXPECT_EQ( none.entries, fluid.entries );
    EXPECT_EQ( none.b, all.b );
    EXPECT_EQ( none.b, fluid.b );
    int fluid_rows = 0, wall_rows = 0;
    for ( std::size_t r = 0; r + 1 < none.row_map.size(); ++r )
    {
        const bool is_fluid = h.type[none.particle[r]] == Fluid;
        ( is_fluid ? fluid_rows : wall_rows ) += 1;
        for ( int k = none.row_map[r]; k < none.row_map[r + 1]; ++k )
        {
            const bool diagonal = k == none.row_map[r]; // the diagonal first
            EXPECT_EQ( all.values[k], diagonal ? none.values[k] + alpha / ( dt * dt ) : none.values[k] ) << r;
            EXPECT_EQ( fluid.values[k], diagonal && is_fluid ? all.values[k] : none.values[k] ) << r;
        }
    }
    EXPECT_GT( fluid_rows, 50 );
    EXPECT_GT( wall_rows, 20 );
}

TYPED_TEST( PressureSolve, HydrostaticLaplacianMakesRestAnExactSolution )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    for ( int dim : { 2, 3 } )
    {
        Case c = test::stillTank( dim, dim == 2 ? Vec3{ 0.2, 0.15, 0.0 } : Vec3{ 0.12, 0.12, 0.12 },
                                  dim == 2 ? Vec3{ 0.2, 0.1, 0.0 } : Vec3{ 0.12, 0.12, 0.1 }, 0.05 );
        const int up = dim - 1;
        c.gravity = Vec3{ 0.0, 0.0, 0.0 };
        c.gravity[up] = -9.81;
        const auto h = generateParticles( c );
        auto s = toDevice<mem>( h );
        const double re = 2.5;
        NeighborSearch<exec, mem> search( domainBox( c ), dim, re * c.l0 );
        NeighborList<mem> list;
        search.build( exec(), s.x, s.n, list );
        const Operator op = makeOperator( WeightKind::Logarithmic, dim, c.l0, re );
        Kokkos::View<double*, mem> n_star( "n_star", s.n );
        numberDensity( exec(), op, s.x, list, n_star, s.n );
        const auto offsets = test::toHostView( list.offsets );
        const auto neighbors = test::toHostView( list.neighbors );
        double y_top = -1e9;
        for ( int i = 0; i < h.size(); ++i )
            if ( h.type[i] == Fluid )
                y_top = std::max( y_top, h.x[3 * i + up] );
        const double mid = 0.5 * c.tank_size[0];
        int second = -1; // the second row's particle nearest the middle
        auto off = [&]( const int i ) {
            return std::abs( h.x[3 * i] - mid ) + ( dim == 3 ? std::abs( h.x[3 * i + 1] - mid ) : 0.0 );
        };
        for ( int i = 0; i < h.size(); ++i )
            if ( h.type[i] == Fluid && std::abs( h.x[3 * i + up] - ( y_top - c.l0 ) ) < 1e-9 &&
                 ( second < 0 || off( i ) < off( second ) ) )
                second = i;
        ASSERT_GE( second, 0 );
        int top_middle = -1; // the top row's particle nearest the middle
        for ( int i = 0; i < h.size(); ++i )
            if ( h.type[i] == Fluid && std::abs( h.x[3 * i + up] - y_top ) < 1e-9 &&
                 ( top_middle < 0 || off( i ) < off( top_middle ) ) )
                top_middle = i;
        // Eq. 6; hydrostatic; hydrostatic with the surface pressure; and with the dry walls' extrapolation
        for ( const int variant : { 0, 1, 2, 3 } )
        {
            const bool hydrostatic = variant > 0, surface = variant >= 2, dry_walls = variant == 3;
            PressureParameters par{ SourceKind::Improved, 0.5, 0.0, 0.9, c.density, 0.0 };
            if ( hydrostatic )
                for ( int a = 0; a < dim; ++a )
                    par.hydrostatic_gradient[a] = c.density * c.gravity[a];
            if ( surface )
                for ( int a = 0; a < dim; ++a )
                    par.surface_head[a] = 0.5 * c.l0 * c.density * c.gravity[a];
            par.dry_wall_hydrostatic = dry_walls;
            PressureAssembly<exec, mem> ppe;
            const auto& system = ppe.assemble( exec(), op, par, 1.0e-3, s.x, s.type, list, n_star, n_star, n_star, s.n );
            const auto row_of = test::toHostView( system.row_of );
            const auto particle_of = test::toHostView( system.particle_of );
            const auto row_map = test::toHostView( system.A.graph.row_map );
            const auto entries = test::toHostView( system.A.graph.entries );
            const auto values = test::toHostView( system.A.values );
            const auto b = test::toHostView( system.b );
            const double level = y_top + ( surface ? 0.5 * c.l0 : 0.0 ), rho_g_l0 = c.density * 9.81 * c.l0;
            auto p = [&]( const int i ) { return c.density * 9.81 * ( level - h.x[3 * i + up] ); };
            // With the dry walls' extrapolation a wall particle without an unknown (above the water; in 2D also the
            // one at the waterline) within re of a free-surface fluid particle carries the linear field's value in
            // the rows (negative above the water); one beyond re of them keeps p = 0.
            auto extrapolated = [&]( const int j ) {
                if ( !dry_walls || h.type[j] != Wall )
                    return false;
                for ( int k = offsets( j ); k < offsets( j + 1 ); ++k )
                {
                    const int q = neighbors( k );
                    double r2 = 0.0;
                    for ( int a = 0; a < 3; ++a )
                        r2 += ( h.x[3 * q + a] - h.x[3 * j + a] ) * ( h.x[3 * q + a] - h.x[3 * j + a] );
                    if ( h.type[q] == Fluid && row_of( q ) < 0 && r2 < re * re * c.l0 * c.l0 )
                        return true;
                }
                return false;
            };
            ASSERT_EQ( system.surface_p.extent( 0 ) > 0, surface );
            std::vector<double> surface_p( h.size(), 0.0 );
            if ( surface )
            {
                const auto sp = test::toHostView( system.surface_p );
                for ( int i = 0; i < h.size(); ++i )
                    surface_p[i] = sp( i );
                int top_row = 0;
                for ( int i = 0; i < h.size(); ++i )
                    if ( h.type[i] == Fluid && row_of( i ) < 0 )
                    {
                        ++top_row;
                        EXPECT_NEAR( h.x[3 * i + up], y_top, 1e-12 ) << dim << "D: only the top row is on the surface";
                        EXPECT_NEAR( surface_p[i], 0.5 * rho_g_l0, 1e-12 * rho_g_l0 )
                            << dim << "D: the top row carries the half spacing, at the side walls too";
                    }
                    else if ( extrapolated( i ) && row_of( i ) < 0 )
                        EXPECT_NEAR( surface_p[i], p( i ), 1e-9 * rho_g_l0 )
                            << dim << "D: a wall without an unknown carries the field's extrapolation";
                    else
                        EXPECT_EQ( surface_p[i], 0.0 );
                EXPECT_GT( top_row, 0 );
                EXPECT_NEAR( surface_p[top_middle], 0.5 * rho_g_l0, 1e-12 * rho_g_l0 ) << dim << "D";
            }
            double worst = 0.0, second_row = -1.0;
            int checked = 0, beside_dry_walls = 0;
            for ( int r = 0; r < system.unknowns; ++r )
            {
                const int i = particle_of( r );
                bool consistent = true, dry_neighbor = false;
                for ( int k = offsets( i ); k < offsets( i + 1 ); ++k )
                {
                    const int j = neighbors( k );
                    double r2 = 0.0;
                    for ( int a = 0; a < 3; ++a )
                        r2 += ( h.x[3 * j + a] - h.x[3 * i + a] ) * ( h.x[3 * j + a] - h.x[3 * i + a] );
                    if ( j == i || !( r2 < re * re * c.l0 * c.l0 ) )
                        continue;
                    // A known neighbor whose value is not the linear field's: above the water, or a leaning corner.
                    const bool known = h.type[j] != Dummy && row_of( j ) < 0;
                    const bool dry = known && h.type[j] == Wall; // a wall particle without an unknown
                    dry_neighbor = dry_neighbor || dry;
                    if ( dry && dry_walls )
                        consistent = consistent && extrapolated( j );
                    else
                        consistent = consistent && !( known && ( h.x[3 * j + up] > y_top + 1e-9 ||
                                                                 std::abs( surface_p[j] - ( surface ? p( j ) : 0.0 ) ) >
                                                                     1e-9 * rho_g_l0 ) );
                }
                if ( !consistent )
                    continue;
                beside_dry_walls += dry_neighbor;
                // A row holds the unknowns; the known neighbors' values are in b (zero but for the surface pressure).
                double residual = -b( r );
                for ( int k = row_map( r ); k < row_map( r + 1 ); ++k )
                    residual += values( k ) * p( particle_of( entries( k ) ) );
                // Against one term of the row: the diagonal times rho g l0.
                const double relative = std::abs( residual ) / ( values( row_map( r ) ) * c.density * 9.81 * c.l0 );
                worst = std::max( worst, relative );
                if ( i == second )
                    second_row = relative;
                ++checked;
            }
            EXPECT_GT( checked, system.unknowns / 2 ) << dim;
            if ( dry_walls )
                EXPECT_GT( beside_dry_walls, 0 ) << dim << "D: rows beside the walls without an unknown are checked";
            ASSERT_GE( second_row, 0.0 ) << dim << "D: the second row's middle particle is checked";
            if ( hydrostatic )
                EXPECT_LT( worst, 1e-12 ) << dim << "D, variant " << variant;
            else
                EXPECT_GT( second_row, 1e-2 ) << dim << "D: Eq. 6 of a linear field where the surface cuts the row";
        }
    }
}

// A still-water tank with jittered fluid: surface particles, walls and dummies all occur.
TYPED_TEST( PressureSolve, ScaledCGMatchesEigenOnTheSameMatrix )
{
    using exec = TypeParam;
    using mem = test::Memory<exec>;
    for ( int dim : { 2, 3 } )
    {
        const Case c = test::stillTank( dim, dim == 2 ? Vec3{ 0.3, 0.3, 0.0 } : Vec3{ 0.12, 0.12, 0.15 },
                                        dim == 2 ? Vec3{ 0.3, 0.2, 0.0 } : Vec3{ 0.12, 0.12, 0.1 }, 0.1 );
        auto h = generateParticles( c );
        test::jitterFluid( h, dim, 0.08 * c.l0, 11 );
        auto s = toDevice<mem>( h );
        NeighborSearch<exec, mem> search( domainBox( c ), dim, 2.0 * c.l0 );
        NeighborList<mem> list;
        search.build( exec(), s.x, s.n, list );
        const Operator op = makeOperator( WeightKind::Logarithmic, dim, c.l0, 2.0 );
        Kokkos::View<double*, mem> n_star( "n_star", s.n );
        numberDensity( exec(), op, s.x, list, n_star, s.n );
        const PressureParameters par{ SourceKind::Standard, 1.0, 1.0, 0.97, 1000.0, 1.0e-9 };
        const double dt = 1.0e-3;
        PressureAssembly<exec, mem> ppe;
        const auto& system = ppe.assemble( exec(), op, par, dt, s.x, s.type, list, n_star, n_star, n_star, s.n );
        const int m = system.unknowns;

        // The weights kept by the number density (as the solver passes them) give the same matrix, to the bit,
        // as the assembly's own, also on a list with a skin (pairs beyond re).
        {
            NeighborSearch<exec, mem> skin_search( domainBox( c ), dim, 2.3 * c.l0 );
            NeighborList<mem> skin_list;
            skin_search.build( exec(), s.x, s.n, skin_list );
            Kokkos::View<double*, mem> n_skin( "n_skin", s.n ), weights( "weights", skin_list.neighbors.extent( 0 ) );
            numberDensity( exec(), op, s.x, skin_list, n_skin, s.n, weights );
            PressureAssembly<exec, mem> computed, stored;
            const auto& a = computed.assemble( exec(), op, par, dt, s.x, s.type, skin_list, n_skin, n_skin, n_skin, s.n );
            const auto& w = stored.assemble( exec(), op, par, dt, s.x, s.type, skin_list, n_skin, n_skin, n_skin, s.n,
                                             weights );
            ASSERT_EQ( a.unknowns, w.unknowns );
            ASSERT_GT( a.unknowns, 100 );
            const int u = a.unknowns;
            const auto ra = test::toHostView( a.A.graph.row_map ), rw = test::toHostView( w.A.graph.row_map );
            const auto ea = test::toHostView( a.A.graph.entries ), ew = test::toHostView( w.A.graph.entries );
            const auto va = test::toHostView( a.A.values ), vw = test::toHostView( w.A.values );
            const auto ba = test::toHostView( a.b ), bw = test::toHostView( w.b );
            for ( int r = 0; r <= u; ++r )
                ASSERT_EQ( ra( r ), rw( r ) ) << "row " << r;
            for ( int k = 0; k < ra( u ); ++k )
            {
                ASSERT_EQ( ea( k ), ew( k ) ) << "entry " << k;
                ASSERT_EQ( va( k ), vw( k ) ) << "entry " << k;
            }
            for ( int r = 0; r < u; ++r )
                ASSERT_EQ( ba( r ), bw( r ) ) << "row " << r;

            // And the same weights give Eq. 5's gradient to the bit (plain and corrected, with the local minimum
            // as the correction stage takes it), on a pressure field with walls and dummies in the rows.
            Kokkos::View<double*, mem> phi( "phi", s.n );
            const auto x = s.x;
            Kokkos::parallel_for(
                Kokkos::RangePolicy<exec>( 0, s.n ), KOKKOS_LAMBDA( const int i ) {
                    phi( i ) = 1000.0 * ( 0.3 - x( i, dim - 1 ) ) + 50.0 * x( i, 0 ) * x( i, 0 );
                } );
            for ( const bool corrected : { false, true } )
            {
                Kokkos::View<double* [3], mem> g_computed( "g_computed", s.n ), g_kept( "g_kept", s.n );
                gradient( exec(), op, s.x, s.type, skin_list, phi, true, g_computed, s.n, corrected, a.row_of );
                gradient( exec(), op, s.x, s.type, skin_list, phi, true, g_kept, s.n, corrected, a.row_of, weights );
                const auto gc = test::toHostView( g_computed ), gk = test::toHostView( g_kept );
                double largest = 0.0;
                for ( int i = 0; i < s.n; ++i )
                    for ( int d = 0; d < 3; ++d )
                    {
                        ASSERT_EQ( gc( i, d ), gk( i, d ) ) << "particle " << i << " axis " << d;
                        largest = std::max( largest, std::abs( gc( i, d ) ) );
                    }
                EXPECT_GT( largest, 100.0 ); // a gradient was computed at all
            }
        }

        // One row per unknown: the particles that carry a pressure (not dummy) and are not on the surface.
        const auto nh = test::toHostView( n_star );
        const auto row_of = test::toHostView( system.row_of );
        int expected_unknowns = 0;
        for ( int i = 0; i < s.n; ++i )
        {
            const bool unknown = h.type[i] != Dummy && nh( i ) >= 0.97 * op.n0;
            EXPECT_EQ( row_of( i ) >= 0, unknown ) << "particle " << i;
            if ( unknown )
            {
                EXPECT_EQ( row_of( i ), expected_unknowns ) << "compact numbering in particle order";
                ++expected_unknowns;
            }
        }
        EXPECT_EQ( m, expected_unknowns );
        EXPECT_GT( m, 100 );
        EXPECT_LT( m, s.n );

        // The same matrix into Eigen.
        const auto row_map = test::toHostView( system.A.graph.row_map );
        const auto entries = test::toHostView( system.A.graph.entries );
        const auto values = test::toHostView( system.A.values );
        const auto b = test::toHostView( system.b );
        std::vector<Eigen::Triplet<double>> triplets;
        for ( int i = 0; i < m; ++i )
        {
            ASSERT_EQ( entries( row_map( i ) ), i ) << "the diagonal first, row " << i;
            std::vector<int> columns;
            for ( int k = row_map( i ); k < row_map( i + 1 ); ++k )
            {
                triplets.emplace_back( i, entries( k ), values( k ) );
                columns.push_back( entries( k ) );
                EXPECT_NE( values( k ), 0.0 ) << "no stored zeros, row " << i;
            }
            std::sort( columns.begin(), columns.end() );
            ASSERT_TRUE( std::adjacent_find( columns.begin(), columns.end() ) == columns.end() ) << "row " << i;
        }
        Eigen::SparseMatrix<double> A( m, m );
        A.setFromTriplets( triplets.begin(), triplets.end() );
        const Eigen::SparseMatrix<double> At = A.transpose();
        EXPECT_LT( ( A - At ).norm(), 1.0e-12 * A.norm() ) << "symmetric";
        Eigen::VectorXd rhs( m );
        for ( int i = 0; i < m; ++i )
            rhs( i ) = b( i );
        Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> eigen;
        eigen.setTolerance( 1.0e-14 );
        eigen.setMaxIterations( 20000 );
        eigen.compute( A );
        const Eigen::VectorXd reference = eigen.solve( rhs );
        ASSERT_EQ( eigen.info(), Eigen::Success );

        // The single-launch CG's product by slices of 8 rows is the CRS product to the bit, p.Ap included (row
        // order within each part), for teams of 1, 2, 3 and 5 threads (parts whose rows are not a multiple of 8,
        // an empty last part).
        {
            Kokkos::View<double*, mem> pv( "pv", m ), q_rows( "q_rows", m ), q_slices( "q_slices", m );
            Kokkos::parallel_for(
                Kokkos::RangePolicy<exec>( 0, m ), KOKKOS_LAMBDA( const int i ) { pv( i ) = 1.0 + 0.37 * ( i % 11 ); } );
            const CrsRows<decltype( system.A.graph.row_map ), decltype( system.A.graph.entries ),
                          decltype( system.A.values )>
                crs{ system.A.graph.row_map, system.A.graph.entries, system.A.values };
            for ( const int parts : { 1, 2, 3, 5 } )
            {
                ScaledCG<exec, mem> cg( 1.0e-8, 100 );
                cg.sliceRows( exec(), system.A, parts );
                const SlicedRows<mem> sliced = cg.slicedRows();
                ASSERT_EQ( sliced.parts, parts );
                Kokkos::View<double*, mem> dots_rows( "dots_rows", parts ), dots_slices( "dots_slices", parts );
                const int per = sliced.rows_per_part, slices_per_part = sliced.slices_per_part;
                const int rows = m;
                Kokkos::parallel_for(
                    Kokkos::RangePolicy<exec>( 0, parts ), KOKKOS_LAMBDA( const int t ) {
                        double by_rows = 0.0, by_slices = 0.0;
                        for ( int i = t * per; i < ( t + 1 ) * per && i < rows; ++i )
                            by_rows += cgProductRow( crs, pv, q_rows, i );
                        for ( int c = t * slices_per_part; c < ( t + 1 ) * slices_per_part; ++c )
                            cgProductSlice( sliced, pv, q_slices, c, by_slices );
                        dots_rows( t ) = by_rows;
                        dots_slices( t ) = by_slices;
                    } );
                const auto qr = test::toHostView( q_rows ), qs = test::toHostView( q_slices );
                const auto dr = test::toHostView( dots_rows ), ds = test::toHostView( dots_slices );
                for ( int i = 0; i < m; ++i )
                    ASSERT_EQ( qr( i ), qs( i ) ) << dim << "D, " << parts << " parts, row " << i;
                for ( int t = 0; t < parts; ++t )
                    ASSERT_EQ( dr( t ), ds( t ) ) << dim << "D, " << parts << " parts, part " << t;
                EXPECT_NE( qr( m / 2 ), 0.0 );
            }
        }

        // Renumbered by layer (here layers that scatter the rows: (7 i) mod 5), the slices hold row i of A as row
        // newOfOld()( i ), its columns renumbered alike: the product in the new numbering is the CRS product to the
        // bit, row by row, and the new numbering runs through the layers in order, each layer's rows in row order.
        Kokkos::View<int*, mem> row_layers( "row_layers", m );
        Kokkos::parallel_for(
            Kokkos::RangePolicy<exec>( 0, m ), KOKKOS_LAMBDA( const int i ) { row_layers( i ) = ( 7 * i ) % 5; } );
        if constexpr ( Kokkos::SpaceAccessibility<Kokkos::HostSpace, typename mem::memory_space>::accessible )
        {
            Kokkos::View<double*, mem> pv( "pv", m ), pn( "pn", m ), q_rows( "q_rows", m ), q_new( "q_new", m );
            Kokkos::parallel_for(
                Kokkos::RangePolicy<exec>( 0, m ), KOKKOS_LAMBDA( const int i ) { pv( i ) = 1.0 + 0.37 * ( i % 11 ); } );
            const CrsRows<decltype( system.A.graph.row_map ), decltype( system.A.graph.entries ),
                          decltype( system.A.values )>
                crs{ system.A.graph.row_map, system.A.graph.entries, system.A.values };
            for ( const int parts : { 2, 3 } )
            {
                ScaledCG<exec, mem> cg( 1.0e-8, 100 );
                cg.renumberByLayer( row_layers );
                cg.sliceRows( exec(), system.A, parts, true );
                const SlicedRows<mem> sliced = cg.slicedRows();
                const auto new_of_old = cg.newOfOld();
                const int slices = parts * sliced.slices_per_part;
                Kokkos::parallel_for(
                    Kokkos::RangePolicy<exec>( 0, m ), KOKKOS_LAMBDA( const int i ) {
                        pn( new_of_old( i ) ) = pv( i );
                        cgProductRow( crs, pv, q_rows, i );
                    } );
                Kokkos::parallel_for(
                    Kokkos::RangePolicy<exec>( 0, slices ), KOKKOS_LAMBDA( const int c ) {
                        double unused = 0.0;
                        cgProductSlice( sliced, pn, q_new, c, unused );
                    } );
                Kokkos::fence();
                std::vector<int> old_of_new( m, -1 );
                for ( int i = 0; i < m; ++i )
                {
                    ASSERT_GE( new_of_old( i ), 0 );
                    ASSERT_LT( new_of_old( i ), m );
                    ASSERT_EQ( old_of_new[new_of_old( i )], -1 ) << "a permutation";
                    old_of_new[new_of_old( i )] = i;
                    ASSERT_EQ( q_new( new_of_old( i ) ), q_rows( i ) ) << dim << "D, " << parts << " parts, row " << i;
                }
                for ( int k = 1; k < m; ++k )
                {
                    const int a = old_of_new[k - 1], b = old_of_new[k];
                    ASSERT_TRUE( row_layers( a ) < row_layers( b ) || ( row_layers( a ) == row_layers( b ) && a < b ) )
                        << "position " << k;
                }
            }
        }

        // Both implementations of the scaled CG, from a zero and from a warm start.
        for ( auto kernels : { CGKernels::SingleLaunch, CGKernels::ThreeKernel, CGKernels::KokkosKernels } )
            for ( double start : { 0.0, 1000.0 } )
            {
                Kokkos::View<double*, mem> p( "p", m );
                Kokkos::deep_copy( p, start );
                ScaledCG<exec, mem> cg( 1.0e-12, 5000, kernels );
                const SolveInfo info = cg.solve( system.A, system.b, p );
                EXPECT_TRUE( info.converged ) << info.residual;
                EXPECT_GT( info.iterations, 5 );
                const auto ph = test::toHostView( p );
                double diff = 0.0, norm = 0.0, pmax = 0.0;
                for ( int i = 0; i < m; ++i )
                {
                    diff += ( ph( i ) - reference( i ) ) * ( ph( i ) - reference( i ) );
                    norm += reference( i ) * reference( i );
                    pmax = std::max( pmax, reference( i ) );
                }
                EXPECT_LT( std::sqrt( diff / norm ), 1.0e-8 ) << dim << "D " << cgKernelsName( kernels );
                EXPECT_GT( pmax, 0.0 ) << "a non-trivial solution";
            }

        // The single-launch CG with its rows renumbered by layer (where its team has several threads): the same
        // solution, in A's numbering.
        for ( double start : { 0.0, 1000.0 } )
        {
            Kokkos::View<double*, mem> p( "p", m );
            Kokkos::deep_copy( p, start );
            ScaledCG<exec, mem> cg( 1.0e-12, 5000, CGKernels::SingleLaunch );
            const SolveInfo info = cg.solve( system.A, system.b, p, row_layers );
            EXPECT_TRUE( info.converged ) << info.residual;
            const auto ph = test::toHostView( p );
            double diff = 0.0, norm = 0.0;
            for ( int i = 0; i < m; ++i )
            {
                diff += ( ph( i ) - reference( i ) ) * ( ph( i ) - reference( i ) );
                norm += reference( i ) * reference( i );
            }
            EXPECT_LT( std::sqrt( diff / norm ), 1.0e-8 ) << dim << "D, renumbered by layer, "
                                                         << ScaledCG<exec, mem>::teamSize( exec() ) << " threads";
        }

        // A solution of the options beside the scaled CG: Eigen's to 1e-8, and its true residual ||b - A x|| / ||b||
        // (not the one the iteration kept) below 1e-11 for their tolerance of 1e-12.
        const auto expectSolution = [&]( const Kokkos::View<double*, mem>& p, const std::string& what ) {
            const auto ph = test::toHostView( p );
            Eigen::VectorXd xe( m );
            double diff = 0.0, norm = 0.0;
            for ( int i = 0; i < m; ++i )
            {
                xe( i ) = ph( i );
                diff += ( ph( i ) - reference( i ) ) * ( ph( i ) - reference( i ) );
                norm += reference( i ) * reference( i );
            }
            EXPECT_LT( std::sqrt( diff / norm ), 1.0e-8 ) << what;
            EXPECT_LT( ( rhs - A * xe ).norm() / rhs.norm(), 1.0e-11 ) << what << ": the true residual";
        };

        // The CG preconditioned by block SSOR (Eisenstat's form): the same solution, its stopping residual the true
        // ||b - A x|| / ||b||, fewer iterations than the scaled CG; its rows grouped as the sweeps need them.
        int scg_iterations = 0;
        {
            Kokkos::View<double*, mem> p( "p", m );
            ScaledCG<exec, mem> cg( 1.0e-12, 5000 );
            scg_iterations = cg.solve( system.A, system.b, p ).iterations;
        }
        for ( auto kernels : { CGKernels::SingleLaunch, CGKernels::ThreeKernel } )
            for ( const int blocks : { 1, 3, 7 } )
                for ( const double omega : { 1.0, 1.7 } )
                    for ( double start : { 0.0, 1000.0 } )
                    {
                        Kokkos::View<double*, mem> p( "p", m );
                        Kokkos::deep_copy( p, start );
                        SsorCG<exec, mem> cg( 1.0e-12, 5000, omega, blocks, kernels );
                        const SolveInfo info = cg.solve( system.A, system.b, p );
                        const std::string what = std::to_string( dim ) + "D " + cgKernelsName( cg.kernels() ) + ", " +
                                                 std::to_string( blocks ) + " blocks, omega " + std::to_string( omega );
                        EXPECT_TRUE( info.converged ) << what << ": " << info.residual;
                        EXPECT_GT( info.iterations, 3 ) << what;
                        EXPECT_LT( info.iterations, scg_iterations ) << what;
                        expectSolution( p, what );

                        const SsorRows<mem> rows = cg.rows();
                        ASSERT_EQ( rows.blocks, blocks );
                        const auto lower = test::toHostView( rows.lower_end ), upper = test::toHostView( rows.upper_end );
                        const auto columns = test::toHostView( rows.columns );
                        const auto vals = test::toHostView( rows.values );
                        for ( int i = 0; i < m; ++i )
                        {
                            const int blk = i / rows.rows_per_block;
                            const int first = blk * rows.rows_per_block,
                                      last = std::min( m, first + rows.rows_per_block );
                            ASSERT_EQ( columns( row_map( i ) ), i ) << what << ", row " << i;
                            double sum = vals( row_map( i ) );
                            for ( int k = row_map( i ) + 1; k < row_map( i + 1 ); ++k )
                            {
                                const int j = columns( k );
                                sum += vals( k );
                                if ( k < lower( i ) )
                                    ASSERT_TRUE( j >= first && j < i && ( k == row_map( i ) + 1 || columns( k - 1 ) < j ) )
                                        << what << ", row " << i;
                                else if ( k < upper( i ) )
                                    ASSERT_TRUE( j > i && j < last && ( k == lower( i ) || columns( k - 1 ) > j ) )
                                        << what << ", row " << i;
                                else
                                    ASSERT_TRUE( j < first || j >= last ) << what << ", row " << i;
                            }
                            double crs_sum = 0.0;
                            for ( int k = row_map( i ); k < row_map( i + 1 ); ++k )
                                crs_sum += values( k );
                            ASSERT_NEAR( sum, crs_sum, 1.0e-12 * std::abs( values( row_map( i ) ) ) ) << what;
                        }
                    }

        // The deflated scaled CG (aggregates of side H l0 on a grid over the tank): the same solution, its stopping
        // residual the true one, in fewer iterations than the scaled CG; from a zero and from a warm start.
        if constexpr ( DeflatedCG<exec, mem>::available )
            for ( const double side : { 3.0, 5.0 } )
                for ( double start : { 0.0, 1000.0 } )
                {
                    const auto particle_of = test::toHostView( system.particle_of );
                    const auto xh = test::toHostView( s.x );
                    const double h = side * c.l0;
                    const int per_axis = static_cast<int>( 0.5 / h ) + 1;
                    Kokkos::View<int*, mem> cell( "cell", m );
                    const auto cell_h = Kokkos::create_mirror_view( cell );
                    for ( int i = 0; i < m; ++i )
                    {
                        const int pi = particle_of( i );
                        int id = 0;
                        for ( int d = dim - 1; d >= 0; --d )
                            id = id * per_axis + static_cast<int>( std::floor( ( xh( pi, d ) + 0.1 ) / h ) );
                        cell_h( i ) = id;
                    }
                    Kokkos::deep_copy( cell, cell_h );
                    Kokkos::View<double*, mem> p( "p", m );
                    Kokkos::deep_copy( p, start );
                    DeflatedCG<exec, mem> cg( 1.0e-12, 5000 );
                    const SolveInfo info =
                        cg.solve( system.A, system.b, p, cell, { per_axis, per_axis, dim == 2 ? 1 : per_axis } );
                    const std::string what = std::to_string( dim ) + "D deflation " + std::to_string( side ) + " l0";
                    EXPECT_TRUE( info.converged ) << what << ": " << info.residual;
                    EXPECT_GT( cg.aggregates(), 4 ) << what;
                    EXPECT_LT( cg.aggregates(), m / 4 ) << what; // several rows per aggregate
                    EXPECT_GT( info.iterations, 2 ) << what;
                    EXPECT_LT( info.iterations, scg_iterations ) << what;
                    expectSolution( p, what );
                    // Solved again on the same matrix, the coarse factorization keeps its symbolic part (the pattern
                    // of E is the same), and the answer is the same to the bit.
                    const auto first = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), p );
                    Kokkos::deep_copy( p, start );
                    EXPECT_EQ( cg.patternsKept(), 0 ) << what;
                    const SolveInfo again =
                        cg.solve( system.A, system.b, p, cell, { per_axis, per_axis, dim == 2 ? 1 : per_axis } );
                    EXPECT_EQ( cg.patternsKept(), 1 ) << what;
                    EXPECT_EQ( again.iterations, info.iterations ) << what;
                    const auto second = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), p );
                    for ( int i = 0; i < m; ++i )
                        ASSERT_EQ( second( i ), first( i ) ) << what << ", row " << i;
                }

#ifdef KMPS_HAVE_HYPRE
        // hypre's AMG-preconditioned CG on the same matrix: the same solution in far fewer iterations.
        {
            std::vector<double> x( m, 0.0 );
            const HyprePCG amg( 1.0e-12, 500, dim == 2 ? 0.25 : 0.5 );
            const HypreResult r = amg.solve( m, row_map.data(), entries.data(), values.data(), b.data(), x.data() );
            EXPECT_TRUE( r.converged ) << r.residual;
            EXPECT_LT( r.iterations, 40 ) << dim << "D";
            double diff = 0.0, norm = 0.0;
            for ( int i = 0; i < m; ++i )
            {
                diff += ( x[i] - reference( i ) ) * ( x[i] - reference( i ) );
                norm += reference( i ) * reference( i );
            }
            EXPECT_LT( std::sqrt( diff / norm ), 1.0e-8 ) << dim << "D amg-pcg";
        }
#endif
    }
}
