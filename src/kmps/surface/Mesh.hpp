#pragma once
// The free surface of one frame on the host: an indexed mesh with shared vertices. 3D: triangles, wound
// counter-clockwise seen from outside the water; 2D: segments of the iso-line, the water on their left. Normals are
// -grad c (out of the water), one per vertex. Host code only: the writers and the renderer read it.
#include <array>
#include <vector>

namespace kmps
{

struct SurfaceMesh
{
    int dim = 3;
    std::vector<double> vertices; // 3 per vertex [m] (z = 0 in 2D)
    std::vector<double> normals;  // 3 per vertex, unit
    std::vector<int> cells;       // 3 vertex indices per triangle (3D) or 2 per segment (2D)
    // How the mesh was made (also written to the frame).
    double level = 0.5;   // iso-value of the colour field
    double spacing = 0.0; // grid spacing [m]
    double radius = 0.0;  // kernel radius [m]

    int nodesPerCell() const { return dim == 3 ? 3 : 2; }
    int numVertices() const { return static_cast<int>( vertices.size() / 3 ); }
    int numCells() const { return static_cast<int>( cells.size() / nodesPerCell() ); }
};

} // namespace kmps
