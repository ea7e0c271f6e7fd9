#include <kmps/io/Output.hpp>

#include <kmps/io/FrameFile.hpp>
#include <kmps/io/Hdf5.hpp>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <stdexcept>

namespace kmps
{
using namespace hdf5;

void writeFrameInto( const hid_t file, const hid_t transfer, const HostParticles& h, const FrameRows& rows,
                     const double time, const long step, const int dim, const FrameSurface& surface )
{
    const hsize_t n = h.size();
    writeRows( file, "position", H5T_NATIVE_DOUBLE, h.x.data(), rows.total, 3, rows.first, n, transfer );
    writeRows( file, "velocity", H5T_NATIVE_DOUBLE, h.u.data(), rows.total, 3, rows.first, n, transfer );
    writeRows( file, "pressure", H5T_NATIVE_DOUBLE, h.p.data(), rows.total, 1, rows.first, n, transfer );
    writeRows( file, "number_density", H5T_NATIVE_DOUBLE, h.density.data(), rows.total, 1, rows.first, n, transfer );
    writeRows( file, "type", H5T_NATIVE_INT32, h.type.data(), rows.total, 1, rows.first, n, transfer );
    writeRows( file, "id", H5T_NATIVE_INT64, h.id.data(), rows.total, 1, rows.first, n, transfer );
    writeAttribute( file, "time", H5T_NATIVE_DOUBLE, time );
    writeAttribute( file, "step", H5T_NATIVE_LONG, step );
    writeAttribute( file, "dimension", H5T_NATIVE_INT, dim );
    const SurfaceMesh* m = surface.mesh;
    if ( !m )
        return;
    const hid_t group = H5Gcreate2( file, "surface", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT );
    if ( group < 0 )
        throw std::runtime_error( "HDF5: cannot create group surface" );
    try
    {
        const hsize_t nv = surface.vertices, nc = surface.cells;
        const hsize_t mine_v = surface.writes_arrays ? nv : 0, mine_c = surface.writes_arrays ? nc : 0;
        writeRows( group, "vertices", H5T_NATIVE_DOUBLE, m->vertices.data(), nv, 3, 0, mine_v, transfer );
        writeRows( group, "normals", H5T_NATIVE_DOUBLE, m->normals.data(), nv, 3, 0, mine_v, transfer );
        writeRows( group, m->dim == 3 ? "triangles" : "segments", H5T_NATIVE_INT32, m->cells.data(), nc,
                   m->nodesPerCell(), 0, mine_c, transfer );
        writeAttribute( group, "level", H5T_NATIVE_DOUBLE, m->level );
        writeAttribute( group, "spacing", H5T_NATIVE_DOUBLE, m->spacing );
        writeAttribute( group, "radius", H5T_NATIVE_DOUBLE, m->radius );
    }
    catch ( ... )
    {
        H5Gclose( group );
        throw;
    }
    H5Gclose( group );
}

void writeFrame( const std::string& path, const HostParticles& h, const double time, const long step,
                 const SurfaceMesh* surface )
{
    // Built in memory, written under a temporary name and renamed: a frame file is either whole or absent.
    const hid_t file = createFileInMemory( path );
    try
    {
        FrameSurface s;
        if ( surface )
            s = FrameSurface{ surface, static_cast<hsize_t>( surface->numVertices() ),
                              static_cast<hsize_t>( surface->numCells() ), true };
        writeFrameInto( file, H5P_DEFAULT, h, FrameRows{ static_cast<hsize_t>( h.size() ), 0 }, time, step, h.dim, s );
    }
    catch ( ... )
    {
        H5Fclose( file );
        throw;
    }
    saveFile( file, path );
}

Frame readFrame( const std::string& path )
{
    const hid_t file = openForReading( path );
    Frame f;
    f.particles.x = readDataset<double>( file, path, "position", H5T_NATIVE_DOUBLE, 3 );
    f.particles.u = readDataset<double>( file, path, "velocity", H5T_NATIVE_DOUBLE, 3 );
    f.particles.p = readDataset<double>( file, path, "pressure", H5T_NATIVE_DOUBLE, 1 );
    f.particles.density = readDataset<double>( file, path, "number_density", H5T_NATIVE_DOUBLE, 1 );
    f.particles.type = readDataset<int>( file, path, "type", H5T_NATIVE_INT32, 1 );
    f.particles.id = readDataset<std::int64_t>( file, path, "id", H5T_NATIVE_INT64, 1 );
    f.time = readAttribute<double>( file, path, "time", H5T_NATIVE_DOUBLE );
    f.step = readAttribute<long>( file, path, "step", H5T_NATIVE_LONG );
    f.particles.dim = readAttribute<int>( file, path, "dimension", H5T_NATIVE_INT );
    if ( H5Lexists( file, "surface", H5P_DEFAULT ) > 0 )
    {
        const hid_t group = H5Gopen2( file, "surface", H5P_DEFAULT );
        const std::string where = path + ":/surface";
        SurfaceMesh& m = f.surface;
        m.dim = f.particles.dim;
        m.vertices = readDataset<double>( group, where, "vertices", H5T_NATIVE_DOUBLE, 3 );
        m.normals = readDataset<double>( group, where, "normals", H5T_NATIVE_DOUBLE, 3 );
        m.cells = readDataset<int>( group, where, m.dim == 3 ? "triangles" : "segments", H5T_NATIVE_INT32,
                                    m.nodesPerCell() );
        m.level = readAttribute<double>( group, where, "level", H5T_NATIVE_DOUBLE );
        m.spacing = readAttribute<double>( group, where, "spacing", H5T_NATIVE_DOUBLE );
        m.radius = readAttribute<double>( group, where, "radius", H5T_NATIVE_DOUBLE );
        H5Gclose( group );
        f.has_surface = true;
    }
    H5Fclose( file );
    return f;
}

double readFrameTime( const std::string& path )
{
    const hid_t file = openForReading( path );
    const double time = readAttribute<double>( file, path, "time", H5T_NATIVE_DOUBLE );
    H5Fclose( file );
    return time;
}

FrameSummary readFrameSummary( const std::string& path )
{
    const hid_t file = openForReading( path );
    auto rows = [&]( const char* name ) { return static_cast<int>( datasetRows( file, path, name ) ); };
    FrameSummary f;
    try
    {
        f.time = readAttribute<double>( file, path, "time", H5T_NATIVE_DOUBLE );
        f.step = readAttribute<long>( file, path, "step", H5T_NATIVE_LONG );
        f.dim = readAttribute<int>( file, path, "dimension", H5T_NATIVE_INT );
        f.n = rows( "id" );
        if ( H5Lexists( file, "surface", H5P_DEFAULT ) > 0 )
        {
            f.has_surface = true;
            f.surface_vertices = rows( "surface/vertices" );
            f.surface_cells = rows( f.dim == 3 ? "surface/triangles" : "surface/segments" );
        }
    }
    catch ( ... )
    {
        H5Fclose( file );
        throw;
    }
    H5Fclose( file );
    return f;
}

void XdmfIndex::addExisting( const std::string& relative_h5, const FrameSummary& f )
{
    _entries.push_back( Entry{ relative_h5, f.time, f.n, f.dim, f.surface_vertices, f.surface_cells } );
}

void XdmfIndex::add( const std::string& relative_h5, const double time, const int n, const SurfaceMesh* surface )
{
    Entry entry{ relative_h5, time, n };
    if ( surface )
    {
        entry.dim = surface->dim;
        entry.surface_vertices = surface->numVertices();
        entry.surface_cells = surface->numCells();
    }
    _entries.push_back( entry );
    const std::string tmp = _path + ".part";
    {
        std::ofstream out( tmp );
        out << "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n <Domain>\n"
            << "  <Grid Name=\"kmps\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
        for ( const auto& e : _entries )
        {
            const std::string N = std::to_string( e.n );
            auto item = [&]( const char* set, const std::string& dims, const char* type, int precision ) {
                return "<DataItem Dimensions=\"" + dims + "\" NumberType=\"" + type + "\" Precision=\"" +
                       std::to_string( precision ) + "\" Format=\"HDF\">" + e.file + ":/" + set + "</DataItem>";
            };
            char time[32];
            std::snprintf( time, sizeof time, "%.9g", e.time );
            out << "   <Grid Name=\"frame\" GridType=\"Collection\" CollectionType=\"Spatial\">\n"
                << "    <Time Value=\"" << time << "\"/>\n"
                << "   <Grid Name=\"particles\" GridType=\"Uniform\">\n"
                // One vertex cell per particle; rows are ordered by id and ids are 0..N-1, so `id` is the
                // connectivity (without it ParaView reads the points but draws nothing).
                << "    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << N
                << "\" NodesPerElement=\"1\">" << item( "id", N, "Int", 8 ) << "</Topology>\n"
                << "    <Geometry GeometryType=\"XYZ\">" << item( "position", N + " 3", "Float", 8 )
                << "</Geometry>\n"
                << "    <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">"
                << item( "velocity", N + " 3", "Float", 8 ) << "</Attribute>\n"
                << "    <Attribute Name=\"pressure\" AttributeType=\"Scalar\" Center=\"Node\">"
                << item( "pressure", N, "Float", 8 ) << "</Attribute>\n"
                << "    <Attribute Name=\"number_density\" AttributeType=\"Scalar\" Center=\"Node\">"
                << item( "number_density", N, "Float", 8 ) << "</Attribute>\n"
                << "    <Attribute Name=\"type\" AttributeType=\"Scalar\" Center=\"Node\">"
                << item( "type", N, "Int", 4 ) << "</Attribute>\n"
                << "    <Attribute Name=\"id\" AttributeType=\"Scalar\" Center=\"Node\">"
                << item( "id", N, "Int", 8 ) << "</Attribute>\n"
                << "   </Grid>\n";
            // An empty surface (no fluid above the level) is left out rather than written as a grid of zero cells.
            if ( e.surface_cells > 0 )
            {
                const std::string V = std::to_string( e.surface_vertices ), C = std::to_string( e.surface_cells );
                const bool three = e.dim == 3;
                out << "   <Grid Name=\"surface\" GridType=\"Uniform\">\n"
                    << "    <Topology TopologyType=\"" << ( three ? "Triangle" : "Polyline\" NodesPerElement=\"2" )
                    << "\" NumberOfElements=\"" << C << "\">"
                    << item( three ? "surface/triangles" : "surface/segments", C + ( three ? " 3" : " 2" ), "Int", 4 )
                    << "</Topology>\n"
                    << "    <Geometry GeometryType=\"XYZ\">" << item( "surface/vertices", V + " 3", "Float", 8 )
                    << "</Geometry>\n"
                    << "    <Attribute Name=\"normal\" AttributeType=\"Vector\" Center=\"Node\">"
                    << item( "surface/normals", V + " 3", "Float", 8 ) << "</Attribute>\n"
                    << "   </Grid>\n";
            }
            out << "   </Grid>\n";
        }
        out << "  </Grid>\n </Domain>\n</Xdmf>\n";
        if ( !out.flush() )
        {
            std::remove( tmp.c_str() );
            throw std::runtime_error( "cannot write " + tmp + " (disk full?)" );
        }
    }
    if ( std::rename( tmp.c_str(), _path.c_str() ) != 0 )
        throw std::runtime_error( "cannot write " + _path );
}

CsvWriter::CsvWriter( const std::string& path, const std::vector<std::string>& columns, const long after_step )
{
    std::string header;
    for ( std::size_t k = 0; k < columns.size(); ++k )
        header += ( k ? "," : "" ) + columns[k];
    std::vector<std::string> kept;
    if ( after_step >= 0 )
    {
        std::ifstream in( path );
        std::string text( ( std::istreambuf_iterator<char>( in ) ), std::istreambuf_iterator<char>() );
        std::size_t begin = 0;
        bool first = true;
        for ( std::size_t end; ( end = text.find( '\n', begin ) ) != std::string::npos; begin = end + 1 )
        {
            const std::string line = text.substr( begin, end - begin );
            if ( !first && std::strtod( line.c_str(), nullptr ) <= static_cast<double>( after_step ) )
                kept.push_back( line );
            first = false;
        }
    }
    const std::string tmp = path + ".part";
    {
        std::ofstream out( tmp );
        out << header << "\n";
        for ( const auto& line : kept )
            out << line << "\n";
        if ( !out )
            throw std::runtime_error( "cannot write " + tmp );
    }
    if ( std::rename( tmp.c_str(), path.c_str() ) != 0 )
        throw std::runtime_error( "cannot rename " + tmp + " to " + path );
    _path = path;
    _out.open( path, std::ios::app );
    if ( !_out )
        throw std::runtime_error( "cannot write " + path );
    _out.precision( 12 );
}

void CsvWriter::row( const std::vector<double>& values )
{
    for ( std::size_t k = 0; k < values.size(); ++k )
        _out << ( k ? "," : "" ) << values[k];
    _out << "\n";
    _out.flush();
    if ( !_out )
        throw std::runtime_error( "cannot write " + _path + " (disk full?)" );
}

} // namespace kmps
