#include <kmps/Solver.hpp>

#include <Kokkos_Core.hpp>

#include <algorithm>

namespace kmps
{

#ifdef KOKKOS_ENABLE_SERIAL
std::unique_ptr<SolverBase> createSerialSolver( const Case&, const HostParticles& );
#endif
#ifdef KOKKOS_ENABLE_OPENMP
std::unique_ptr<SolverBase> createOpenMPSolver( const Case&, const HostParticles& );
#endif
#ifdef KOKKOS_ENABLE_CUDA
std::unique_ptr<SolverBase> createCudaSolver( const Case&, const HostParticles& );
#endif

std::vector<std::string> enabledBackends()
{
    std::vector<std::string> names;
#ifdef KOKKOS_ENABLE_CUDA
    names.push_back( "cuda" );
#endif
#ifdef KOKKOS_ENABLE_OPENMP
    names.push_back( "openmp" );
#endif
#ifdef KOKKOS_ENABLE_SERIAL
    names.push_back( "serial" );
#endif
    return names;
}

std::unique_ptr<SolverBase> createSolver( const std::string& backend, const Case& c, const HostParticles& initial )
{
#ifdef KOKKOS_ENABLE_SERIAL
    if ( backend == "serial" )
        return createSerialSolver( c, initial );
#endif
#ifdef KOKKOS_ENABLE_OPENMP
    if ( backend == "openmp" )
        return createOpenMPSolver( c, initial );
#endif
#ifdef KOKKOS_ENABLE_CUDA
    if ( backend == "cuda" )
        return createCudaSolver( c, initial );
#endif
    std::string enabled;
    for ( const auto& name : enabledBackends() )
        enabled += ( enabled.empty() ? "" : ", " ) + name;
    if ( backend == "serial" || backend == "openmp" || backend == "cuda" )
    {
        const std::string option = backend == "serial" ? "Kokkos_ENABLE_SERIAL"
                                   : backend == "openmp" ? "Kokkos_ENABLE_OPENMP"
                                                         : "Kokkos_ENABLE_CUDA";
        throw std::invalid_argument( "backend '" + backend + "' is not compiled into this build (enabled: " + enabled +
                                     "); rebuild kmps against a Kokkos configured with -D" + option +
                                     "=ON, e.g. cmake --preset " + ( backend == "cuda" ? "cuda" : "openmp-fetch" ) +
                                     " -D" + option + "=ON" );
    }
    throw std::invalid_argument( "unknown backend '" + backend + "' (use serial, openmp or cuda; enabled: " +
                                 enabled + ")" );
}

HostParticles particlesOf( const SolverState& s )
{
    HostParticles h;
    h.dim = s.dim;
    h.x = s.x;
    h.u = s.u;
    h.p = s.p;
    h.density = s.density;
    h.type = s.type;
    h.id = s.id;
    return h;
}

SolverState withoutIds( const SolverState& all, const std::vector<std::int64_t>& ids )
{
    std::vector<std::int64_t> gone( ids );
    std::sort( gone.begin(), gone.end() );
    SolverState kept = all;
    kept.x.clear();
    kept.u.clear();
    kept.x_ref.clear();
    kept.x_ref_velocity.clear();
    kept.p.clear();
    kept.density.clear();
    kept.density_prev.clear();
    kept.type.clear();
    kept.id.clear();
    for ( int i = 0; i < all.size(); ++i )
    {
        if ( std::binary_search( gone.begin(), gone.end(), all.id[i] ) )
            continue;
        for ( int a = 0; a < 3; ++a )
        {
            kept.x.push_back( all.x[3 * i + a] );
            kept.u.push_back( all.u[3 * i + a] );
            kept.x_ref.push_back( all.x_ref[3 * i + a] );
            if ( !all.x_ref_velocity.empty() )
                kept.x_ref_velocity.push_back( all.x_ref_velocity[3 * i + a] );
        }
        kept.p.push_back( all.p[i] );
        kept.density.push_back( all.density[i] );
        kept.density_prev.push_back( all.density_prev[i] );
        kept.type.push_back( all.type[i] );
        kept.id.push_back( all.id[i] );
    }
    return kept;
}

std::unique_ptr<SolverBase> withoutParticles( const std::string& backend, const Case& c, const SolverBase& solver,
                                              const std::vector<std::int64_t>& ids )
{
    const SolverState kept = withoutIds( solver.state(), ids );
    auto next = createSolver( backend, c, particlesOf( kept ) );
    next->restore( kept );
    return next;
}

} // namespace kmps
