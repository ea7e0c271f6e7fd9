#pragma once
// The MPS step on several ranks: the five stages of Solver (impl/SolverImpl.hpp) on each rank's owned particles,
// with the ghosts of DistributedParticles brought up to date wherever a stage reads a neighbor's value that has
// changed since. The halo (width: the largest radius + the skin) and both neighbor lists (each radius + the skin)
// are built together, and serve while no fluid particle has moved half the skin since, as the single-node Verlet
// lists do; until then a change reaches the ghosts by a gather through the same halo, after that the particles
// migrate to their owners and halo and lists are built anew (updateGhosts). One step:
//   prediction   viscosity (velocity list) and gravity on the owned fluid, x* and u* to the ghosts; collisions
//                (pressure list), and x*, u* to the ghosts again;
//   density      n* of the owned fluid and wall rows at x*, then on the ghosts (the free-surface rule reads a
//                ghost's n*);
//   PPE          the rows of the owned unknowns (DistributedPressure.hpp), the source of Eq. 7 (or the standard
//                one), the distributed scaled CG warm-started from p^k;
//   correction   p to the ghosts, Eq. 5 and the update of the owned fluid; x^{k+1} to the ghosts (every
//                parallel.rebalance_interval steps new block faces and a migration), n^{k+1}.
// The state between steps lives in the particles' AoSoA (x, u, p, n^k, n^{k-1}, type, id), so that a migration
// carries all of it; the stages run on plain Views of the local particles (owned: fluid, wall, dummy; then the
// ghosts), copied from and to it.
// What it runs: the paper's schemes (weights, radii, sources, collisions, clamping, compressibility, the
// corrected gradient) with the scaled CG or hypre's AMG-PCG. Particle shifting, deflation and SSOR-PCG are refused.
#include <kmps/Density.hpp>
#include <kmps/Diagnostics.hpp>
#include <kmps/Geometry.hpp>
#include <kmps/HyprePCG.hpp>
#include <kmps/Lattice.hpp>
#include <kmps/NeighborList.hpp>
#include <kmps/PressurePoisson.hpp>
#include <kmps/Solver.hpp>
#include <kmps/Update.hpp>
#include <kmps/mpi/Decomposition.hpp>
#include <kmps/mpi/DistributedCG.hpp>
#include <kmps/mpi/DistributedParticles.hpp>
#include <kmps/mpi/DistributedPressure.hpp>

