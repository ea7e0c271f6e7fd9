// The Serial instantiation of the solver, compiled only where Kokkos has the backend.
#include <Kokkos_Core.hpp>

#ifdef KOKKOS_ENABLE_SERIAL
#include <kmps/impl/SolverImpl.hpp>

namespace kmps
{
std::unique_ptr<SolverBase> createSerialSolver( const Case& c, const HostParticles& initial )
{
    return std::make_unique<Solver<Kokkos::Serial>>( c, initial );
}
} // namespace kmps
#endif
