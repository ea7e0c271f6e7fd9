#include <kmps/io/Checkpoint.hpp>

#include <kmps/io/Hdf5.hpp>

#include <cstdio>
#include <filesystem>

namespace kmps
{
using namespace hdf5;
namespace fs = std::filesystem;

namespace
{
constexpr int format_version = 1;
}

void writeCheckpoint( const std::string& path, const Checkpoint& c )
{
    const SolverState& s = c.state;
    const hid_t file = createFileInMemory( path );
    try
    {
        const hsize_t n = s.size();
        writeDataset( file, "position", H5T_NATIVE_DOUBLE, s.x.data(), n, 3 );
        writeDataset( file, "velocity", H5T_NATIVE_DOUBLE, s.u.data(), n, 3 );
        writeDataset( file, "reference_position", H5T_NATIVE_DOUBLE, s.x_ref.data(), n, 3 );
        if ( !s.x_ref_velocity.empty() )
            writeDataset( file, "velocity_reference_position", H5T_NATIVE_DOUBLE, s.x_ref_velocity.data(), n, 3 );
        writeDataset( file, "pressure", H5T_NATIVE_DOUBLE, s.p.data(), n, 1 );
        writeDataset( file, "number_density", H5T_NATIVE_DOUBLE, s.density.data(), n, 1 );
        writeDataset( file, "number_density_prev", H5T_NATIVE_DOUBLE, s.density_prev.data(), n, 1 );
        writeDataset( file, "type", H5T_NATIVE_INT32, s.type.data(), n, 1 );
        writeDataset( file, "id", H5T_NATIVE_INT64, s.id.data(), n, 1 );
        writeDataset( file, "case", H5T_NATIVE_CHAR, c.case_toml.data(), c.case_toml.size(), 1 );
        writeDataset( file, "backend", H5T_NATIVE_CHAR, c.backend.data(), c.backend.size(), 1 );
        writeAttribute( file, "kmps_checkpoint", H5T_NATIVE_INT, format_version );
        writeAttribute( file, "dimension", H5T_NATIVE_INT, s.dim );
        writeAttribute( file, "step", H5T_NATIVE_LONG, s.step );
        writeAttribute( file, "time", H5T_NATIVE_DOUBLE, s.time );
        writeAttribute( file, "u_max", H5T_NATIVE_DOUBLE, s.u_max );
        if ( s.velocity_skin >= 0.0 )
            writeAttribute( file, "velocity_list_skin", H5T_NATIVE_DOUBLE, s.velocity_skin );
        writeAttribute( file, "frames", H5T_NATIVE_INT, c.frames );
        writeAttribute( file, "next_output", H5T_NATIVE_DOUBLE, c.next_output );
        writeAttribute( file, "threads", H5T_NATIVE_INT, c.threads );
    }
    catch ( ... )
    {
        H5Fclose( file );
        throw;
    }
    saveFile( file, path );
}

Checkpoint readCheckpoint( const std::string& path )
{
    const hid_t file = openForReading( path );
    Checkpoint c;
    try
    {
        if ( readAttribute<int>( file, path, "kmps_checkpoint", H5T_NATIVE_INT ) != format_version )
            throw std::runtime_error( path + ": a checkpoint of another format version" );
        SolverState& s = c.state;
        s.dim = readAttribute<int>( file, path, "dimension", H5T_NATIVE_INT );
        s.step = readAttribute<long>( file, path, "step", H5T_NATIVE_LONG );
        s.time = readAttribute<double>( file, path, "time", H5T_NATIVE_DOUBLE );
        s.u_max = readAttribute<double>( file, path, "u_max", H5T_NATIVE_DOUBLE );
        s.x = readDataset<double>( file, path, "position", H5T_NATIVE_DOUBLE, 3 );
        s.u = readDataset<double>( file, path, "velocity", H5T_NATIVE_DOUBLE, 3 );
        s.x_ref = readDataset<double>( file, path, "reference_position", H5T_NATIVE_DOUBLE, 3 );
        // Checkpoints before the two lists were kept apart have one reference for both.
        if ( H5Lexists( file, "velocity_reference_position", H5P_DEFAULT ) > 0 )
            s.x_ref_velocity = readDataset<double>( file, path, "velocity_reference_position", H5T_NATIVE_DOUBLE, 3 );
        // Checkpoints before the velocity list chose its skin were built with the case's.
        if ( H5Aexists( file, "velocity_list_skin" ) > 0 )
            s.velocity_skin = readAttribute<double>( file, path, "velocity_list_skin", H5T_NATIVE_DOUBLE );
        s.p = readDataset<double>( file, path, "pressure", H5T_NATIVE_DOUBLE, 1 );
        s.density = readDataset<double>( file, path, "number_density", H5T_NATIVE_DOUBLE, 1 );
        s.density_prev = readDataset<double>( file, path, "number_density_prev", H5T_NATIVE_DOUBLE, 1 );
        s.type = readDataset<int>( file, path, "type", H5T_NATIVE_INT32, 1 );
        s.id = readDataset<std::int64_t>( file, path, "id", H5T_NATIVE_INT64, 1 );
        const auto text = readDataset<char>( file, path, "case", H5T_NATIVE_CHAR, 1 );
        c.case_toml.assign( text.begin(), text.end() );
        const auto backend = readDataset<char>( file, path, "backend", H5T_NATIVE_CHAR, 1 );
        c.backend.assign( backend.begin(), backend.end() );
        c.frames = readAttribute<int>( file, path, "frames", H5T_NATIVE_INT );
        c.next_output = readAttribute<double>( file, path, "next_output", H5T_NATIVE_DOUBLE );
        c.threads = readAttribute<int>( file, path, "threads", H5T_NATIVE_INT );
        const std::size_t n = s.type.size();
        if ( s.x.size() != 3 * n || s.u.size() != 3 * n || s.x_ref.size() != 3 * n ||
             ( !s.x_ref_velocity.empty() && s.x_ref_velocity.size() != 3 * n ) || s.p.size() != n ||
             s.density.size() != n || s.density_prev.size() != n || s.id.size() != n )
            throw std::runtime_error( path + ": datasets of different lengths" );
    }
    catch ( ... )
    {
        H5Fclose( file );
        throw;
    }
    H5Fclose( file );
    return c;
}

long checkpointStep( const std::string& path )
{
    if ( !fs::is_regular_file( path ) )
        return -1;
    H5Eset_auto2( H5E_DEFAULT, nullptr, nullptr );
    const hid_t file = H5Fopen( path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT );
    if ( file < 0 )
        return -1;
    long step = -1;
    try
    {
        if ( readAttribute<int>( file, path, "kmps_checkpoint", H5T_NATIVE_INT ) == format_version )
            step = readAttribute<long>( file, path, "step", H5T_NATIVE_LONG );
    }
    catch ( const std::exception& )
    {
        step = -1;
    }
    H5Fclose( file );
    return step;
}

std::string latestCheckpoint( const std::string& run_dir )
{
    std::vector<fs::path> candidates{ fs::path( run_dir ) / "checkpoint.h5" };
    const fs::path periodic = fs::path( run_dir ) / "checkpoints";
    if ( fs::is_directory( periodic ) )
        for ( const auto& e : fs::directory_iterator( periodic ) )
            if ( e.path().extension() == ".h5" )
                candidates.push_back( e.path() );
    std::string best;
    long best_step = -1;
    for ( const auto& p : candidates )
    {
        const long step = checkpointStep( p.string() );
        if ( step > best_step )
        {
            best_step = step;
            best = p.string();
        }
    }
    return best;
}

} // namespace kmps