#include <Cabana_Core.hpp>
#include <mpi.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace kmps::mpi
{

// Wall time per phase on this rank [s], summed over the steps, and what crossed ranks.
struct PhaseTimes
{
    double neighbors = 0.0; // both lists, every build
    double halo = 0.0;      // gathers through the halo (x*, u*, n*, p) and the halo rebuilds
    double migrate = 0.0;   // migration to the owners and re-binning
    double density = 0.0;   // n* and n^{k+1}
    double assembly = 0.0;  // rows, global numbering, source
    double solve = 0.0;     // distributed scaled CG (or hypre's AMG-PCG, its setup included)
    double amg_setup = 0.0; // of which hypre's matrix transfer and AMG setup
    double update = 0.0;    // prediction, collisions, gradient and correction
    long steps = 0;
    long cg_iterations = 0;
    long halo_builds = 0; // migrations with a new halo and new lists (a fluid particle moved half the skin)
    // What this rank sent to other ranks (messages to itself not counted).
    double halo_bytes = 0.0;    // particles and fields to ghosts, the CG's search directions included
    double migrate_bytes = 0.0; // particles to new owners
    long messages = 0;          // point-to-point messages (halo gathers and migrations; not the allreduces)
    long rebalances = 0, faces_moved = 0; // balance checks, and those that moved a face
    // Fluid per rank, largest over mean, at each balance check before the faces move: summed, and the worst.
    double imbalance_sum = 0.0, imbalance_max = 0.0;
    long allreduces = 0;
};

// Completes a rank's partial front and probe sums over all ranks (Diagnostics.hpp's Combine).
struct RankCombine
{
    MPI_Comm comm;
    void max( double& v ) const { MPI_Allreduce( MPI_IN_PLACE, &v, 1, MPI_DOUBLE, MPI_MAX, comm ); }
    void any( int* bins, const int n ) const { MPI_Allreduce( MPI_IN_PLACE, bins, n, MPI_INT, MPI_MAX, comm ); }
    void sum( double* v, const int n ) const { MPI_Allreduce( MPI_IN_PLACE, v, n, MPI_DOUBLE, MPI_SUM, comm ); }
};

template <class ExecutionSpace>
class DistributedSolver : public SolverBase
{
  public:
    using memory = Kokkos::Device<ExecutionSpace, typename ExecutionSpace::memory_space>;
    using particles_type = DistributedParticles<ExecutionSpace, memory>;
    using vector_view = Kokkos::View<double* [3], memory>;
    using double_view = Kokkos::View<double*, memory>;

    // The case's particles `all`, the same on every rank; each keeps those its block holds. Collective. Throws
    // DecompositionError for a rank count the case cannot use, std::invalid_argument for a case option that
    // the distributed step does not run.
    DistributedSolver( MPI_Comm comm, const Case& c, const HostParticles& all )
        : _case( c )
        , _op_velocity( makeOperator( c.weight, c.dim, c.l0, c.velocity_radius ) )
        , _op_pressure( makeOperator( c.weight, c.dim, c.l0, c.pressure_radius ) )
        , _particles( decomposeCase( comm, c ) )
        , _cg( c.cg_tolerance, c.cg_max_iterations )
    {
        refuseUnsupported( c );
        if ( c.pressure_solver == PressureSolver::AmgPcg )
            _hypre = std::make_unique<HyprePCG>( c.cg_tolerance, c.cg_max_iterations, c.dim == 2 ? 0.25 : 0.5 );
        const Box domain = domainBox( c );
        // The single-node solver's radii, to the bit (its cell order is the order of its checkpoints).
        _search_velocity = std::make_unique<NeighborSearch<ExecutionSpace, memory>>(
            domain, c.dim, ( std::max( c.velocity_radius, c.pressure_radius ) + c.neighbor_skin ) * c.l0, c.l0 );
        _search_pressure = std::make_unique<NeighborSearch<ExecutionSpace, memory>>(
            domain, c.dim, ( c.pressure_radius + c.neighbor_skin ) * c.l0, c.l0 );
        double g = 0.0;
        for ( int d = 0; d < 3; ++d )
            g += c.gravity[d] * c.gravity[d];
        _u_limit = g > 0.0 ? 10.0 * std::sqrt( 2.0 * std::sqrt( g ) * c.tank_size[c.dim - 1] )
                           : std::numeric_limits<double>::infinity();
        _total = all.size();
        _probe_ids = probeParticles( c, all );
        _particles.setOwnedFromAll( all );
        _particles.sortByCell();
        _particles.updateHalo();
        pull();
        if ( c.rebalance_interval > 0 && rebalance() )
            exchangeAll();
        // n^0 at the initial positions, kept as n^{k-1} too.
        timed( _times.density, [&] {
            numberDensity( ExecutionSpace(), _op_pressure, _s.x, _list_pressure, _s.density, pressureRows() );
        } );
        Kokkos::deep_copy( _s.density_prev, _s.density );
        _u_max = globalMaxSpeed();
    }

    int rank() const { return _particles.decomposition().rank(); }
    int ranks() const { return _particles.decomposition().size(); }
    const BlockDecomposition& decomposition() const { return _particles.decomposition(); }
    int owned() const { return _particles.owned(); }
    int ghosts() const { return _particles.ghosts(); }
    double time() const override { return _time; }
    int numParticles() const override { return _total; }
    long steps() const { return _step; }
    const PhaseTimes& phaseTimes() const { return _times; }

    // The fluid particles this rank owns (for the load balance).
    int ownedFluid() const
    {
        const auto type = _s.type;
        int count = 0;
        Kokkos::parallel_reduce(
            "kmps::mpi::owned_fluid", Kokkos::RangePolicy<ExecutionSpace>( 0, owned() ),
            KOKKOS_LAMBDA( const int i, int& sum ) { sum += type( i ) == Fluid ? 1 : 0; }, count );
        return count;
    }

    // One time step. Collective: every rank returns the same StepInfo, or throws the same BlowUp.
    StepInfo step() override
    {
        const Case& c = _case;
        const ExecutionSpace space;
        double dt = std::min( c.dt_max, c.diffusion_number * c.l0 * c.l0 / c.viscosity );
        if ( _u_max > 0.0 )
            dt = std::min( dt, c.courant * c.l0 / _u_max );
        if ( dt < c.dt_min )
        {
            std::ostringstream os;
            os << "blow-up before step " << _step + 1 << ", t = " << _time << " s: the CFL condition asks for dt = " << dt
               << " s, below time.dt_min = " << c.dt_min << " s (largest fluid speed " << _u_max << " m/s)";
            throw BlowUp( os.str() );
        }

        // 5a. Prediction at x^k with the velocity list (the halo and both lists hold at x^k: updateGhosts()).
        grow( _lap_u, owned(), "kmps::mpi::velocity_laplacian" );
        timed( _times.update, [&] {
            predict( space, _op_velocity, c.viscosity, c.gravity, dt, _s, _list_velocity, _lap_u, fluidRows() );
        } );
        updateGhosts();
        if ( c.collision )
        {
            const double distance = c.collision_distance * c.l0, wall = c.wall_collision_distance * c.l0;
            grow( _du, owned(), "kmps::mpi::collision_velocity" );
            timed( _times.update, [&] {
                // The pressure list holds every pair a collision can involve when its radius is the larger.
                collide( space, distance, wall, c.restitution, dt, _s,
                         std::max( distance, wall ) < _op_pressure.re ? _list_pressure : _list_velocity, _du,
                         fluidRows() );
            } );
            updateGhosts();
        }

        // 1-2 at x*: n* of the owned rows, then on the ghosts.
        grow( _n_star, local(), "kmps::mpi::number_density_predicted" );
        timed( _times.density, [&] {
            numberDensity( space, _op_pressure, _s.x, _list_pressure, _n_star, pressureRows() );
        } );
        timed( _times.halo, [&] { _scalar_halo.update( _n_star ); } );
        countHalo( sizeof( double ) );

        // 3. The PPE rows of the owned unknowns, Eq. 7's source, the distributed scaled CG from p^k.
        PressureParameters par{ c.source, c.beta, c.gamma, c.surface_threshold, c.density, c.compressibility };
        par.compressibility_walls = c.compressibility_walls;
        DistributedPressureSystem<ExecutionSpace, memory> system;
        double_view b, x;
        timed( _times.assembly, [&] {
            system = assemblePressureMatrix<ExecutionSpace, memory>( _op_pressure, par, dt, _particles, _s.x,
                                                                     _list_pressure, _s.type, _n_star );
            b = double_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::mpi::ppe::b" ), system.rows );
            x = system.columnVector( "kmps::mpi::ppe::x" );
            const auto particle_of = system.particle_of_row;
            const auto isolated = system.isolated;
            const auto n_star = _n_star, n_k = _s.density, n_prev = _s.density_prev, p = _s.p;
            const double n0 = _op_pressure.n0, beta = c.beta, gamma = c.gamma;
            const SourceKind source = c.source;
            Kokkos::parallel_for(
                "kmps::mpi::ppe::source", Kokkos::RangePolicy<ExecutionSpace>( 0, system.rows ),
                KOKKOS_LAMBDA( const int r ) {
                    const int i = particle_of( r );
                    b( r ) = isolated( r ) ? 0.0
                             : source == SourceKind::Standard
                                 ? standardSource( n_star( i ), n0, dt )
                                 : improvedSource( n_star( i ), n_k( i ), n_prev( i ), n0, beta, gamma, dt );
                    x( r ) = p( i );
                } );
        } );
        SolveInfo info;
        timed( _times.solve, [&] { info = _hypre ? solveByHypre( system, b, x ) : _cg.solve( system, b, x ); } );
        _times.amg_setup += info.setup_seconds;
        // Each product brings the search direction's ghost columns (one before the loop), each iteration two
        // allreduces (three at the start).
        for ( int e = 0; e <= info.iterations; ++e )
            countHalo( sizeof( double ) );
        _times.allreduces += 2 * info.iterations + 1 + 2; // and the numbering's exscan and sum

        // 4-5b. p on the owned particles (zero off the unknowns, clamped), on the ghosts, then Eq. 5 and the
        // correction of the owned fluid.
        timed( _times.update, [&] {
            const auto column_of = system.column_of;
            const auto p = _s.p;
            const auto type = _s.type;
            const bool clamp = c.clamp_negative_pressure;
            const int rows = system.rows;
            Kokkos::parallel_for(
                "kmps::mpi::ppe::scatter", Kokkos::RangePolicy<ExecutionSpace>( 0, owned() ),
                KOKKOS_LAMBDA( const int i ) {
                    const int r = column_of( i );
                    const double pi = r >= 0 && r < rows ? x( r ) : 0.0;
                    p( i ) = type( i ) == Dummy ? 0.0 : ( clamp && pi < 0.0 ? 0.0 : pi );
                } );
        } );
        timed( _times.halo, [&] { _scalar_halo.update( _s.p ); } );
        countHalo( sizeof( double ) );
        grow( _grad_p, owned(), "kmps::mpi::pressure_gradient" );
        timed( _times.update, [&] {
            correct( space, _op_pressure, c.density, dt, _s, _list_pressure, _grad_p, fluidRows(),
                     c.gradient == GradientKind::Corrected, system.column_of, {}, c.repulsion_from_all );
            holdInsideTank( space, tankWalls( c ), _s, fluidRows() );
        } );
        _time += dt;
        ++_step;

        // Owners of x^{k+1} (new faces every parallel.rebalance_interval steps), the new halo, and n^{k+1} (n^k
        // becomes n^{k-1}).
        if ( c.rebalance_interval > 0 && _step % c.rebalance_interval == 0 && rebalance() )
            exchangeAll();
        else
            updateGhosts();
        grow( _n_next, owned(), "kmps::mpi::number_density_next" );
        timed( _times.density, [&] {
            numberDensity( space, _op_pressure, _s.x, _list_pressure, _n_next, pressureRows() );
            const auto n_next = _n_next, n_k = _s.density, n_prev = _s.density_prev;
            Kokkos::parallel_for(
                "kmps::mpi::density::shift", Kokkos::RangePolicy<ExecutionSpace>( 0, pressureRows() ),
                KOKKOS_LAMBDA( const int i ) {
                    n_prev( i ) = n_k( i );
                    n_k( i ) = n_next( i );
                } );
        } );
        _u_max = globalMaxSpeed();
        ++_times.steps;
        _times.cg_iterations += info.iterations;

        StepInfo s;
        s.step = _step;
        s.time = _time;
        s.dt = dt;
        s.u_max = _u_max;
        s.unknowns = static_cast<int>( system.global_rows );
        s.cg = info;
        _unconverged = info.converged ? 0 : _unconverged + 1;
        s.escaped = checkHealth( info );
        return s;
    }

    // n^{k-1} of every particle, ordered by id as gatherAll(). Collective.
    std::vector<double> gatherAllPrev() const
    {
        pushOwned();
        auto host = Cabana::create_mirror_view_and_copy( Kokkos::HostSpace(), _particles.aosoa() );
        const auto prev = Cabana::slice<DensityPrev>( host );
        const auto id = Cabana::slice<Id>( host );
        std::vector<std::int64_t> ids( owned() );
        std::vector<double> values( owned() );
        for ( int i = 0; i < owned(); ++i )
        {
            ids[i] = id( i );
            values[i] = prev( i );
        }
        MPI_Comm comm = _particles.decomposition().comm();
        const int size = ranks();
        int n = owned();
        std::vector<int> counts( size ), displs( size, 0 );
        MPI_Allgather( &n, 1, MPI_INT, counts.data(), 1, MPI_INT, comm );
        for ( int r = 1; r < size; ++r )
            displs[r] = displs[r - 1] + counts[r - 1];
        const int total = displs[size - 1] + counts[size - 1];
        std::vector<std::int64_t> all_ids( total );
        std::vector<double> all_values( total );
        MPI_Allgatherv( ids.data(), n, MPI_INT64_T, all_ids.data(), counts.data(), displs.data(), MPI_INT64_T, comm );
        MPI_Allgatherv( values.data(), n, MPI_DOUBLE, all_values.data(), counts.data(), displs.data(), MPI_DOUBLE,
                        comm );
        std::vector<int> order( total );
        std::iota( order.begin(), order.end(), 0 );
        std::sort( order.begin(), order.end(), [&]( int a, int b ) { return all_ids[a] < all_ids[b]; } );
        std::vector<double> sorted( total );
        for ( int k = 0; k < total; ++k )
            sorted[k] = all_values[order[k]];
        return sorted;
    }

    // Every rank's owned particles on every rank, ordered by id (the state of a single-node solver's snapshot()).
    // Collective.
    HostParticles gatherAll() const
    {
        pushOwned();
        const HostParticles mine = _particles.toHost();
        MPI_Comm comm = _particles.decomposition().comm();
        const int size = ranks();
        int n = mine.size();
        std::vector<int> counts( size ), displs( size, 0 );
        MPI_Allgather( &n, 1, MPI_INT, counts.data(), 1, MPI_INT, comm );
        for ( int r = 1; r < size; ++r )
            displs[r] = displs[r - 1] + counts[r - 1];
        const int total = displs[size - 1] + counts[size - 1];
        auto gather = [&]( const auto& in, auto& out, const MPI_Datatype type, const int per ) {
            std::vector<int> c( size ), d( size );
            for ( int r = 0; r < size; ++r )
            {
                c[r] = per * counts[r];
                d[r] = per * displs[r];
            }
            out.resize( static_cast<std::size_t>( per ) * total );
            MPI_Allgatherv( in.data(), per * n, type, out.data(), c.data(), d.data(), type, comm );
        };
        HostParticles all;
        all.dim = mine.dim;
        gather( mine.x, all.x, MPI_DOUBLE, 3 );
        gather( mine.u, all.u, MPI_DOUBLE, 3 );
        gather( mine.p, all.p, MPI_DOUBLE, 1 );
        gather( mine.density, all.density, MPI_DOUBLE, 1 );
        gather( mine.type, all.type, MPI_INT, 1 );
        gather( mine.id, all.id, MPI_INT64_T, 1 );
        std::vector<int> order( total );
        std::iota( order.begin(), order.end(), 0 );
        std::sort( order.begin(), order.end(), [&]( int a, int b ) { return all.id[a] < all.id[b]; } );
        HostParticles sorted;
        sorted.dim = all.dim;
        for ( const int i : order )
            sorted.append( all, i );
        return sorted;
    }

    // This rank's owned particles (fluid, wall, dummy; each by cell), for the frames written by every rank.
    HostParticles ownedParticles() const
    {
        pushOwned();
        return _particles.toHost();
    }

    // Collective, as everything below.
    HostParticles snapshot() const override { return gatherAll(); }

    Front front() const override
    {
        const Box box = domainBox( _case );
        Particles<memory> mine = _s;
        mine.n = owned();
        return leadingEdge( ExecutionSpace(), mine, box.lo[0], box.hi[0], _case.l0, _case.front_gap,
                            0.5 * _case.tank_size[1], _case.front_band,
                            RankCombine{ _particles.decomposition().comm() } );
    }

    std::vector<ProbeReading> probes() const override
    {
        Particles<memory> mine = _s;
        mine.n = owned();
        std::vector<ProbeReading> r;
        for ( std::size_t k = 0; k < _case.probes.size(); ++k )
            r.push_back( readProbe( ExecutionSpace(), _op_pressure, mine, _case.probes[k].position, _probe_ids[k],
                                    RankCombine{ _particles.decomposition().comm() } ) );
        return r;
    }

    // The state in the single-node solver's order (fluid by id, then walls and dummies as it keeps them: by
    // type, by cell of its velocity list, by id), so that a checkpoint of either continues on the other, on any
    // rank count.
    SolverState state() const override
    {
        pushOwned();
        const HostParticles all = gatherAll();
        std::vector<double> prev = gatherAllPrev();
        const auto& search = *_search_velocity;
        std::vector<int> order( all.size() );
        std::iota( order.begin(), order.end(), 0 );
        auto key = [&]( const int i ) {
            return all.type[i] == Fluid ? -1L
                                        : static_cast<long>( all.type[i] ) * search.numCells() +
                                              search.cellOf( all.x[3 * i], all.x[3 * i + 1], all.x[3 * i + 2] );
        };
        std::stable_sort( order.begin(), order.end(), [&]( int a, int b ) { return key( a ) < key( b ); } );
        SolverState s;
        s.dim = _case.dim;
        s.step = _step;
        s.time = _time;
        s.u_max = _u_max;
        for ( const int i : order )
        {
            for ( int a = 0; a < 3; ++a )
            {
                s.x.push_back( all.x[3 * i + a] );
                s.u.push_back( all.u[3 * i + a] );
            }
            s.p.push_back( all.p[i] );
            s.density.push_back( all.density[i] );
            s.density_prev.push_back( prev[i] );
            s.type.push_back( all.type[i] );
            s.id.push_back( all.id[i] );
        }
        s.x_ref = s.x; // lists built at the current positions
        return s;
    }

    void restore( const SolverState& s ) override
    {
        if ( s.dim != _case.dim || s.size() != _total )
            throw std::runtime_error( "the checkpoint holds " + std::to_string( s.size() ) + " particles in " +
                                      std::to_string( s.dim ) + "D; this case has " + std::to_string( _total ) +
                                      " in " + std::to_string( _case.dim ) + "D" );
        const auto map = _particles.decomposition().map();
        HostParticles h;
        h.dim = s.dim;
        std::vector<double> prev;
        for ( int i = 0; i < s.size(); ++i )
        {
            if ( map.rankOf( s.x[3 * i], s.x[3 * i + 1], s.x[3 * i + 2] ) != rank() )
                continue;
            for ( int a = 0; a < 3; ++a )
            {
                h.x.push_back( s.x[3 * i + a] );
                h.u.push_back( s.u[3 * i + a] );
            }
            h.p.push_back( s.p[i] );
            h.density.push_back( s.density[i] );
            h.type.push_back( s.type[i] );
            h.id.push_back( s.id[i] );
            prev.push_back( s.density_prev[i] );
        }
        _particles.setOwned( h );
        auto host = Cabana::create_mirror_view_and_copy( Kokkos::HostSpace(), _particles.aosoa() );
        auto np = Cabana::slice<DensityPrev>( host );
        for ( std::size_t i = 0; i < prev.size(); ++i )
            np( i ) = prev[i];
        Cabana::deep_copy( _particles.aosoa(), host );
        _particles.sortByCell();
        _particles.updateHalo();
        pull();
        _step = s.step;
        _time = s.time;
        _u_max = s.u_max;
    }

    // The phases are always timed (fenced): a run on ranks reports them (phaseTimes()).
    void setProfiling( bool ) override {}
    StageTimes stageTimes() const override
    {
        StageTimes t;
        t.seconds[StageTimes::Neighbors] = _times.neighbors;
        t.seconds[StageTimes::Density] = _times.density;
        t.seconds[StageTimes::Assembly] = _times.assembly;
        t.seconds[StageTimes::Solve] = _times.solve;
        t.seconds[StageTimes::Correction] = _times.update;
        t.seconds[StageTimes::Reorder] = _times.migrate + _times.halo;
        t.steps = _times.steps;
        t.cg_iterations = _times.cg_iterations;
        return t;
    }
    std::size_t memoryBytes() const override { return 0; }
    double streamTriad( long, int ) const override { return 0.0; }
    double meetingSeconds( int ) const override { return 0.0; }

    static void refuseUnsupported( const Case& c )
    {
        // (a preset's key is named with the preset, which the user may not have set by hand)
        const std::string preset =
            c.preset == "paper" ? std::string()
                                : "; it comes with method.preset = \"" + c.preset +
                                      "\", and --set method.preset=paper runs the paper's scheme";
        auto refuse = [&]( const std::string& what ) {
            throw std::invalid_argument( what + " does not run on several ranks yet (the distributed step runs the "
                                                "paper's schemes with the scaled CG or hypre's AMG-PCG" +
                                         preset + ")" );
        };
        if ( c.shifting > 0.0 )
            refuse( "method.shifting (particle shifting)" );
        if ( c.deflation > 0.0 )
            refuse( "solver.deflation" );
        if ( c.wall_surface_distance > 0.0 )
            refuse( "method.wall_surface_distance" );
        if ( c.surface_cover > 0.0 )
            refuse( "method.surface_cover" );
        if ( !c.surface_density_term )
            refuse( "method.surface_density_term = false" );
        if ( c.laplacian_hydrostatic )
            refuse( "method.laplacian = \"hydrostatic\"" );
        if ( c.repulsion_hydrostatic )
            refuse( "method.repulsion_reference = \"hydrostatic\"" );
        if ( c.surface_pressure_hydrostatic )
            refuse( "method.surface_pressure = \"hydrostatic\"" );
        if ( c.source_density_compatible )
            refuse( "method.source_density = \"compatible\"" );
        if ( c.turbulence_sps )
            refuse( "method.turbulence = \"sps\"" );
        if ( c.source == SourceKind::Mixed )
            refuse( "method.source = \"mixed\"" );
        if ( c.pressure_solver == PressureSolver::SsorPcg )
            refuse( "solver.method = \"ssor-pcg\"" );
        if ( c.pressure_solver == PressureSolver::AmgPcg && !hypreMissing().empty() )
            throw std::invalid_argument( "solver.method = \"amg-pcg\": " + hypreMissing() );
    }

    // (Public because nvcc refuses device lambdas in private member functions.)
    int local() const { return _particles.size(); }

    // The AoSoA's local particles (owned and ghosts) into the stage Views.
    void pull()
    {
        const int n = local();
        growParticles( n );
        const auto& aosoa = _particles.aosoa();
        const auto sx = Cabana::slice<Position>( aosoa );
        const auto su = Cabana::slice<Velocity>( aosoa );
        const auto sp = Cabana::slice<Pressure>( aosoa );
        const auto snk = Cabana::slice<Density>( aosoa );
        const auto snp = Cabana::slice<DensityPrev>( aosoa );
        const auto stype = Cabana::slice<Type>( aosoa );
        const auto sid = Cabana::slice<Id>( aosoa );
        const Particles<memory> s = _s;
        Kokkos::parallel_for(
            "kmps::mpi::pull", Kokkos::RangePolicy<ExecutionSpace>( 0, n ), KOKKOS_LAMBDA( const int i ) {
                for ( int a = 0; a < 3; ++a )
                {
                    s.x( i, a ) = sx( i, a );
                    s.u( i, a ) = su( i, a );
                }
                s.p( i ) = sp( i );
                s.density( i ) = snk( i );
                s.density_prev( i ) = snp( i );
                s.type( i ) = stype( i );
                s.id( i ) = sid( i );
            } );
        _s.n = n;
        // The scalar fields' halo (n*, p): rows = owned particles, ghost columns = the ghosts in order.
        const int owned_count = owned(), ghost_count = ghosts();
        Kokkos::View<int*, memory> rows( "kmps::mpi::halo::owned", owned_count ),
            ghost( "kmps::mpi::halo::ghosts", ghost_count );
        Kokkos::parallel_for(
            "kmps::mpi::halo::identity", Kokkos::RangePolicy<ExecutionSpace>( 0, n ), KOKKOS_LAMBDA( const int i ) {
                if ( i < owned_count )
                    rows( i ) = i;
                else
                    ghost( i - owned_count ) = i;
            } );
        _scalar_halo = ColumnHalo<ExecutionSpace, memory, double>( _particles.halo(), rows, ghost, owned_count, ghost_count );
        Kokkos::deep_copy( _x_halo, _s.x );
        buildLists();
    }

    // The owned particles' state from the stage Views into the AoSoA.
    void pushOwned() const
    {
        auto& aosoa = _particles.aosoa();
        const auto sx = Cabana::slice<Position>( aosoa );
        const auto su = Cabana::slice<Velocity>( aosoa );
        const auto sp = Cabana::slice<Pressure>( aosoa );
        const auto snk = Cabana::slice<Density>( aosoa );
        const auto snp = Cabana::slice<DensityPrev>( aosoa );
        const Particles<memory> s = _s;
        Kokkos::parallel_for(
            "kmps::mpi::push", Kokkos::RangePolicy<ExecutionSpace>( 0, owned() ), KOKKOS_LAMBDA( const int i ) {
                for ( int a = 0; a < 3; ++a )
                {
                    sx( i, a ) = s.x( i, a );
                    su( i, a ) = s.u( i, a );
                }
                sp( i ) = s.p( i );
                snk( i ) = s.density( i );
                snp( i ) = s.density_prev( i );
            } );
        Kokkos::fence( "kmps::mpi::push" );
    }

    // The ghosts brought up to date after the owned particles moved. The halo (width: largest radius + skin) and
    // the lists (each radius + skin), built together at x_ref, hold every pair within each radius while no fluid
    // particle anywhere has moved half the skin since, as the single-node Verlet lists do: then x and u go to the
    // ghosts through the halo; else the particles go to their owners and halo and lists are built anew. Collective.
    void updateGhosts()
    {
        double moved = maxDisplacement( ExecutionSpace(), _s.x, _x_halo, fluidRows() );
        MPI_Allreduce( MPI_IN_PLACE, &moved, 1, MPI_DOUBLE, MPI_MAX, _particles.decomposition().comm() );
        ++_times.allreduces;
        if ( !verletListValid( moved, _case.neighbor_skin * _case.l0 ) )
        {
            exchangeAll();
            return;
        }
        timed( _times.halo, [&] {
            pushOwned();
            _particles.gather();
            pullGhostsMoving();
        } );
        countHalo( particle_bytes );
    }

    // x and u of the ghosts from the AoSoA (after a gather).
    void pullGhostsMoving()
    {
        const auto& aosoa = _particles.aosoa();
        const auto sx = Cabana::slice<Position>( aosoa );
        const auto su = Cabana::slice<Velocity>( aosoa );
        const auto x = _s.x, u = _s.u;
        Kokkos::parallel_for(
            "kmps::mpi::pull_ghosts", Kokkos::RangePolicy<ExecutionSpace>( owned(), local() ),
            KOKKOS_LAMBDA( const int i ) {
                for ( int a = 0; a < 3; ++a )
                {
                    x( i, a ) = sx( i, a );
                    u( i, a ) = su( i, a );
                }
            } );
    }

    // Every owned particle to the rank whose block holds it, re-binned, and a new halo with every field.
    void exchangeAll()
    {
        pushOwned();
        {
            // The owned particles that go elsewhere, and the ranks they go to (one message each way per neighbor).
            const auto x = _s.x;
            const auto map = _particles.decomposition().map();
            const int me = rank();
            int leaving = 0;
            Kokkos::parallel_reduce(
                "kmps::mpi::leaving", Kokkos::RangePolicy<ExecutionSpace>( 0, owned() ),
                KOKKOS_LAMBDA( const int i, int& sum ) { sum += map.rankOf( x( i, 0 ), x( i, 1 ), x( i, 2 ) ) != me; },
                leaving );
            _times.migrate_bytes += static_cast<double>( leaving ) * particle_bytes;
            _times.messages += neighborRanks();
            ++_times.allreduces; // the migration's planning
        }
        timed( _times.migrate, [&] {
            _particles.migrate();
            _particles.sortByCell();
        } );
        timed( _times.halo, [&] {
            _particles.updateHalo();
            pull();
        } );
        countHalo( particle_bytes );
        ++_times.halo_builds;
    }

    // Both lists at the positions the halo was built at (by pull(), which keeps those positions).
    void buildLists()
    {
        buildList( *_search_velocity, _list_velocity );
        buildList( *_search_pressure, _list_pressure );
    }

    // The block faces moved to share the weight (fluid 1, walls and dummies parallel.wall_weight) by axis.
    // Collective; returns whether a face moved.
    bool rebalance()
    {
        Kokkos::Timer timer;
        const BlockMap map = _particles.decomposition().map();
        std::array<std::vector<double>, 3> weight;
        for ( int d = 0; d < map.dim; ++d )
            weight[d].assign( map.cells[d], 0.0 );
        const auto x = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), _s.x );
        const auto type = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), _s.type );
        {
            double fluid[2] = { double( fluidRows() ), double( fluidRows() ) }, most = 0.0, total = 0.0;
            MPI_Allreduce( &fluid[0], &most, 1, MPI_DOUBLE, MPI_MAX, _particles.decomposition().comm() );
            MPI_Allreduce( &fluid[1], &total, 1, MPI_DOUBLE, MPI_SUM, _particles.decomposition().comm() );
            _times.allreduces += 2;
            const double imbalance = total > 0.0 ? most * ranks() / total : 1.0;
            _times.imbalance_sum += imbalance;
            _times.imbalance_max = std::max( _times.imbalance_max, imbalance );
        }
        for ( int i = 0; i < owned(); ++i )
        {
            const double w = type( i ) == Fluid ? 1.0 : _case.rebalance_wall_weight;
            for ( int d = 0; d < map.dim; ++d )
                weight[d][map.cellOf( d, x( i, d ) )] += w;
        }
        for ( int d = 0; d < map.dim; ++d )
            MPI_Allreduce( MPI_IN_PLACE, weight[d].data(), map.cells[d], MPI_DOUBLE, MPI_SUM,
                           _particles.decomposition().comm() );
        _times.allreduces += map.dim;
        const bool moved = _particles.rebalance( weight );
        ++_times.rebalances;
        _times.faces_moved += moved;
        _times.migrate += timer.seconds();
        return moved;
    }

    // One gather through the halo of `bytes` per ghost.
    void countHalo( const double bytes )
    {
        const auto& halo = *_particles.halo();
        double sent = 0.0;
        for ( int k = 0; k < static_cast<int>( halo.numNeighbor() ); ++k )
            if ( halo.neighborRank( k ) != rank() )
                sent += static_cast<double>( halo.numExport( k ) );
        _times.halo_bytes += sent * bytes;
        _times.messages += neighborRanks();
    }

    // The other ranks this one exchanges with (the blocks around its own).
    int neighborRanks() const
    {
        int count = 0;
        for ( const int r : _particles.decomposition().neighbors() )
            count += r != rank();
        return count;
    }

    // x, u, p, n^k, n^{k-1}, type, id.
    static constexpr double particle_bytes = 9 * sizeof( double ) + sizeof( int ) + sizeof( std::int64_t );

    // The PPE by hypre's BoomerAMG-preconditioned CG over the same communicator: this rank's rows with their
    // columns as global row ids, on the host. Collective.
    SolveInfo solveByHypre( const DistributedPressureSystem<ExecutionSpace, memory>& system, const double_view& b,
                            const double_view& x )
    {
        const int rows = system.rows;
        const auto row_map = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), system.A.graph.row_map );
        const auto entries = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), system.A.graph.entries );
        const auto values = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), system.A.values );
        const auto global = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), system.global_column );
        const auto bh = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), b );
        const auto xh = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), x );
        if ( system.global_rows > std::numeric_limits<int>::max() )
            throw std::runtime_error( "solver.method = \"amg-pcg\": " + std::to_string( system.global_rows ) +
                                      " pressure unknowns, more than kmps' 32-bit hypre indices hold" );
        std::vector<int> columns( rows > 0 ? row_map( rows ) : 0 );
        for ( std::size_t k = 0; k < columns.size(); ++k )
            columns[k] = static_cast<int>( global( entries( k ) ) );
        const HypreResult r =
            _hypre->solve( static_cast<int>( MPI_Comm_c2f( system.comm ) ), static_cast<int>( system.offset ), rows,
                           row_map.data(), columns.data(), values.data(), bh.data(), xh.data() );
        Kokkos::deep_copy( x, xh );
        SolveInfo info;
        info.iterations = r.iterations;
        info.residual = r.residual;
        info.converged = r.converged;
        info.setup_seconds = r.setup_seconds;
        info.iteration_seconds = r.solve_seconds;
        return info;
    }

    // Rows for the owned particles that need them: the fluid at the velocity radius, fluid and wall at the
    // pressure radius (the owned particles are kept fluid, wall, dummy: sortByCell).
    void buildList( NeighborSearch<ExecutionSpace, memory>& search, NeighborList<memory>& list )
    {
        const int rows = &search == _search_velocity.get() ? fluidRows() : pressureRows();
        timed( _times.neighbors, [&] { search.build( ExecutionSpace(), _s.x, local(), rows, list ); } );
    }
    int fluidRows() const { return _particles.ownedOfType( Fluid ); }
    int pressureRows() const { return _particles.ownedOfType( Wall ); }

    double globalMaxSpeed()
    {
        ++_times.allreduces;
        double u = maxFluidSpeed( ExecutionSpace(), _s, fluidRows() );
        MPI_Allreduce( MPI_IN_PLACE, &u, 1, MPI_DOUBLE, MPI_MAX, _particles.decomposition().comm() );
        return u;
    }

  private:
    // Non-finite values, fluid outside the domain, a runaway speed or CG: the same BlowUp on every rank.
    std::vector<std::int64_t> checkHealth( const SolveInfo& info )
    {
        const Box box = domainBox( _case );
        const auto x = _s.x;
        const auto u = _s.u;
        const auto p = _s.p;
        const auto type = _s.type;
        const double inf = std::numeric_limits<double>::infinity();
        const double lo0 = box.lo[0], lo1 = box.lo[1], hi0 = box.hi[0], hi1 = box.hi[1];
        const double lo2 = _case.dim == 3 ? box.lo[2] : -inf, hi2 = _case.dim == 3 ? box.hi[2] : inf;
        int bad[2] = { 0, 0 }; // non-finite, fluid outside
        int nonfinite = 0, outside = 0;
        Kokkos::parallel_reduce(
            "kmps::mpi::health", Kokkos::RangePolicy<ExecutionSpace>( 0, owned() ),
            KOKKOS_LAMBDA( const int i, int& count ) {
                double sum = p( i );
                for ( int a = 0; a < 3; ++a )
                    sum += x( i, a ) + u( i, a );
                count += sum - sum != 0.0 ? 1 : 0;
            },
            nonfinite );
        Kokkos::parallel_reduce(
            "kmps::mpi::health_outside", Kokkos::RangePolicy<ExecutionSpace>( 0, owned() ),
            KOKKOS_LAMBDA( const int i, int& count ) {
                count += type( i ) == Fluid && !( x( i, 0 ) >= lo0 && x( i, 0 ) <= hi0 && x( i, 1 ) >= lo1 &&
                                                  x( i, 1 ) <= hi1 && x( i, 2 ) >= lo2 && x( i, 2 ) <= hi2 )
                             ? 1
                             : 0;
            },
            outside );
        bad[0] = nonfinite;
        bad[1] = outside;
        MPI_Allreduce( MPI_IN_PLACE, bad, 2, MPI_INT, MPI_SUM, _particles.decomposition().comm() );
        std::ostringstream os;
        os << "blow-up at step " << _step << ", t = " << _time << " s: ";
        if ( bad[0] == 0 && bad[1] > 0 && _case.remove_escaped )
            return removeOutside();
        if ( bad[0] > 0 || bad[1] > 0 )
        {
            if ( bad[0] > 0 )
                os << bad[0] << " particles with a non-finite position, velocity or pressure";
            if ( bad[1] > 0 )
                os << ( bad[0] > 0 ? "; " : "" ) << bad[1]
                   << " fluid particles left the domain, the tank with its walls and tank.headroom above it";
            throw BlowUp( os.str() );
        }
        if ( !std::isfinite( _u_max ) || _u_max > _u_limit || !std::isfinite( info.residual ) )
        {
            os << "largest fluid speed " << _u_max << " m/s (limit " << _u_limit << " m/s), CG residual "
               << info.residual << " after " << info.iterations << " iterations";
            throw BlowUp( os.str() );
        }
        if ( _unconverged >= _case.max_unconverged_steps )
        {
            os << "the CG stopped at its cap (solver.max_iterations = " << _case.cg_max_iterations
               << ") without converging for " << _unconverged
               << " steps running (solver.max_unconverged_steps), last residual " << info.residual;
            throw BlowUp( os.str() );
        }
        return {};
    }

    // tank.on_escape = "remove": the fluid particles outside the domain taken out on their owners (a rare event:
    // on the host); returns the ids of all ranks' removed particles. Collective.
    std::vector<std::int64_t> removeOutside()
    {
        pushOwned();
        const Box box = domainBox( _case );
        const HostParticles mine = _particles.toHost();
        HostParticles kept;
        kept.dim = mine.dim;
        std::vector<std::int64_t> gone;
        for ( int i = 0; i < mine.size(); ++i )
        {
            bool inside = true;
            for ( int a = 0; a < _case.dim; ++a )
                inside = inside && mine.x[3 * i + a] >= box.lo[a] && mine.x[3 * i + a] <= box.hi[a];
            if ( mine.type[i] == Fluid && !inside )
            {
                gone.push_back( mine.id[i] );
                continue;
            }
            kept.append( mine, i );
        }
        // n^{k-1} is not in HostParticles: kept by id.
        const auto& aosoa = _particles.aosoa();
        auto host = Cabana::create_mirror_view_and_copy( Kokkos::HostSpace(), aosoa );
        const auto prev = Cabana::slice<DensityPrev>( host );
        std::vector<double> kept_prev;
        for ( int i = 0; i < mine.size(); ++i )
            if ( std::find( gone.begin(), gone.end(), mine.id[i] ) == gone.end() )
                kept_prev.push_back( prev( i ) );
        _particles.setOwned( kept );
        {
            auto h = Cabana::create_mirror_view_and_copy( Kokkos::HostSpace(), _particles.aosoa() );
            auto np = Cabana::slice<DensityPrev>( h );
            for ( std::size_t i = 0; i < kept_prev.size(); ++i )
                np( i ) = kept_prev[i];
            Cabana::deep_copy( _particles.aosoa(), h );
        }
        _particles.sortByCell();
        _particles.updateHalo();
        pull();
        MPI_Comm comm = _particles.decomposition().comm();
        int n = static_cast<int>( gone.size() );
        std::vector<int> counts( ranks() ), displs( ranks(), 0 );
        MPI_Allgather( &n, 1, MPI_INT, counts.data(), 1, MPI_INT, comm );
        for ( int r = 1; r < ranks(); ++r )
            displs[r] = displs[r - 1] + counts[r - 1];
        std::vector<std::int64_t> all( displs.back() + counts.back() );
        MPI_Allgatherv( gone.data(), n, MPI_INT64_T, all.data(), counts.data(), displs.data(), MPI_INT64_T, comm );
        std::sort( all.begin(), all.end() );
        _total -= static_cast<int>( all.size() );
        return all;
    }

    // Room for n local particles in the stage Views (capacity kept, an eighth more when it grows).
    void growParticles( const int n )
    {
        if ( static_cast<int>( _s.x.extent( 0 ) ) >= n )
            return;
        const int capacity = n + n / 8 + 16;
        const int keep = _s.n;
        Particles<memory> s( capacity );
        s.n = keep;
        _s = s;
        _x_halo = vector_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::mpi::halo_position" ), capacity );
    }

    template <class View>
    static void grow( View& v, const int n, const char* label )
    {
        if ( static_cast<int>( v.extent( 0 ) ) < n )
            v = View( Kokkos::view_alloc( Kokkos::WithoutInitializing, std::string( label ) ), n + n / 8 + 16 );
    }

    template <class F>
    void timed( double& seconds, F&& f )
    {
        Kokkos::fence( "kmps::mpi::timed" );
        Kokkos::Timer timer;
        f();
        Kokkos::fence( "kmps::mpi::timed" );
        seconds += timer.seconds();
    }

    Case _case;
    Operator _op_velocity, _op_pressure;
    mutable particles_type _particles; // gatherAll() puts the owned state into it first
    std::unique_ptr<NeighborSearch<ExecutionSpace, memory>> _search_velocity, _search_pressure;
    NeighborList<memory> _list_velocity, _list_pressure;
    Particles<memory> _s;
    vector_view _x_halo, _lap_u, _grad_p, _du;
    double_view _n_star, _n_next;
    ColumnHalo<ExecutionSpace, memory, double> _scalar_halo;
    DistributedCG<ExecutionSpace, memory> _cg;
    std::unique_ptr<HyprePCG> _hypre; // solver.method = "amg-pcg"
    PhaseTimes _times;
    int _total = 0;
    std::vector<std::int64_t> _probe_ids;
    double _time = 0.0, _u_max = 0.0, _u_limit = 0.0;
    long _step = 0;
    int _unconverged = 0;
};

} // namespace kmps::mpi
