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

// The tank's inner wall planes, which hold the fluid in (Update.hpp, holdInsideTank): x_d = 0 and x_d = size_d
// for the horizontal axes, below the walls' top, and the floor x_up = 0; the top is open.
struct TankWalls
{
    int dim = 2;
    Vec3 size{ 0.0, 0.0, 0.0 }; // the tank's inner size [m]
    double clearance = 0.0;     // [m]; 0: off
    double depth = 0.0;         // [m]: a particle deeper than this beyond the clearance is left alone
    double restitution = 0.0;
};

TankWalls tankWalls( const Case& c );

} // namespace kmps
