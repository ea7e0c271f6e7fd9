// kmps_mpi_decompose CASE.toml [--set KEY=VALUE ...]: the block decomposition of a case's domain box over the
// ranks of mpirun, one line per rank; a rank count the case cannot use is refused with its message (exit 2).
#include <kmps/io/Case.hpp>
#include <kmps/mpi/Decomposition.hpp>

#include <Kokkos_Core.hpp>
#include <mpi.h>

#include <cstdio>
#include <string>
#include <vector>

int main( int argc, char* argv[] )
{
    MPI_Init( &argc, &argv );
    int rank = 0, size = 1;
    MPI_Comm_rank( MPI_COMM_WORLD, &rank );
    MPI_Comm_size( MPI_COMM_WORLD, &size );
    int status = 0;
    std::vector<std::string> overrides;
    std::string path;
    for ( int k = 1; k < argc; ++k )
    {
        const std::string a = argv[k];
        if ( a == "--set" && k + 1 < argc )
            overrides.push_back( argv[++k] );
        else if ( path.empty() )
            path = a;
        else
            status = 2;
    }
    if ( path.empty() || status )
    {
        if ( rank == 0 )
            std::fprintf( stderr, "usage: kmps_mpi_decompose CASE.toml [--set KEY=VALUE ...]\n" );
        MPI_Finalize();
        return 2;
    }
    try
    {
        const kmps::Case c = kmps::readCase( path, overrides );
        const auto d = kmps::mpi::decomposeCase( MPI_COMM_WORLD, c );
        if ( rank == 0 )
            std::printf( "%s\n", d.describe().c_str() );
        for ( int r = 0; r < size; ++r )
        {
            MPI_Barrier( MPI_COMM_WORLD );
            if ( r != rank )
                continue;
            const auto b = d.block( rank );
            std::printf( "rank %d: [%g, %g] x [%g, %g] x [%g, %g] m, %zu neighbour ranks\n", rank, b.lo[0], b.hi[0],
                         b.lo[1], b.hi[1], b.lo[2], b.hi[2], d.neighbors().size() - 1 );
            std::fflush( stdout );
        }
    }
    catch ( const kmps::CaseError& e )
    {
        if ( rank == 0 )
            std::fprintf( stderr, "%s\n", e.what() );
        status = 2;
    }
    catch ( const kmps::mpi::DecompositionError& e )
    {
        if ( rank == 0 )
            std::fprintf( stderr, "%s\n", e.what() );
        status = 2;
    }
    MPI_Finalize();
    return status;
}
