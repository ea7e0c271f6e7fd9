#include <kmps/mpi/RunOnRanks.hpp>

#include <kmps/Solver.hpp>
#include <kmps/mpi/Decomposition.hpp>
#include <kmps/mpi/DistributedSolver.hpp>
#include <kmps/mpi/FramesOnRanks.hpp>

#include <Kokkos_Core.hpp>
#include <mpi.h>

#include <algorithm>
#include <cstdio>
#include <memory>

namespace kmps::mpi
{

std::string checkRanks( const Case& c, const std::string& backend )
{
    if ( backend != enabledBackends().front() )
        return "run: on several ranks kmps runs on the default backend (" + enabledBackends().front() +
               "), not --backend " + backend;
    try
    {
        DistributedSolver<Kokkos::DefaultExecutionSpace>::refuseUnsupported( c );
        decomposeCase( MPI_COMM_WORLD, c );
    }
    catch ( const std::exception& e )
    {
        const std::string what = e.what();
        return "run: " + ( what.rfind( "kmps: ", 0 ) == 0 ? what.substr( 6 ) : what );
    }
    return "";
}

int runCaseOnRanks( const Case& c, RunOptions options, const Checkpoint* from )
{
    int rank = 0, size = 1;
    MPI_Comm_rank( MPI_COMM_WORLD, &rank );
    MPI_Comm_size( MPI_COMM_WORLD, &size );
    options.root = rank == 0;
    options.make_solver = []( const Case& k, const HostParticles& initial ) -> std::unique_ptr<SolverBase> {
        return std::make_unique<DistributedSolver<Kokkos::DefaultExecutionSpace>>( MPI_COMM_WORLD, k, initial );
    };
    options.any_rank = []( const bool flag ) {
        int mine = flag ? 1 : 0, any = 0;
        MPI_Allreduce( &mine, &any, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD );
        return any != 0;
    };
    options.ranks_note = decomposeCase( MPI_COMM_WORLD, c ).describe();
    using Distributed = DistributedSolver<Kokkos::DefaultExecutionSpace>;
    options.surface_fluid = []( const SolverBase& base ) {
        return gatherFluidToRoot( MPI_COMM_WORLD, dynamic_cast<const Distributed&>( base ).ownedParticles() );
    };
    options.write_frame = []( const SolverBase& base, const std::string& path, const long step,
                              const SurfaceMesh* surface ) {
        const auto& solver = dynamic_cast<const Distributed&>( base );
        writeFrameOnRanks( MPI_COMM_WORLD, path, solver.ownedParticles(), solver.time(), step, surface );
    };
    options.on_finish = [rank, size]( const SolverBase& base, const double wall ) {
        const auto& solver = dynamic_cast<const DistributedSolver<Kokkos::DefaultExecutionSpace>&>( base );
        const PhaseTimes& t = solver.phaseTimes();
        const long steps = std::max( 1L, t.steps );
        // Per step and rank: the largest and the mean over the ranks.
        const double mine[] = { t.neighbors, t.halo,        t.migrate,       t.density,
                                t.assembly,  t.solve,       t.update,        t.halo_bytes,
                                t.migrate_bytes, double( t.messages ), double( t.allreduces ),
                                double( solver.ownedFluid() ), double( solver.owned() ), double( solver.ghosts() ) };
        constexpr int count = sizeof( mine ) / sizeof( mine[0] );
        double most[count], sum[count];
        MPI_Reduce( mine, most, count, MPI_DOUBLE, MPI_MAX, 0, MPI_COMM_WORLD );
        MPI_Reduce( mine, sum, count, MPI_DOUBLE, MPI_SUM, 0, MPI_COMM_WORLD );
        if ( rank != 0 )
            return;
        static const char* const names[] = { "neighbor lists", "halo (gathers, rebuilds)", "migration",
                                             "number density", "PPE assembly", "CG (distributed)",
                                             "prediction, correction" };
        std::printf( "kmps: on %d ranks, per step (largest rank / mean of the ranks), %ld steps in %.2f s wall:\n",
                     size, steps, wall );
        for ( int k = 0; k < 7; ++k )
            std::printf( "kmps:   %-26s %8.3f / %8.3f ms\n", names[k], 1e3 * most[k] / steps,
                         1e3 * sum[k] / size / steps );
        std::printf( "kmps:   sent to other ranks: halo %.1f / %.1f kB, migration %.2f / %.2f kB, %.0f / %.1f "
                     "messages, %.0f allreduces\n",
                     most[7] / steps / 1e3, sum[7] / size / steps / 1e3, most[8] / steps / 1e3,
                     sum[8] / size / steps / 1e3, most[9] / steps, sum[9] / size / steps, most[10] / steps );
        std::printf( "kmps:   at the end: fluid per rank max/mean %.2f, particles %.0f / %.1f owned, %.0f / %.1f "
                     "ghosts\n",
                     sum[11] > 0.0 ? most[11] * size / sum[11] : 0.0, most[12], sum[12] / size, most[13],
                     sum[13] / size );
        if ( t.amg_setup > 0.0 )
            std::printf( "kmps:   of the solve, hypre's matrix transfer and AMG setup %.3f ms per step (rank 0)\n",
                         1e3 * t.amg_setup / steps );
        if ( t.rebalances > 0 )
            std::printf( "kmps:   fluid per rank max/mean at the %ld balance checks (before the faces move): mean "
                         "%.2f, worst %.2f; %ld moved the faces\n",
                         t.rebalances, t.imbalance_sum / t.rebalances, t.imbalance_max, t.faces_moved );
    };
    // Every rank has passed its checks before the root clears an earlier run (--overwrite).
    MPI_Barrier( MPI_COMM_WORLD );
    int code = 0;
    try
    {
        code = runCase( c, options, from );
    }
    catch ( const std::exception& e )
    {
        // The other ranks would wait for this one in their next collective call: the whole run stops here.
        std::fprintf( stderr, "kmps: rank %d: %s; stopping all %d ranks\n", rank, e.what(), size );
        std::fflush( stderr );
        MPI_Abort( MPI_COMM_WORLD, 1 );
    }
    // A failure on one rank (an exception) is every rank's.
    MPI_Allreduce( MPI_IN_PLACE, &code, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD );
    return code;
}

} // namespace kmps::mpi
