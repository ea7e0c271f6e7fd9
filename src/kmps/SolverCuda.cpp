// The Cuda instantiation of the solver, compiled only where Kokkos has the backend.
#include <Kokkos_Core.hpp>

#ifdef KOKKOS_ENABLE_CUDA
#include <kmps/impl/SolverImpl.hpp>

namespace kmps
{
std::unique_ptr<SolverBase> createCudaSolver( const Case& c, const HostParticles& initial )
{
    return std::make_unique<Solver<Kokkos::Cuda>>( c, initial );
}
} // namespace kmps
#endif
