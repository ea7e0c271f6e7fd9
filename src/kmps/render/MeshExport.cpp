#include <kmps/render/MeshExport.hpp>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <stdexcept>

namespace kmps::render
{
namespace
{

// Little-endian whatever the host's byte order.
void putLe( std::ofstream& out, const std::uint32_t bits )
{
    const char b[4] = { char( bits & 0xff ), char( ( bits >> 8 ) & 0xff ), char( ( bits >> 16 ) & 0xff ),
                        char( ( bits >> 24 ) & 0xff ) };
    out.write( b, 4 );
}
void putFloat( std::ofstream& out, const double v )
{
    const float f = static_cast<float>( v );
    std::uint32_t bits;
    std::memcpy( &bits, &f, 4 );
    putLe( out, bits );
}
void putInt( std::ofstream& out, const int v ) { putLe( out, static_cast<std::uint32_t>( v ) ); }

void finish( std::ofstream& out, const std::string& tmp, const std::string& path )
{
    out.close();
    if ( !out || std::rename( tmp.c_str(), path.c_str() ) != 0 )
        throw std::runtime_error( "cannot write " + path );
}

} // namespace

void writePly( const std::string& path, const SurfaceMesh& m, const double time )
{
    const std::string tmp = path + ".part";
    std::ofstream out( tmp, std::ios::binary );
    if ( !out )
        throw std::runtime_error( "cannot write " + tmp );
    char comment[96];
    std::snprintf( comment, sizeof comment, "comment kmps free surface, t = %.6g s, level %.3g\n", time, m.level );
    out << "ply\nformat binary_little_endian 1.0\n" << comment << "element vertex " << m.numVertices() << "\n"
        << "property float x\nproperty float y\nproperty float z\n"
        << "property float nx\nproperty float ny\nproperty float nz\n";
    if ( m.dim == 3 )
        out << "element face " << m.numCells() << "\nproperty list uchar int vertex_indices\n";
    else
        out << "element edge " << m.numCells() << "\nproperty int vertex1\nproperty int vertex2\n";
    out << "end_header\n";
    for ( int v = 0; v < m.numVertices(); ++v )
    {
        for ( int d = 0; d < 3; ++d )
            putFloat( out, m.vertices[3 * v + d] );
        for ( int d = 0; d < 3; ++d )
            putFloat( out, m.normals[3 * v + d] );
    }
    const int per = m.nodesPerCell();
    for ( int c = 0; c < m.numCells(); ++c )
    {
        if ( m.dim == 3 )
            out.put( char( 3 ) );
        for ( int k = 0; k < per; ++k )
            putInt( out, m.cells[per * c + k] );
    }
    finish( out, tmp, path );
}

void writePovMesh( const std::string& path, const SurfaceMesh& m, const double time, const std::string& preamble )
{
    if ( m.dim != 3 )
        throw std::runtime_error( "a POV-Ray mesh needs a 3D surface" );
    const std::string tmp = path + ".part";
    std::ofstream out( tmp );
    if ( !out )
        throw std::runtime_error( "cannot write " + tmp );
    char line[160];
    std::snprintf( line, sizeof line, "// kmps free surface at t = %.6g s: %d vertices, %d triangles\n", time,
                   m.numVertices(), m.numCells() );
    out << line;
    std::snprintf( line, sizeof line, "#declare kmps_time = %.9g;\n", time );
    out << line;
    out << preamble;
    out << "#declare kmps_has_water = " << ( m.numCells() > 0 ? "true" : "false" ) << ";\n";
    if ( m.numCells() == 0 )
        return finish( out, tmp, path );
    // POV-Ray is y-up and left-handed: (x, y, z) -> (x, z, y); it does not use the winding.
    auto vec = [&]( const double* p ) {
        std::snprintf( line, sizeof line, "<%.7g,%.7g,%.7g>", p[0], p[2], p[1] );
        return std::string( line );
    };
    out << "#declare kmps_water = mesh2 {\n  vertex_vectors { " << m.numVertices();
    for ( int v = 0; v < m.numVertices(); ++v )
        out << ( v % 4 ? ", " : ",\n    " ) << vec( &m.vertices[3 * v] );
    out << "\n  }\n  normal_vectors { " << m.numVertices();
    for ( int v = 0; v < m.numVertices(); ++v )
        out << ( v % 4 ? ", " : ",\n    " ) << vec( &m.normals[3 * v] );
    out << "\n  }\n  face_indices { " << m.numCells();
    for ( int c = 0; c < m.numCells(); ++c )
        out << ( c % 6 ? ", " : ",\n    " ) << "<" << m.cells[3 * c] << "," << m.cells[3 * c + 1] << ","
            << m.cells[3 * c + 2] << ">";
    // A closed mesh: inside_vector lets POV-Ray treat it as a solid (refraction through the water body).
    out << "\n  }\n  inside_vector <0, 1, 0>\n}\n";
    finish( out, tmp, path );
}

} // namespace kmps::render
