#pragma once
// The free surface as files other programs read: binary PLY (little-endian; triangles in 3D, edges in 2D) and a
// POV-Ray include declaring the mesh2 object `kmps_water` (in POV-Ray's frame: x, then z up as y, then y as z).
#include <kmps/surface/Mesh.hpp>

#include <string>

namespace kmps::render
{

// Throw std::runtime_error when the file cannot be written.
void writePly( const std::string& path, const SurfaceMesh& mesh, double time );
// `preamble` (POV-Ray text) goes before the mesh.
void writePovMesh( const std::string& path, const SurfaceMesh& mesh, double time, const std::string& preamble = "" );

} // namespace kmps::render
