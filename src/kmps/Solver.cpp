#include <kmps/Solver.hpp>

#include <Kokkos_Core.hpp>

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

} // namespace kmps
