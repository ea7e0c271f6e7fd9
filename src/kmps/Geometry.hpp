#pragma once
// The initial particles of a case: a box tank (wall layers, then dummy layers) open at the top, and blocks of
// water, all on one lattice of spacing l0 whose cells are centred at (i + 1/2) l0.
#include <kmps/io/Case.hpp>
#include <kmps/Particles.hpp>

namespace kmps
{

HostParticles generateParticles( const Case& c );

// The box the neighbor grid covers: the tank with its walls, and the headroom above it.
Box domainBox( const Case& c );

} // namespace kmps
