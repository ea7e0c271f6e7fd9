#pragma once
// The free surface of a frame, computed from the particle state alone (a writer-side component: it reads a
// snapshot, never the solver): the colour field of the fluid particles on a grid covering them plus a kernel
// radius and a grid spacing (so that it closes), and its iso-surface (3D) or iso-line (2D), on the run's backend.
#include <kmps/io/Case.hpp>
#include <kmps/Particles.hpp>
#include <kmps/surface/Mesh.hpp>

#include <memory>
#include <string>

namespace kmps
{

struct SurfaceParams
{
    int dim = 3;
    double l0 = 0.0;      // particle spacing [m]: the colour field's normalization
    double spacing = 0.0; // grid spacing [m]
    double radius = 0.0;  // kernel radius [m]
    double level = 0.5;   // iso-value
};

inline SurfaceParams surfaceParams( const Case& c )
{
    return { c.dim, c.l0, c.surface_spacing, c.surface_radius, c.surface_level };
}

// Time of the last extract(), by part [s].
struct SurfaceTimes
{
    double upload = 0.0; // fluid positions to the backend, bounding box
    double field = 0.0;  // binning and the colour field
    double march = 0.0;  // marching cubes / squares, mesh to the host
    int nodes = 0;       // grid nodes
};

class SurfaceExtractor
{
  public:
    virtual ~SurfaceExtractor() = default;
    // The surface of the fluid particles of `h` (an empty mesh without fluid).
    virtual SurfaceMesh extract( const HostParticles& h ) = 0;
    virtual SurfaceTimes lastTimes() const = 0;
};

// On the named backend (as createSolver); throws std::invalid_argument for one not compiled in.
std::unique_ptr<SurfaceExtractor> createSurfaceExtractor( const std::string& backend, const SurfaceParams& params );

} // namespace kmps
