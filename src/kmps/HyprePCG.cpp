#include <kmps/HyprePCG.hpp>

#include <stdexcept>

#ifdef KMPS_HAVE_HYPRE
#include <HYPRE.h>
#include <HYPRE_IJ_mv.h>
#include <HYPRE_parcsr_ls.h>
#include <mpi.h>

#include <chrono>
#include <cstdlib>
#include <numeric>
#include <tuple>
#include <vector>
#endif

namespace kmps
{

#ifndef KMPS_HAVE_HYPRE

std::string hypreMissing()
{
    return "this kmps was built without hypre (install Debian's libhypre-dev and rebuild: cmake finds it)";
}

HyprePCG::HyprePCG( double, int, double ) { throw std::invalid_argument( hypreMissing() ); }

HypreResult HyprePCG::solve( int, const int*, const int*, const double*, const double*, double* ) const
{
    throw std::invalid_argument( hypreMissing() );
}

HypreResult HyprePCG::solve( int, int, int, const int*, const int*, const double*, const double*, double* ) const
{
    throw std::invalid_argument( hypreMissing() );
}

#else

std::string hypreMissing() { return ""; }

namespace
{
// MPI (which hypre needs) is started on first use, as a singleton rank, and ended at exit
// (A run on several ranks has started MPI itself: hypre is then initialized once.)
void ensureMpi()
{
    static bool hypre_started = false;
    int started = 0;
    MPI_Initialized( &started );
    if ( started )
    {
        if ( !hypre_started )
            HYPRE_Init();
        hypre_started = true;
        return;
    }
    MPI_Init( nullptr, nullptr );
    HYPRE_Init();
    hypre_started = true;
    std::atexit( [] {
        int finalized = 0;
        MPI_Finalized( &finalized );
        if ( !finalized )
        {
            HYPRE_Finalize();
            MPI_Finalize();
        }
    } );
}

void check( const HYPRE_Int code, const char* what )
{
    if ( code != 0 && !HYPRE_CheckError( code, HYPRE_ERROR_CONV ) )
    {
        HYPRE_ClearAllErrors();
        throw std::runtime_error( std::string( "hypre: " ) + what + " failed (error " + std::to_string( code ) + ")" );
    }
}

double seconds( std::chrono::steady_clock::time_point since )
{
    return std::chrono::duration<double>( std::chrono::steady_clock::now() - since ).count();
}
} // namespace

HyprePCG::HyprePCG( const double tolerance, const int max_iterations, const double strong_threshold )
    : _tolerance( tolerance )
    , _max_iterations( max_iterations )
    , _strong_threshold( strong_threshold )
{
    ensureMpi();
}

HypreResult HyprePCG::solve( const int n, const int* row_map, const int* columns, const double* values,
                             const double* b, double* x ) const
{
    return solve( static_cast<int>( MPI_Comm_c2f( MPI_COMM_SELF ) ), 0, n, row_map, columns, values, b, x );
}

HypreResult HyprePCG::solve( const int fortran_comm, const int first_row, const int n, const int* row_map,
                             const int* columns, const double* values, const double* b, double* x ) const
{
    static_assert( sizeof( HYPRE_BigInt ) == sizeof( int ) && sizeof( HYPRE_Int ) == sizeof( int ),
                   "kmps passes 32-bit indices to hypre" );
    HypreResult result;
    const auto start = std::chrono::steady_clock::now();
    const MPI_Comm comm = MPI_Comm_f2c( static_cast<MPI_Fint>( fortran_comm ) );
    std::vector<int> rows( n ), sizes( n );
    std::iota( rows.begin(), rows.end(), first_row );
    for ( int i = 0; i < n; ++i )
        sizes[i] = row_map[i + 1] - row_map[i];
    const int last_row = first_row + n - 1; // hypre's ranges are inclusive (an empty rank: last < first)

    HYPRE_IJMatrix A;
    check( HYPRE_IJMatrixCreate( comm, first_row, last_row, first_row, last_row, &A ), "IJMatrixCreate" );
    HYPRE_IJMatrixSetObjectType( A, HYPRE_PARCSR );
    HYPRE_IJMatrixSetRowSizes( A, sizes.data() );
    HYPRE_IJMatrixInitialize( A );
    check( HYPRE_IJMatrixSetValues( A, n, sizes.data(), rows.data(), columns, values ), "IJMatrixSetValues" );
    check( HYPRE_IJMatrixAssemble( A ), "IJMatrixAssemble" );
    HYPRE_ParCSRMatrix parcsr_A;
    HYPRE_IJMatrixGetObject( A, reinterpret_cast<void**>( &parcsr_A ) );

    HYPRE_IJVector vb, vx;
    HYPRE_ParVector par_b, par_x;
    for ( auto [v, data, par] : { std::tuple{ &vb, b, &par_b }, std::tuple{ &vx, static_cast<const double*>( x ), &par_x } } )
    {
        HYPRE_IJVectorCreate( comm, first_row, last_row, v );
        HYPRE_IJVectorSetObjectType( *v, HYPRE_PARCSR );
        HYPRE_IJVectorInitialize( *v );
        HYPRE_IJVectorSetValues( *v, n, rows.data(), data );
        HYPRE_IJVectorAssemble( *v );
        HYPRE_IJVectorGetObject( *v, reinterpret_cast<void**>( par ) );
    }

    HYPRE_Solver amg, pcg;
    HYPRE_BoomerAMGCreate( &amg );
    HYPRE_BoomerAMGSetCoarsenType( amg, 10 ); // HMIS
    HYPRE_BoomerAMGSetInterpType( amg, 6 );   // extended+i
    HYPRE_BoomerAMGSetPMaxElmts( amg, 4 );
    HYPRE_BoomerAMGSetRelaxType( amg, 6 );    // symmetric hybrid Gauss-Seidel: a symmetric preconditioner
    HYPRE_BoomerAMGSetNumSweeps( amg, 1 );
    HYPRE_BoomerAMGSetStrongThreshold( amg, _strong_threshold );
    HYPRE_BoomerAMGSetMaxIter( amg, 1 );
    HYPRE_BoomerAMGSetTol( amg, 0.0 );
    HYPRE_BoomerAMGSetPrintLevel( amg, 0 );
    HYPRE_ParCSRPCGCreate( comm, &pcg );
    HYPRE_PCGSetTol( pcg, _tolerance );
    HYPRE_PCGSetMaxIter( pcg, _max_iterations );
    HYPRE_PCGSetTwoNorm( pcg, 1 ); // ||r|| / ||b||, as the scaled CG
    HYPRE_PCGSetPrintLevel( pcg, 0 );
    HYPRE_PCGSetPrecond( pcg, reinterpret_cast<HYPRE_PtrToSolverFcn>( HYPRE_BoomerAMGSolve ),
                         reinterpret_cast<HYPRE_PtrToSolverFcn>( HYPRE_BoomerAMGSetup ), amg );
    check( HYPRE_ParCSRPCGSetup( pcg, parcsr_A, par_b, par_x ), "PCG setup" );
    result.setup_seconds = seconds( start );
    const auto solve_start = std::chrono::steady_clock::now();
    check( HYPRE_ParCSRPCGSolve( pcg, parcsr_A, par_b, par_x ), "PCG solve" );
    result.solve_seconds = seconds( solve_start );
    HYPRE_Int iterations = 0;
    HYPRE_PCGGetNumIterations( pcg, &iterations );
    HYPRE_PCGGetFinalRelativeResidualNorm( pcg, &result.residual );
    result.iterations = iterations;
    result.converged = result.residual <= _tolerance;
    HYPRE_IJVectorGetValues( vx, n, rows.data(), x );

    HYPRE_ParCSRPCGDestroy( pcg );
    HYPRE_BoomerAMGDestroy( amg );
    HYPRE_IJVectorDestroy( vb );
    HYPRE_IJVectorDestroy( vx );
    HYPRE_IJMatrixDestroy( A );
    return result;
}

#endif

} // namespace kmps
