#pragma once
// Every typed test runs once per enabled backend; the suite name carries it ("Neighbors/OpenMP.Random"), so
// ctest can run each backend (and OpenMP at 1 and 2 threads) as its own test.
#include <kmps/NeighborList.hpp>
#include <kmps/io/Case.hpp>
#include <kmps/Particles.hpp>

#include <Kokkos_Core.hpp>
#include <gtest/gtest.h>

#include <random>
#include <string>

namespace kmps::test
{

#if defined( KOKKOS_ENABLE_SERIAL ) && defined( KOKKOS_ENABLE_OPENMP ) && defined( KOKKOS_ENABLE_CUDA )
using Backends = ::testing::Types<Kokkos::Serial, Kokkos::OpenMP, Kokkos::Cuda>;
#elif defined( KOKKOS_ENABLE_SERIAL ) && defined( KOKKOS_ENABLE_OPENMP )
using Backends = ::testing::Types<Kokkos::Serial, Kokkos::OpenMP>;
#elif defined( KOKKOS_ENABLE_SERIAL ) && defined( KOKKOS_ENABLE_CUDA )
using Backends = ::testing::Types<Kokkos::Serial, Kokkos::Cuda>;
#elif defined( KOKKOS_ENABLE_OPENMP )
using Backends = ::testing::Types<Kokkos::OpenMP>;
#else
using Backends = ::testing::Types<Kokkos::Serial>;
#endif

struct BackendName
{
    template <class T>
    static std::string GetName( int )
    {
        return T::name();
    }
};

template <class ExecutionSpace>
using Memory = Kokkos::Device<ExecutionSpace, typename ExecutionSpace::memory_space>;

// The kmps name of a backend, as createSolver takes it.
template <class ExecutionSpace>
std::string backendName()
{
    std::string s = ExecutionSpace::name();
    for ( auto& ch : s )
        ch = static_cast<char>( std::tolower( ch ) );
    return s;
}

// A square (2D) or cubic (3D) lattice of fluid particles, n per axis, spacing l0, centred cells.
inline HostParticles lattice( const int dim, const int n, const double l0 )
{
    HostParticles h;
    h.dim = dim;
    const int nz = dim == 3 ? n : 1;
    for ( int k = 0; k < nz; ++k )
        for ( int j = 0; j < n; ++j )
            for ( int i = 0; i < n; ++i )
            {
                h.x.insert( h.x.end(), { ( i + 0.5 ) * l0, ( j + 0.5 ) * l0, dim == 3 ? ( k + 0.5 ) * l0 : 0.0 } );
                h.type.push_back( Fluid );
                h.id.push_back( static_cast<std::int64_t>( h.id.size() ) );
            }
    return h;
}

// A tank case of spacing 0.01 m and water of 1000 kg/m^3 filling [0, water] (the tank's walls and dummies from
// the case's defaults), `headroom` above the tank: what generateParticles() makes of it is a still tank.
inline Case stillTank( const int dim, const Vec3& tank, const Vec3& water, const double headroom )
{
    Case c;
    c.dim = dim;
    c.l0 = 0.01;
    c.density = 1000.0;
    c.tank_size = tank;
    c.domain_top = headroom;
    Box box;
    box.hi = water;
    c.water = { box };
    return c;
}

// Moves every fluid particle of h by a uniform random amount in [-amplitude, amplitude] along each of dim axes
// (std::mt19937 of `seed`, in particle then axis order).
inline void jitterFluid( HostParticles& h, const int dim, const double amplitude, const unsigned seed )
{
    std::mt19937 rng( seed );
    std::uniform_real_distribution<double> d( -amplitude, amplitude );
    for ( int i = 0; i < h.size(); ++i )
        if ( h.type[i] == Fluid )
            for ( int a = 0; a < dim; ++a )
                h.x[3 * i + a] += d( rng );
}

// Particles of a host set on the device, with their neighbor list for radius re_over_l0 * l0; the neighbor grid
// covers [0, n l0]^dim.
template <class ExecutionSpace>
struct OnDevice
{
    Particles<Memory<ExecutionSpace>> s;
    NeighborList<Memory<ExecutionSpace>> list;
};

template <class ExecutionSpace>
OnDevice<ExecutionSpace> withNeighbors( const HostParticles& h, const int dim, const int n, const double l0,
                                        const double re_over_l0 )
{
    OnDevice<ExecutionSpace> d{ toDevice<Memory<ExecutionSpace>>( h ), {} };
    Box box;
    for ( int a = 0; a < dim; ++a )
        box.hi[a] = n * l0;
    NeighborSearch<ExecutionSpace, Memory<ExecutionSpace>> search( box, dim, re_over_l0 * l0 );
    search.build( ExecutionSpace(), d.s.x, d.s.n, d.list );
    return d;
}

template <class View>
auto toHostView( const View& v )
{
    return Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), v );
}

} // namespace kmps::test
