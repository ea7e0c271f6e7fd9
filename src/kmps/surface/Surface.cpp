#include <kmps/surface/Surface.hpp>

#include <kmps/KokkosCompat.hpp>
#include <kmps/surface/ColorField.hpp>
#include <kmps/surface/MarchingCubes.hpp>

#include <Kokkos_Core.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

namespace kmps
{
namespace
{

double seconds( const std::chrono::steady_clock::time_point& since )
{
    return std::chrono::duration<double>( std::chrono::steady_clock::now() - since ).count();
}

template <class ExecutionSpace>
class Extractor : public SurfaceExtractor
{
  public:
    using memory = Kokkos::Device<ExecutionSpace, typename ExecutionSpace::memory_space>;

    explicit Extractor( const SurfaceParams& p )
        : _p( p )
    {
    }

    SurfaceMesh extract( const HostParticles& h ) override
    {
        ScopedRegion region( "kmps::surface" );
        ExecutionSpace space;
        auto start = std::chrono::steady_clock::now();
        int count = 0;
        for ( int t : h.type )
            count += t == Fluid;
        if ( _x.extent( 0 ) < std::size_t( count ) )
            _x = Kokkos::View<double* [3], memory>( Kokkos::view_alloc( Kokkos::WithoutInitializing,
                                                                        "kmps::surface::fluid_position" ),
                                                    count );
        auto x = Kokkos::create_mirror_view( _x );
        double lo[3] = { 0.0, 0.0, 0.0 }, hi[3] = { 0.0, 0.0, 0.0 };
        int m = 0;
        for ( int i = 0; i < h.size(); ++i )
        {
            if ( h.type[i] != Fluid )
                continue;
            for ( int d = 0; d < 3; ++d )
            {
                const double v = h.x[3 * i + d];
                x( m, d ) = v;
                lo[d] = m == 0 ? v : std::min( lo[d], v );
                hi[d] = m == 0 ? v : std::max( hi[d], v );
            }
            ++m;
        }
        SurfaceMesh mesh;
        mesh.dim = _p.dim;
        mesh.level = _p.level;
        mesh.spacing = _p.spacing;
        mesh.radius = _p.radius;
        _times = SurfaceTimes{};
        if ( count == 0 )
            return mesh;
        Kokkos::deep_copy( space, _x, x );

        // Nodes on the lattice h Z^d (so that frames share one lattice), a kernel radius and a node beyond the
        // fluid: c = 0 on the outer nodes, and the surface closes.
        surface::Grid grid;
        grid.dim = _p.dim;
        grid.h = _p.spacing;
        const double margin = _p.radius + _p.spacing;
        for ( int d = 0; d < _p.dim; ++d )
        {
            const double first = std::floor( ( lo[d] - margin ) / grid.h );
            grid.origin[d] = first * grid.h;
            grid.n[d] = static_cast<int>( std::ceil( ( hi[d] + margin ) / grid.h ) - first ) + 1;
        }
        surface::Bins<memory> bins;
        bins.size = 0.5 * _p.radius;
        for ( int d = 0; d < 3; ++d )
        {
            bins.origin[d] = lo[d];
            bins.n[d] = d < _p.dim ? std::max( 1, static_cast<int>( ( hi[d] - lo[d] ) / bins.size ) + 1 ) : 1;
        }
        space.fence();
        _times.upload = seconds( start );
        _times.nodes = static_cast<int>( grid.nodes() );

        start = std::chrono::steady_clock::now();
        surface::binParticles( space, _x, count, bins );
        if ( _c.extent( 0 ) < std::size_t( grid.nodes() ) )
            _c = Kokkos::View<double*, memory>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::surface::color" ), grid.nodes() );
        surface::colorField( space, grid, _x, bins, _p.radius, surface::colorNormalization( _p.dim, _p.l0, _p.radius ),
                             _c );
        space.fence();
        _times.field = seconds( start );

        start = std::chrono::steady_clock::now();
        SurfaceMesh out = surface::isoSurface( space, grid, _c, _p.level );
        out.radius = _p.radius;
        _times.march = seconds( start );
        return out;
    }

    SurfaceTimes lastTimes() const override { return _times; }

  private:
    SurfaceParams _p;
    Kokkos::View<double* [3], memory> _x;
    Kokkos::View<double*, memory> _c;
    SurfaceTimes _times;
};

} // namespace

std::unique_ptr<SurfaceExtractor> createSurfaceExtractor( const std::string& backend, const SurfaceParams& params )
{
    if ( !( params.spacing > 0.0 && params.radius > 0.0 && params.l0 > 0.0 ) )
        throw std::invalid_argument( "surface: spacing, radius and l0 must be positive" );
#ifdef KOKKOS_ENABLE_SERIAL
    if ( backend == "serial" )
        return std::make_unique<Extractor<Kokkos::Serial>>( params );
#endif
#ifdef KOKKOS_ENABLE_OPENMP
    if ( backend == "openmp" )
        return std::make_unique<Extractor<Kokkos::OpenMP>>( params );
#endif
#ifdef KOKKOS_ENABLE_CUDA
    if ( backend == "cuda" )
        return std::make_unique<Extractor<Kokkos::Cuda>>( params );
#endif
    throw std::invalid_argument( "surface: backend '" + backend + "' is not compiled into this build" );
}

} // namespace kmps
