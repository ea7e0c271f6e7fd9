#pragma once
// Small HDF5 helpers shared by the frame and checkpoint files: datasets of one or two dimensions, scalar
// attributes, every failure thrown with what was being done.
#include <hdf5.h>

#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

namespace kmps
{
namespace hdf5
{

inline void check( const herr_t status, const std::string& what )
{
    if ( status < 0 )
        throw std::runtime_error( "HDF5: " + what + " failed" );
}

// A dataset of rows x cols (one dimension when cols = 1), of which this writer writes rows first .. first + count - 1
// from `data` with the transfer properties `transfer` (H5P_DEFAULT; collective MPI-IO where several ranks each
// write their rows of one file: every rank creates the dataset, also one with count = 0).
template <class T>
void writeRows( const hid_t where, const char* name, const hid_t type, const T* data, const hsize_t rows,
                const hsize_t cols, const hsize_t first, const hsize_t count, const hid_t transfer = H5P_DEFAULT )
{
    const int dims = cols > 1 ? 2 : 1;
    const hsize_t extent[2] = { rows, cols };
    const hid_t file_space = H5Screate_simple( dims, extent, nullptr );
    const hid_t set = H5Dcreate2( where, name, type, file_space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT );
    if ( set < 0 )
    {
        H5Sclose( file_space );
        throw std::runtime_error( std::string( "HDF5: cannot create dataset " ) + name );
    }
    const hsize_t start[2] = { first, 0 }, block[2] = { count > 0 ? count : 1, cols };
    const hid_t memory_space = H5Screate_simple( dims, block, nullptr );
    if ( count > 0 )
        H5Sselect_hyperslab( file_space, H5S_SELECT_SET, start, nullptr, block, nullptr );
    else
    {
        H5Sselect_none( file_space );
        H5Sselect_none( memory_space );
    }
    const T none{};
    const herr_t status = H5Dwrite( set, type, memory_space, file_space, transfer, count > 0 ? data : &none );
    H5Sclose( memory_space );
    H5Dclose( set );
    H5Sclose( file_space );
    check( status, std::string( "writing " ) + name );
}

template <class T>
void writeDataset( const hid_t file, const char* name, const hid_t type, const T* data, const hsize_t rows,
                   const hsize_t cols )
{
    writeRows( file, name, type, data, rows, cols, 0, rows );
}

// Opens a file for reading, with HDF5's own error printing silenced: a failure is reported once, by the caller.
inline hid_t openForReading( const std::string& path )
{
    H5Eset_auto2( H5E_DEFAULT, nullptr, nullptr );
    const hid_t file = H5Fopen( path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT );
    if ( file < 0 )
        throw std::runtime_error( path + ": not a readable HDF5 file" );
    return file;
}

// The first dimension of a dataset (its rows), without reading it.
inline hsize_t datasetRows( const hid_t file, const std::string& path, const char* name )
{
    const hid_t set = H5Dopen2( file, name, H5P_DEFAULT );
    if ( set < 0 )
        throw std::runtime_error( path + ": no dataset '" + name + "'" );
    const hid_t space = H5Dget_space( set );
    hsize_t dims[2] = { 0, 1 };
    H5Sget_simple_extent_dims( space, dims, nullptr );
    H5Sclose( space );
    H5Dclose( set );
    return dims[0];
}

template <class T>
std::vector<T> readDataset( const hid_t file, const std::string& path, const char* name, const hid_t type,
                            const hsize_t cols )
{
    std::vector<T> data( datasetRows( file, path, name ) * cols );
    const hid_t set = H5Dopen2( file, name, H5P_DEFAULT );
    if ( !data.empty() )
        check( H5Dread( set, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data() ), path + ": reading " + name );
    H5Dclose( set );
    return data;
}

template <class T>
void writeAttribute( const hid_t file, const char* name, const hid_t type, const T value )
{
    const hid_t space = H5Screate( H5S_SCALAR );
    const hid_t attr = H5Acreate2( file, name, type, space, H5P_DEFAULT, H5P_DEFAULT );
    check( H5Awrite( attr, type, &value ), std::string( "writing attribute " ) + name );
    H5Aclose( attr );
    H5Sclose( space );
}

template <class T>
T readAttribute( const hid_t file, const std::string& path, const char* name, const hid_t type )
{
    T value{};
    const hid_t attr = H5Aopen( file, name, H5P_DEFAULT );
    if ( attr < 0 )
        throw std::runtime_error( path + ": no attribute '" + name + "'" );
    check( H5Aread( attr, type, &value ), path + ": reading attribute " + name );
    H5Aclose( attr );
    return value;
}

// An HDF5 file built in memory (the core driver, no backing store) and written out in one go by saveFile: a full
// disk is then an error of our own write, reported with the file's name and cleaned up, never an HDF5 file whose
// close failed (libhdf5 crashes at exit on one).
inline hid_t createFileInMemory( const std::string& path )
{
    const hid_t fapl = H5Pcreate( H5P_FILE_ACCESS );
    check( H5Pset_fapl_core( fapl, 1 << 20, 0 ), "setting the core driver for " + path );
    const hid_t file = H5Fcreate( path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl );
    H5Pclose( fapl );
    if ( file < 0 )
        throw std::runtime_error( "HDF5: cannot create " + path + " in memory" );
    return file;
}

// Closes `file` and writes its image to path + ".part", then renames it to path: the file is whole or absent.
inline void saveFile( const hid_t file, const std::string& path )
{
    std::vector<char> image;
    if ( H5Fflush( file, H5F_SCOPE_GLOBAL ) >= 0 )
    {
        const ssize_t size = H5Fget_file_image( file, nullptr, 0 );
        if ( size > 0 )
        {
            image.resize( static_cast<std::size_t>( size ) );
            if ( H5Fget_file_image( file, image.data(), image.size() ) != size )
                image.clear();
        }
    }
    H5Fclose( file );
    if ( image.empty() )
        throw std::runtime_error( "HDF5: cannot form the image of " + path );
    const std::string tmp = path + ".part";
    std::FILE* out = std::fopen( tmp.c_str(), "wb" );
    if ( !out )
        throw std::runtime_error( "cannot create " + tmp );
    const bool written = std::fwrite( image.data(), 1, image.size(), out ) == image.size();
    const bool closed = std::fclose( out ) == 0;
    if ( !written || !closed )
    {
        std::remove( tmp.c_str() );
        throw std::runtime_error( "cannot write " + path + " (disk full?)" );
    }
    if ( std::rename( tmp.c_str(), path.c_str() ) != 0 )
    {
        std::remove( tmp.c_str() );
        throw std::runtime_error( "cannot rename " + tmp + " to " + path );
    }
}

} // namespace hdf5
} // namespace kmps
