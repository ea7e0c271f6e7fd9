// The OpenMP instantiation of the solver, compiled only where Kokkos has the backend.
#include <Kokkos_Core.hpp>

#ifdef KOKKOS_ENABLE_OPENMP
#include <kmps/impl/SolverImpl.hpp>

namespace kmps
{
std::unique_ptr<SolverBase> createOpenMPSolver( const Case& c, const HostParticles& initial )
{
    return std::make_unique<Solver<Kokkos::OpenMP>>( c, initial );
}
} // namespace kmps
#endif
