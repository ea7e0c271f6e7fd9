#pragma once
// The particle state: one View per field, all on the solver's memory space. Positions carry three components in
// 2D as well (z = 0), so that the kernels and writers have one layout.
#include <Kokkos_Core.hpp>

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

namespace kmps
{

enum ParticleType : int
{
    Fluid = 0,
    Wall = 1,  // fixed; its pressure is an unknown of the PPE
    Dummy = 2, // fixed; no pressure, counted in the number density only
};

template <class MemorySpace>
struct Particles
{
    using memory_space = MemorySpace;
    template <class T>
    using view = Kokkos::View<T, MemorySpace>;

    Particles() = default;
    explicit Particles( const int size )
        : n( size )
        , x( "kmps::position", size )
        , u( "kmps::velocity", size )
        , p( "kmps::pressure", size )
        , density( "kmps::number_density", size )
        , density_prev( "kmps::number_density_prev", size )
        , type( "kmps::type", size )
        , id( "kmps::id", size )
    {
    }

    int n = 0;
    view<double* [3]> x;          // position [m]
    view<double* [3]> u;          // velocity [m/s]
    view<double*> p;              // pressure [Pa]
    view<double*> density;        // n^k: number density at the pressure radius, current positions
    view<double*> density_prev;   // n^{k-1}: the same one step earlier (Eq. 7)
    view<int*> type;              // ParticleType
    view<std::int64_t*> id;       // stable identity, kept through reorderings
};

// The same fields on the host, as generated from a case or read back from a frame.
struct HostParticles
{
    int dim = 2;
    std::vector<double> x, u;   // 3 per particle
    std::vector<double> p, density;
    std::vector<int> type;
    std::vector<std::int64_t> id;
    int size() const { return static_cast<int>( type.size() ); }

    // Appends particle i of `from` (its velocity, pressure and density zero where `from` has none).
    void append( const HostParticles& from, const int i )
    {
        for ( int a = 0; a < 3; ++a )
        {
            x.push_back( from.x[3 * i + a] );
            u.push_back( from.u.empty() ? 0.0 : from.u[3 * i + a] );
        }
        p.push_back( from.p.empty() ? 0.0 : from.p[i] );
        density.push_back( from.density.empty() ? 0.0 : from.density[i] );
        type.push_back( from.type[i] );
        id.push_back( from.id[i] );
    }
};

template <class MemorySpace>
Particles<MemorySpace> toDevice( const HostParticles& h )
{
    Particles<MemorySpace> d( h.size() );
    auto x = Kokkos::create_mirror_view( d.x );
    auto u = Kokkos::create_mirror_view( d.u );
    auto p = Kokkos::create_mirror_view( d.p );
    auto type = Kokkos::create_mirror_view( d.type );
    auto id = Kokkos::create_mirror_view( d.id );
    for ( int i = 0; i < h.size(); ++i )
    {
        for ( int k = 0; k < 3; ++k )
        {
            x( i, k ) = h.x[3 * i + k];
            u( i, k ) = h.u.empty() ? 0.0 : h.u[3 * i + k];
        }
        p( i ) = h.p.empty() ? 0.0 : h.p[i];
        type( i ) = h.type[i];
        id( i ) = h.id[i];
    }
    Kokkos::deep_copy( d.x, x );
    Kokkos::deep_copy( d.u, u );
    Kokkos::deep_copy( d.p, p );
    Kokkos::deep_copy( d.type, type );
    Kokkos::deep_copy( d.id, id );
    return d;
}

// A host copy ordered by id, as the writers and comparisons want it.
template <class MemorySpace>
HostParticles toHost( const Particles<MemorySpace>& d, const int dim )
{
    auto x = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), d.x );
    auto u = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), d.u );
    auto p = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), d.p );
    auto n = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), d.density );
    auto type = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), d.type );
    auto id = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), d.id );
    HostParticles h;
    h.dim = dim;
    const int size = d.n;
    h.x.resize( 3 * size );
    h.u.resize( 3 * size );
    h.p.resize( size );
    h.density.resize( size );
    h.type.resize( size );
    h.id.resize( size );
    // In the order of the ids: each particle goes to the slot of its id while the ids are 0..n-1, and to the rank
    // of its id once some particles have left the run (tank.on_escape).
    std::vector<std::size_t> slot( size );
    bool dense = true;
    for ( int i = 0; i < size; ++i )
    {
        slot[i] = static_cast<std::size_t>( id( i ) );
        dense = dense && id( i ) >= 0 && id( i ) < size;
    }
    if ( !dense )
    {
        std::vector<int> order( size );
        for ( int i = 0; i < size; ++i )
            order[i] = i;
        std::sort( order.begin(), order.end(), [&]( int a, int b ) { return id( a ) < id( b ); } );
        for ( int k = 0; k < size; ++k )
            slot[order[k]] = static_cast<std::size_t>( k );
    }
    for ( int i = 0; i < size; ++i )
    {
        const auto s = slot[i];
        for ( int k = 0; k < 3; ++k )
        {
            h.x[3 * s + k] = x( i, k );
            h.u[3 * s + k] = u( i, k );
        }
        h.p[s] = p( i );
        h.density[s] = n( i );
        h.type[s] = type( i );
        h.id[s] = id( i );
    }
    return h;
}

} // namespace kmps
