#include <kmps/mpi/FramesOnRanks.hpp>

#include <kmps/io/FrameFile.hpp>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <numeric>
#include <stdexcept>
#include <vector>

#ifndef H5_HAVE_PARALLEL
#error "kmps' MPI build needs an MPI build of HDF5 (Debian: libhdf5-openmpi-dev); CMakeLists.txt checks for it"
#endif

namespace kmps::mpi
{
namespace
{

int rankOf( MPI_Comm comm )
{
    int rank = 0;
    MPI_Comm_rank( comm, &rank );
    return rank;
}

int sizeOf( MPI_Comm comm )
{
    int size = 1;
    MPI_Comm_size( comm, &size );
    return size;
}

// Sends `per` values of particle order[k] to the rank it is counted under in `send` (order: the particles by
// destination rank), and returns what this rank receives, by source rank.
template <class T>
std::vector<T> allToAll( MPI_Comm comm, const std::vector<T>& values, const int per, const std::vector<int>& order,
                         const std::vector<int>& send, const std::vector<int>& receive, const MPI_Datatype type )
{
    const int size = static_cast<int>( send.size() );
    std::vector<int> send_counts( size ), send_displs( size, 0 ), receive_counts( size ), receive_displs( size, 0 );
    for ( int r = 0; r < size; ++r )
    {
        send_counts[r] = per * send[r];
        receive_counts[r] = per * receive[r];
    }
    for ( int r = 1; r < size; ++r )
    {
        send_displs[r] = send_displs[r - 1] + send_counts[r - 1];
        receive_displs[r] = receive_displs[r - 1] + receive_counts[r - 1];
    }
    std::vector<T> packed;
    packed.reserve( order.size() * per );
    for ( const int i : order )
        for ( int a = 0; a < per; ++a )
            packed.push_back( values[static_cast<std::size_t>( per ) * i + a] );
    std::vector<T> out( static_cast<std::size_t>( receive_displs[size - 1] + receive_counts[size - 1] ) );
    // MPI wants a valid buffer even where a count is zero.
    T none{};
    MPI_Alltoallv( packed.empty() ? &none : packed.data(), send_counts.data(), send_displs.data(), type,
                   out.empty() ? &none : out.data(), receive_counts.data(), receive_displs.data(), type, comm );
    return out;
}

} // namespace

FrameBlock frameBlock( MPI_Comm comm, const HostParticles& owned )
{
    const int size = sizeOf( comm );
    const int n = owned.size();
    std::int64_t bound = 0;
    for ( const std::int64_t id : owned.id )
        bound = std::max( bound, id + 1 );
    MPI_Allreduce( MPI_IN_PLACE, &bound, 1, MPI_INT64_T, MPI_MAX, comm );

    // Rank r writes the ids in [r bound / size, (r + 1) bound / size).
    std::vector<int> destination( n ), send( size, 0 ), receive( size, 0 );
    for ( int i = 0; i < n; ++i )
    {
        const std::int64_t r = owned.id[i] * size / bound;
        destination[i] = static_cast<int>( std::min<std::int64_t>( r, size - 1 ) );
        ++send[destination[i]];
    }
    std::vector<int> order( n );
    std::iota( order.begin(), order.end(), 0 );
    std::stable_sort( order.begin(), order.end(), [&]( int a, int b ) { return destination[a] < destination[b]; } );
    MPI_Alltoall( send.data(), 1, MPI_INT, receive.data(), 1, MPI_INT, comm );

    HostParticles got;
    got.dim = owned.dim;
    got.x = allToAll( comm, owned.x, 3, order, send, receive, MPI_DOUBLE );
    got.u = allToAll( comm, owned.u, 3, order, send, receive, MPI_DOUBLE );
    got.p = allToAll( comm, owned.p, 1, order, send, receive, MPI_DOUBLE );
    got.density = allToAll( comm, owned.density, 1, order, send, receive, MPI_DOUBLE );
    got.type = allToAll( comm, owned.type, 1, order, send, receive, MPI_INT );
    got.id = allToAll( comm, owned.id, 1, order, send, receive, MPI_INT64_T );

    std::vector<int> by_id( got.size() );
    std::iota( by_id.begin(), by_id.end(), 0 );
    std::sort( by_id.begin(), by_id.end(), [&]( int a, int b ) { return got.id[a] < got.id[b]; } );
    FrameBlock block;
    block.particles.dim = owned.dim;
    for ( const int i : by_id )
        block.particles.append( got, i );

    long count = block.particles.size(), first = 0, rows = 0;
    MPI_Exscan( &count, &first, 1, MPI_LONG, MPI_SUM, comm );
    if ( rankOf( comm ) == 0 )
        first = 0; // MPI_Exscan leaves rank 0's result undefined
    MPI_Allreduce( &count, &rows, 1, MPI_LONG, MPI_SUM, comm );
    block.first_row = first;
    block.rows = rows;
    return block;
}

HostParticles gatherFluidToRoot( MPI_Comm comm, const HostParticles& owned )
{
    const int size = sizeOf( comm ), rank = rankOf( comm );
    std::vector<double> x;
    std::vector<std::int64_t> id;
    for ( int i = 0; i < owned.size(); ++i )
        if ( owned.type[i] == Fluid )
        {
            x.insert( x.end(), owned.x.begin() + 3 * i, owned.x.begin() + 3 * i + 3 );
            id.push_back( owned.id[i] );
        }
    int n = static_cast<int>( id.size() );
    std::vector<int> counts( size ), displs( size, 0 );
    MPI_Gather( &n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, comm );
    for ( int r = 1; r < size; ++r )
        displs[r] = displs[r - 1] + counts[r - 1];
    const int total = rank == 0 ? displs[size - 1] + counts[size - 1] : 0;
    std::vector<std::int64_t> all_id( total );
    std::vector<double> all_x( 3 * static_cast<std::size_t>( total ) );
    std::vector<int> counts3( size ), displs3( size );
    for ( int r = 0; r < size; ++r )
    {
        counts3[r] = 3 * counts[r];
        displs3[r] = 3 * displs[r];
    }
    double none = 0.0;
    std::int64_t none_id = 0;
    MPI_Gatherv( id.empty() ? &none_id : id.data(), n, MPI_INT64_T, all_id.empty() ? &none_id : all_id.data(),
                 counts.data(), displs.data(), MPI_INT64_T, 0, comm );
    MPI_Gatherv( x.empty() ? &none : x.data(), 3 * n, MPI_DOUBLE, all_x.empty() ? &none : all_x.data(),
                 counts3.data(), displs3.data(), MPI_DOUBLE, 0, comm );
    HostParticles fluid;
    fluid.dim = owned.dim;
    if ( rank != 0 )
        return fluid;
    std::vector<int> order( total );
    std::iota( order.begin(), order.end(), 0 );
    std::sort( order.begin(), order.end(), [&]( int a, int b ) { return all_id[a] < all_id[b]; } );
    HostParticles gathered;
    gathered.dim = owned.dim;
    gathered.x = std::move( all_x );
    gathered.id = std::move( all_id );
    gathered.type.assign( total, Fluid );
    for ( const int i : order )
        fluid.append( gathered, i );
    return fluid;
}

void writeFrameOnRanks( MPI_Comm comm, const std::string& rank0_path, const HostParticles& owned, const double time,
                        const long step, const SurfaceMesh* surface )
{
    using namespace hdf5;
    const int rank = rankOf( comm );
    // The name is rank 0's (a continued run counts the frames it keeps there).
    std::string path = rank0_path;
    int length = static_cast<int>( path.size() );
    MPI_Bcast( &length, 1, MPI_INT, 0, comm );
    path.resize( length );
    MPI_Bcast( path.data(), length, MPI_CHAR, 0, comm );
    const FrameBlock block = frameBlock( comm, owned );

    // The surface as rank 0 has it: every rank creates its datasets (collective), rank 0 writes their arrays.
    long sizes[3] = { 0, 0, 0 }; // has one, vertices, cells
    SurfaceMesh shape;
    double attributes[3] = { 0.0, 0.0, 0.0 };
    if ( rank == 0 && surface )
    {
        sizes[0] = 1;
        sizes[1] = surface->numVertices();
        sizes[2] = surface->numCells();
        shape.dim = surface->dim;
        attributes[0] = surface->level;
        attributes[1] = surface->spacing;
        attributes[2] = surface->radius;
    }
    MPI_Bcast( sizes, 3, MPI_LONG, 0, comm );
    MPI_Bcast( attributes, 3, MPI_DOUBLE, 0, comm );
    MPI_Bcast( &shape.dim, 1, MPI_INT, 0, comm );
    shape.level = attributes[0];
    shape.spacing = attributes[1];
    shape.radius = attributes[2];
    FrameSurface frame_surface;
    if ( sizes[0] )
        frame_surface = FrameSurface{ rank == 0 ? surface : &shape, static_cast<hsize_t>( sizes[1] ),
                                      static_cast<hsize_t>( sizes[2] ), rank == 0 };

    const std::string tmp = path + ".part";
    const hid_t access = H5Pcreate( H5P_FILE_ACCESS );
    check( H5Pset_fapl_mpio( access, comm, MPI_INFO_NULL ), "setting MPI-IO for " + tmp );
    const hid_t file = H5Fcreate( tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, access );
    H5Pclose( access );
    if ( file < 0 )
        throw std::runtime_error( "HDF5: cannot create " + tmp + " on every rank" );
    const hid_t transfer = H5Pcreate( H5P_DATASET_XFER );
    try
    {
        check( H5Pset_dxpl_mpio( transfer, H5FD_MPIO_COLLECTIVE ), "setting collective writes" );
        writeFrameInto( file, transfer, block.particles,
                        FrameRows{ static_cast<hsize_t>( block.rows ), static_cast<hsize_t>( block.first_row ) }, time,
                        step, owned.dim, frame_surface );
    }
    catch ( ... )
    {
        H5Pclose( transfer );
        H5Fclose( file );
        throw;
    }
    H5Pclose( transfer );
    check( H5Fclose( file ), "closing " + tmp );
    // Every rank has closed the file (H5Fclose is collective) before it takes its name.
    if ( rank == 0 && std::rename( tmp.c_str(), path.c_str() ) != 0 )
    {
        std::remove( tmp.c_str() );
        throw std::runtime_error( "cannot rename " + tmp + " to " + path );
    }
}

} // namespace kmps::mpi
