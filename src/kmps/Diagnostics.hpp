#pragma once
// What a run reports every step, read from the particle state: the leading edge of the fluid and the pressure
// at probe points.
#include <kmps/io/Case.hpp>
#include <kmps/Lattice.hpp>
#include <kmps/Particles.hpp>

#include <cstdint>
#include <limits>
#include <vector>

namespace kmps
{

struct Front
{
    double x_max = 0.0;       // largest x of a fluid particle centre [m]
    double x_connected = 0.0; // the same, ignoring fluid that is more than `gap` ahead of the body (splashes)
};

// The connected front: fluid particle centres are binned along x (bins of width l0); walking from the first
// occupied bin, the body ends before the first run of empty bins longer than `gap` (in l0). With band > 0 only
// the fluid within `band` of the plane y = y_mid counts (the mid-plane front of a 3D case).
// `combine` completes the partial results of particles held elsewhere (other ranks) on the host: combine.max(v)
// replaces v with the largest over all of them, combine.any(bins) each bin with whether any of them has it set; the
// default combines nothing.
struct NoCombine
{
    void max( double& ) const {}
    void any( int*, int ) const {}
    void sum( double*, int ) const {}
};

template <class ExecutionSpace, class MemorySpace, class Combine = NoCombine>
Front leadingEdge( const ExecutionSpace& space, const Particles<MemorySpace>& s, const double x_lo, const double x_hi,
                   const double l0, const double gap, const double y_mid = 0.0, const double band = 0.0,
                   const Combine& combine = Combine() )
{
    Front f;
    const auto x = s.x;
    const auto all_type = s.type;
    // A particle outside the band counts as no fluid.
    auto type = KOKKOS_LAMBDA( const int i )
    {
        const double dy = x( i, 1 ) - y_mid;
        return band > 0.0 && ( dy > band || dy < -band ) ? int( Dummy ) : all_type( i );
    };
    const double lowest = -1.0e300;
    double xm = lowest;
    Kokkos::parallel_reduce(
        "kmps::front::max", Kokkos::RangePolicy<ExecutionSpace>( space, 0, s.n ),
        KOKKOS_LAMBDA( const int i, double& m ) {
            if ( type( i ) == Fluid && x( i, 0 ) > m )
                m = x( i, 0 );
        },
        Kokkos::Max<double>( xm ) );
    combine.max( xm );
    f.x_max = xm;

    const int nbins = std::max( 1, static_cast<int>( std::ceil( ( x_hi - x_lo ) / l0 ) ) );
    Kokkos::View<int*, MemorySpace> bins( "kmps::front::bins", nbins );
    Kokkos::parallel_for(
        "kmps::front::bin", Kokkos::RangePolicy<ExecutionSpace>( space, 0, s.n ), KOKKOS_LAMBDA( const int i ) {
            if ( type( i ) != Fluid )
                return;
            int b = static_cast<int>( ( x( i, 0 ) - x_lo ) / l0 );
            b = b < 0 ? 0 : ( b >= nbins ? nbins - 1 : b );
            bins( b ) = 1; // every writer writes the same value: no atomic needed
        } );
    auto host = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), bins );
    combine.any( host.data(), nbins );
    int first = 0;
    while ( first < nbins && !host( first ) )
        ++first;
    int last = first, empty = 0;
    for ( int b = first + 1; b < nbins; ++b )
    {
        if ( host( b ) )
        {
            last = b;
            empty = 0;
        }
        else if ( ++empty > gap )
            break;
    }
    const double limit = x_lo + ( last + 1 ) * l0;
    double xc = lowest;
    Kokkos::parallel_reduce(
        "kmps::front::connected", Kokkos::RangePolicy<ExecutionSpace>( space, 0, s.n ),
        KOKKOS_LAMBDA( const int i, double& m ) {
            if ( type( i ) == Fluid && x( i, 0 ) < limit && x( i, 0 ) > m )
                m = x( i, 0 );
        },
        Kokkos::Max<double>( xc ) );
    combine.max( xc );
    f.x_connected = xc;
    return f;
}

struct ProbeReading
{
    double average = 0.0;  // Shepard average of the pressure-carrying particles within re of the point [Pa]
    double particle = 0.0; // pressure of the particle the probe follows (the wall particle nearest at t = 0)
};

// A probe point reads the kernel-weighted average pressure of the fluid and wall particles around it, and the
// pressure of one particle (given by id), as the paper's Fig. 4 does.
template <class ExecutionSpace, class MemorySpace, class Combine = NoCombine>
ProbeReading readProbe( const ExecutionSpace& space, const Operator& op, const Particles<MemorySpace>& s,
                        const Vec3& point, const std::int64_t particle_id, const Combine& combine = Combine() )
{
    const auto x = s.x;
    const auto p = s.p;
    const auto type = s.type;
    const auto id = s.id;
    const WeightKind kind = op.weight;
    const double re = op.re, px = point[0], py = point[1], pz = point[2];
    // Kernel weight of particle i for the point, zero for particles without a pressure.
    auto w = KOKKOS_LAMBDA( const int i )
    {
        if ( type( i ) == Dummy )
            return 0.0;
        const double dx = x( i, 0 ) - px, dy = x( i, 1 ) - py, dz = x( i, 2 ) - pz;
        return weightOfSquared( kind, dx * dx + dy * dy + dz * dz, re );
    };
    double wp = 0.0, wsum = 0.0, pid = 0.0;
    Kokkos::parallel_reduce(
        "kmps::probe::weighted_pressure", Kokkos::RangePolicy<ExecutionSpace>( space, 0, s.n ),
        KOKKOS_LAMBDA( const int i, double& a ) { a += w( i ) * p( i ); }, Kokkos::Sum<double>( wp ) );
    Kokkos::parallel_reduce(
        "kmps::probe::weight", Kokkos::RangePolicy<ExecutionSpace>( space, 0, s.n ),
        KOKKOS_LAMBDA( const int i, double& a ) { a += w( i ); }, Kokkos::Sum<double>( wsum ) );
    Kokkos::parallel_reduce(
        "kmps::probe::particle", Kokkos::RangePolicy<ExecutionSpace>( space, 0, s.n ),
        KOKKOS_LAMBDA( const int i, double& a ) { a += id( i ) == particle_id ? p( i ) : 0.0; },
        Kokkos::Sum<double>( pid ) );
    double sums[3] = { wp, wsum, pid };
    combine.sum( sums, 3 );
    return { sums[1] > 0.0 ? sums[0] / sums[1] : 0.0, sums[2] };
}

// The particle each probe follows: the pressure-carrying particle nearest to it in `initial`, a wall particle if
// there is one (its id; -1 where there is none).
inline std::vector<std::int64_t> probeParticles( const Case& c, const HostParticles& initial )
{
    std::vector<std::int64_t> ids;
    for ( const auto& probe : c.probes )
    {
        std::int64_t best = -1;
        double best_d2 = std::numeric_limits<double>::max();
        int best_rank = 3;
        for ( int i = 0; i < initial.size(); ++i )
        {
            if ( initial.type[i] == Dummy )
                continue;
            double d2 = 0.0;
            for ( int a = 0; a < 3; ++a )
                d2 += ( initial.x[3 * i + a] - probe.position[a] ) * ( initial.x[3 * i + a] - probe.position[a] );
            const int rank = initial.type[i] == Wall ? 0 : 1;
            if ( rank < best_rank || ( rank == best_rank && d2 < best_d2 ) )
            {
                best = initial.id[i];
                best_d2 = d2;
                best_rank = rank;
            }
        }
        ids.push_back( best );
    }
    return ids;
}

} // namespace kmps
