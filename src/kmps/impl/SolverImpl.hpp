#pragma once
// The solver for one backend. step() is the algorithm of the paper, stage by stage.
#include <kmps/DeflatedCG.hpp>
#include <kmps/Density.hpp>
#include <kmps/Diagnostics.hpp>
#include <kmps/Geometry.hpp>
#include <kmps/HyprePCG.hpp>
#include <kmps/Lattice.hpp>
#include <kmps/NeighborList.hpp>
#include <kmps/PressurePoisson.hpp>
#include <kmps/ScaledCG.hpp>
#include <kmps/SsorCG.hpp>
#include <kmps/Shifting.hpp>
#include <kmps/Solver.hpp>
#include <kmps/Update.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>

namespace kmps
{

// Sizes of a View's allocation, for memoryBytes().
template <class View>
std::size_t viewBytes( const View& v )
{
    return v.span() * sizeof( typename View::value_type );
}

// The particles in the order the solver keeps them: fluid, then wall, then dummy, each block by cell of `search`
// (then by id), so that every stage runs over one contiguous range of rows.
template <class Search>
HostParticles orderedForSolver( const HostParticles& in, const Search& search )
{
    std::vector<int> order( in.size() );
    std::vector<long> key( in.size() );
    for ( int i = 0; i < in.size(); ++i )
    {
        order[i] = i;
        key[i] = static_cast<long>( in.type[i] ) * search.numCells() +
                 search.cellOf( in.x[3 * i], in.x[3 * i + 1], in.x[3 * i + 2] );
    }
    std::stable_sort( order.begin(), order.end(), [&]( int a, int b ) { return key[a] < key[b]; } );
    HostParticles out;
    out.dim = in.dim;
    for ( int i : order )
    {
        out.x.insert( out.x.end(), in.x.begin() + 3 * i, in.x.begin() + 3 * i + 3 );
        if ( !in.u.empty() )
            out.u.insert( out.u.end(), in.u.begin() + 3 * i, in.u.begin() + 3 * i + 3 );
        if ( !in.p.empty() )
            out.p.push_back( in.p[i] );
        out.type.push_back( in.type[i] );
        out.id.push_back( in.id[i] );
    }
    return out;
}

// The velocity list's radius: the larger of the two (the collisions may use the list too); the search's cells are
// made for it plus the case's skin.
inline double velocityListRadius( const Case& c )
{
    return std::max( c.velocity_radius, c.pressure_radius ) * c.l0;
}

inline double velocitySearchRadius( const Case& c )
{
    return velocityListRadius( c ) + c.neighbor_skin * c.l0;
}

template <class ExecutionSpace>
class Solver : public SolverBase
{
  public:
    using memory = Kokkos::Device<ExecutionSpace, typename ExecutionSpace::memory_space>;
    using vector_view = Kokkos::View<double* [3], memory>;
    using scalar_view = Kokkos::View<double*, memory>;

    Solver( const Case& c, const HostParticles& initial )
        : _case( c )
        , _op_velocity( makeOperator( c.weight, c.dim, c.l0, c.velocity_radius ) )
        , _op_pressure( makeOperator( c.weight, c.dim, c.l0, c.pressure_radius ) )
        , _search_velocity( domainBox( c ), c.dim, velocitySearchRadius( c ),
                            listCellSide<typename memory::memory_space>( velocitySearchRadius( c ), c.l0 ) )
        , _search_pressure( domainBox( c ), c.dim, ( c.pressure_radius + c.neighbor_skin ) * c.l0,
                            listCellSide<typename memory::memory_space>( ( c.pressure_radius + c.neighbor_skin ) * c.l0,
                                                                         c.l0 ) )
        , _order_cells( domainBox( c ), c.dim, velocitySearchRadius( c ), c.l0 )
        , _s( toDevice<memory>( orderedForSolver( initial, _order_cells ) ) )
        , _spare( initial.size() )
        , _x_ref_velocity(
              Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::neighbors::velocity_reference_position" ),
              initial.size() )
        , _x_ref_pressure(
              Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::neighbors::pressure_reference_position" ),
              initial.size() )
        , _lap_u( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::velocity_laplacian" ), initial.size() )
        , _grad_p( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::pressure_gradient" ), initial.size() )
        , _du( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::collision_velocity" ), initial.size() )
        , _nu_t( c.turbulence_sps
                     ? scalar_view( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::eddy_viscosity" ),
                                    initial.size() )
                     : scalar_view() )
        , _n_star( "kmps::number_density_predicted", initial.size() )
        , _p_unknowns( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::solution" ), initial.size() )
        , _cg( c.cg_tolerance, c.cg_max_iterations, c.cg_kernels )
        , _ssor( c.cg_tolerance, c.cg_max_iterations, c.ssor_omega, c.ssor_blocks, c.cg_kernels )
        , _deflated( c.cg_tolerance, c.cg_max_iterations )
        , _shifting_stiffness( shiftingStiffness( c.dim, c.l0, c.shifting_radius ) )
        , _source( sourceDensityConstants( c.weight, c.dim, c.l0, c.pressure_radius ) )
    {
        if ( c.source_density_compatible )
            _source_star = Kokkos::View<double*, memory>( "kmps::source_density_predicted", initial.size() );
        if ( c.source == SourceKind::Mixed )
            _div_u_star = Kokkos::View<double*, memory>( "kmps::velocity_divergence_predicted", initial.size() );
        for ( int t : initial.type )
        {
            _fluid += t == Fluid;
            _walls += t == Wall;
        }
        if ( c.deflation > 0.0 && !DeflatedCG<ExecutionSpace, memory>::available )
            throw std::invalid_argument( "solver.deflation runs on CPU backends only (serial, openmp): its coarse "
                                         "solve is host code" );
        if ( c.pressure_solver == PressureSolver::AmgPcg )
            _hypre = std::make_unique<HyprePCG>( c.cg_tolerance, c.cg_max_iterations, c.dim == 2 ? 0.25 : 0.5 );
        const std::vector<int> blocks{ _fluid, _fluid + _walls, initial.size() };
        // Walls and dummies never move: their cells are built once.
        _search_velocity.setBlocks( blocks, true );
        _search_pressure.setBlocks( blocks, true );
        // A speed no dam break reaches: ten times the free-fall speed from the tank's height.
        double g = 0.0;
        for ( int d = 0; d < 3; ++d )
            g += c.gravity[d] * c.gravity[d];
        _u_limit = g > 0.0 ? 10.0 * std::sqrt( 2.0 * std::sqrt( g ) * c.tank_size[c.dim - 1] )
                           : std::numeric_limits<double>::infinity();
        // Each probe follows the pressure-carrying particle nearest to it at t = 0, a wall particle if any.
        _probe_ids = probeParticles( c, initial );
        ExecutionSpace space;
        // Dummy particles carry no pressure: p = 0 for good (the scatter after each solve skips them).
        Kokkos::deep_copy( space, Kokkos::subview( _s.p, Kokkos::make_pair( _fluid + _walls, _s.n ) ), 0.0 );
        rebuildVelocityList( space, c.dt_max );
        rebuildPressureList( space );
        densityAtCurrentPositions( space );
        Kokkos::deep_copy( space, _s.density_prev, _s.density );
        _u_max = maxFluidSpeed( space, _s, _fluid );
    }

    StepInfo step() override
    {
        ExecutionSpace space;
        const Case& c = _case;
        const int n = _s.n;
        const int fluid = _fluid, pressure_rows = _fluid + _walls;

        // Delta t from the CFL condition u_max dt / l0 <= C, capped by dt_max and the viscous limit.
        double dt = std::min( c.dt_max, c.diffusion_number * c.l0 * c.l0 / c.viscosity );
        if ( _u_max > 0.0 )
            dt = std::min( dt, c.courant * c.l0 / _u_max );
        if ( dt < c.dt_min )
        {
            std::ostringstream os;
            os << "blow-up before step " << _step + 1 << ", t = " << _time << " s: the CFL condition asks for dt = " << dt
               << " s, below time.dt_min = " << c.dt_min << " s (largest fluid speed " << _u_max << " m/s"
               << fastestFluid() << ")";
            throw BlowUp( os.str() );
        }

        // Stage 1 for the velocity radius at the current positions x^k, its only use (the pressure list and n^k at
        // x^k were done at the end of the last step, or by the constructor).
        timed( space, StageTimes::Neighbors, [&] { updateVelocityList( space, dt ); } );

        // 5a. Explicit prediction: viscosity (Eq. 6) and gravity, then collisions.
        timed( space, StageTimes::Prediction, [&] {
            // The eddy viscosity's strain rate is local: the pressure list at x^k (valid here, see above) holds
            // a fifth of the velocity list's pairs in 3D.
            if ( c.turbulence_sps )
                eddyViscosity( space, _op_pressure, _s.x, _list_pressure, _s.u, _s.type,
                               c.smagorinsky * c.smagorinsky * c.l0 * c.l0, _nu_t, fluid );
            predict( space, _op_velocity, c.viscosity, c.gravity, dt, _s, _list_velocity, _lap_u, fluid,
                     c.gravity_in_source, _nu_t );
            // The pressure list holds every pair a collision can involve (its radius is the larger), in a sixth
            // of the velocity list's candidates in 3D.
            const double distance = c.collision_distance * c.l0, wall = c.wall_collision_distance * c.l0;
            if ( c.collision )
                collide( space, distance, wall, c.restitution, dt, _s,
                         std::max( distance, wall ) < _op_pressure.re ? _list_pressure : _list_velocity, _du, fluid );
        } );

        // 1-2 again at the predicted positions, for the pressure radius: n*.
        timed( space, StageTimes::Neighbors, [&] { updatePressureList( space ); } );
        timed( space, StageTimes::Density, [&] {
            // The weights w_ij at x*, kept for the assembly (room for the list as it may grow).
            if ( _pair_weights.extent( 0 ) < _list_pressure.neighbors.extent( 0 ) )
                _pair_weights = Kokkos::View<double*, memory>(
                    Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::pair_weights" ),
                    _list_pressure.neighbors.extent( 0 ) );
            numberDensity( space, _op_pressure, _s.x, _list_pressure, _n_star, pressure_rows, _pair_weights );
            if ( c.source_density_compatible )
                sourceNumberDensity( space, _op_pressure, _s.x, _list_pressure, _source_star, pressure_rows,
                                     _pair_weights );
        } );

        // 3. The pressure Poisson equation with the source of Eq. 7 (or the standard one), by scaled CG,
        //    warm-started from the last pressure.
        PressureParameters par{ c.source, c.beta, c.gamma, c.surface_threshold, c.density, c.compressibility,
                                c.wall_surface_distance * c.l0, c.surface_density_term };
        par.surface_cover = c.surface_cover * c.l0;
        if ( c.laplacian_hydrostatic )
            for ( int a = 0; a < c.dim; ++a )
                par.hydrostatic_gradient[a] = c.density * c.gravity[a];
        if ( c.surface_pressure_hydrostatic )
            for ( int a = 0; a < c.dim; ++a )
                par.surface_head[a] = 0.5 * c.l0 * c.density * c.gravity[a];
        par.dry_wall_hydrostatic = c.dry_wall_hydrostatic;
        par.source_reference_water = c.source_reference_water;
        par.compressibility_walls = c.compressibility_walls;
        if ( c.source_density_compatible )
        {
            par.source_n0 = _source.n0;
            par.source_scale = _source.scale;
        }
        const auto p = _s.p;
        const auto x_unknown = _p_unknowns;
        timed( space, StageTimes::Assembly, [&] {
            // The mixed source's <div u*> at x*, by the weights of n*; without the fall in the source, of u* less
            // its dt g (the hydrostatic Laplacian's rows hold the water up by themselves).
            if ( c.source == SourceKind::Mixed )
            {
                Kokkos::Array<double, 3> held = { 0.0, 0.0, 0.0 };
                if ( !c.gravity_in_source )
                    for ( int a = 0; a < c.dim; ++a )
                        held[a] = dt * c.gravity[a];
                divergence( space, _op_pressure, _s.x, _list_pressure, _s.u, _div_u_star, pressure_rows,
                            _pair_weights, _s.type, held );
            }
            const auto& system = _ppe.assemble( space, _op_pressure, par, dt, _s.x, _s.type, _list_pressure, _n_star,
                                                _s.density, _s.density_prev, n, _pair_weights, _source_star,
                                                _div_u_star );
            const auto particle_of = system.particle_of;
            Kokkos::parallel_for(
                "kmps::ppe::warm_start", Kokkos::RangePolicy<ExecutionSpace>( space, 0, system.unknowns ),
                KOKKOS_LAMBDA( const int r ) { x_unknown( r ) = p( particle_of( r ) ); } );
        } );
        const auto& system = _ppe.system();
        const int unknowns = system.unknowns;
        SolveInfo info;
        timed( space, StageTimes::Solve, [&] {
            const auto x = Kokkos::subview( x_unknown, Kokkos::make_pair( 0, unknowns ) );
            if ( _hypre )
                info = solveByHypre( system, x );
            else if ( c.deflation > 0.0 )
            {
                if constexpr ( DeflatedCG<ExecutionSpace, memory>::available )
                    info = solveDeflated( space, system, x );
            }
            else if ( c.pressure_solver == PressureSolver::SsorPcg )
                info = _ssor.solve( system.A, system.b, x );
            else
                info = _cg.solve( system.A, system.b, x, rowLayers( space, system ) );
        } );
        if ( _profile )
        {
            _times.cg_setup_seconds += info.setup_seconds;
            _times.cg_iterations += info.iterations;
            _times.cg_iteration_seconds += info.iteration_seconds;
            _times.cg_solves += 1;
            _times.cg_unknowns += unknowns;
            _times.cg_bytes += info.iterations *
                               ( c.pressure_solver == PressureSolver::SsorPcg
                                     ? SsorCG<ExecutionSpace, memory>::bytesPerIteration( unknowns, system.A.nnz() )
                                     : ScaledCG<ExecutionSpace, memory>::bytesPerIteration( unknowns,
                                                                                            system.A.nnz() ) );
        }

        // 4-5b. Pressure gradient (Eq. 5) and the correction of velocity and position.
        timed( space, StageTimes::Correction, [&] {
            const auto row_of = system.row_of;
            const auto surface_p = system.surface_p;
            const bool surface_pressure = surface_p.extent( 0 ) > 0;
            const bool clamp = c.clamp_negative_pressure;
            const auto type = _s.type;
            Kokkos::parallel_for(
                "kmps::ppe::scatter", Kokkos::RangePolicy<ExecutionSpace>( space, 0, pressure_rows ),
                KOKKOS_LAMBDA( const int i ) {
                    const int r = row_of( i );
                    // (a wall particle without an unknown keeps p = 0: its dry-wall value is the rows' alone)
                    const double pi = r >= 0 ? x_unknown( r )
                                             : surface_pressure && type( i ) == Fluid ? surface_p( i ) : 0.0;
                    p( i ) = clamp && pi < 0.0 ? 0.0 : pi;
                } );
            // Eq. 5 at x*, where n* kept the weights of the same list.
            Kokkos::Array<double, 3> rho_g = { 0.0, 0.0, 0.0 };
            if ( c.repulsion_hydrostatic )
                for ( int a = 0; a < c.dim; ++a )
                    rho_g[a] = c.density * c.gravity[a];
            Kokkos::Array<double, 3> held_fall = { 0.0, 0.0, 0.0 }; // predict's dt^2 g held out of x*
            if ( !c.gravity_in_source )
                for ( int a = 0; a < c.dim; ++a )
                    held_fall[a] = dt * dt * c.gravity[a];
            correct( space, _op_pressure, c.density, dt, _s, _list_pressure, _grad_p, fluid,
                     c.gradient == GradientKind::Corrected, row_of, _pair_weights, c.repulsion_from_all, rho_g,
                     held_fall );
            holdInsideTank( space, tankWalls( c ), _s, fluid );
        } );

        _time += dt;
        ++_step;

        // 1-2 at the new positions x^{k+1}, for the next step and for the writers: n^{k+1}; n^k becomes n^{k-1}.
        std::swap( _s.density, _s.density_prev );
        if ( c.reorder_interval > 0 && _step % c.reorder_interval == 0 )
        {
            timed( space, StageTimes::Reorder, [&] {
                reorder( space );
                _velocity_list_valid = _pressure_list_valid = false;
            } );
            // The velocity list is stale after the renumbering: rebuilt at once, so that no state (a checkpoint)
            // holds a list and a reference position of the old numbering.
            timed( space, StageTimes::Neighbors, [&] { rebuildVelocityList( space, dt ); } );
        }
        timed( space, StageTimes::Neighbors, [&] { updatePressureList( space ); } );
        // 5c. Particle shifting (an option, not in the paper), at x^{k+1}; the lists are checked again after.
        if ( c.shifting > 0.0 )
        {
            timed( space, StageTimes::Correction, [&] {
                const ShiftingParameters shifting{ c.shifting, _shifting_stiffness, c.shifting_radius * c.l0,
                                                   c.shifting_max_shift * c.l0, _op_pressure, c.surface_threshold,
                                                   c.shifting_surface_tangential };
                shiftParticles( space, shifting, _s, _list_pressure, _du, fluid );
                holdInsideTank( space, tankWalls( c ), _s, fluid );
            } );
            timed( space, StageTimes::Neighbors, [&] { updatePressureList( space ); } );
        }
        timed( space, StageTimes::Density, [&] { densityAtCurrentPositions( space ); } );
        timed( space, StageTimes::Prediction, [&] { _u_max = maxFluidSpeed( space, _s, fluid ); } );
        if ( _profile )
            ++_times.steps;

        StepInfo s;
        s.step = _step;
        s.time = _time;
        s.dt = dt;
        s.u_max = _u_max;
        s.unknowns = unknowns;
        s.cg = info;
        _unconverged = info.converged ? 0 : _unconverged + 1;
        s.escaped = checkHealth( space, info );
        return s;
    }

    // The failures a run must not go on from, each found in the step it happens and named with the particles
    // (ids) it concerns: a non-finite position, velocity or pressure; a fluid particle outside the domain; a
    // runaway speed; a non-finite CG residual; the CG at its cap for solver.max_unconverged_steps steps running.
    // With tank.on_escape = "remove", fluid particles outside the domain (with a finite state) are no failure: their
    // ids are returned, for the caller to take them out.
    std::vector<std::int64_t> checkHealth( const ExecutionSpace& space, const SolveInfo& info )
    {
        std::vector<std::int64_t> escaped;
        const auto x = _s.x;
        const auto u = _s.u;
        const auto p = _s.p;
        const Box box = domainBox( _case );
        const double inf = std::numeric_limits<double>::infinity();
        const double lo0 = box.lo[0], lo1 = box.lo[1], hi0 = box.hi[0], hi1 = box.hi[1];
        const double lo2 = _case.dim == 3 ? box.lo[2] : -inf, hi2 = _case.dim == 3 ? box.hi[2] : inf;
        const int fluid = _fluid;
        int bad = 0;
        Kokkos::parallel_reduce(
            "kmps::health", Kokkos::RangePolicy<ExecutionSpace>( space, 0, _fluid + _walls ),
            KOKKOS_LAMBDA( const int i, int& count ) { count += unhealthy( x, u, p, i, fluid, lo0, lo1, lo2, hi0, hi1, hi2 ); },
            Kokkos::Sum<int>( bad ) );
        std::ostringstream os;
        os << "blow-up at step " << _step << ", t = " << _time << " s: ";
        if ( bad > 0 )
        {
            const HostParticles h = snapshot();
            std::vector<std::int64_t> nonfinite, outside;
            for ( int i = 0; i < h.size(); ++i )
            {
                if ( h.type[i] == Dummy )
                    continue;
                bool finite = std::isfinite( h.p[i] );
                for ( int a = 0; a < 3; ++a )
                    finite = finite && std::isfinite( h.x[3 * i + a] ) && std::isfinite( h.u[3 * i + a] );
                if ( !finite )
                    nonfinite.push_back( h.id[i] );
                else if ( h.type[i] == Fluid )
                    for ( int a = 0; a < _case.dim; ++a )
                        if ( h.x[3 * i + a] < box.lo[a] || h.x[3 * i + a] > box.hi[a] )
                        {
                            outside.push_back( h.id[i] );
                            break;
                        }
            }
            if ( !nonfinite.empty() )
                os << nonfinite.size() << " particles with a non-finite position, velocity or pressure (ids "
                   << idList( nonfinite ) << ")";
            if ( nonfinite.empty() && _case.remove_escaped )
                escaped = outside;
            else
            {
                if ( !outside.empty() )
                    os << ( nonfinite.empty() ? "" : "; " ) << outside.size()
                       << " fluid particles left the domain, the tank with its walls and tank.headroom above it (ids "
                       << idList( outside ) << ")";
                throw BlowUp( os.str() );
            }
        }
        if ( !std::isfinite( _u_max ) || _u_max > _u_limit || !std::isfinite( info.residual ) )
        {
            os << "largest fluid speed " << _u_max << " m/s (limit " << _u_limit << " m/s" << fastestFluid()
               << "), CG residual " << info.residual << " after " << info.iterations << " iterations";
            throw BlowUp( os.str() );
        }
        if ( _unconverged >= _case.max_unconverged_steps )
        {
            os << "the CG stopped at its cap (solver.max_iterations = " << _case.cg_max_iterations
               << ") without converging for " << _unconverged
               << " steps running (solver.max_unconverged_steps), last residual " << info.residual;
            throw BlowUp( os.str() );
        }
        return escaped;
    }

    KOKKOS_INLINE_FUNCTION
    static int unhealthy( const vector_view& x, const vector_view& u, const Kokkos::View<double*, memory>& p, const int i,
                          const int fluid, const double lo0, const double lo1, const double lo2, const double hi0,
                          const double hi1, const double hi2 )
    {
        double sum = p( i );
        for ( int a = 0; a < 3; ++a )
            sum += x( i, a ) + u( i, a );
        if ( sum - sum != 0.0 ) // NaN or inf somewhere
            return 1;
        // Outside, or NaN (a comparison with NaN is false)
        return i < fluid && !( x( i, 0 ) >= lo0 && x( i, 0 ) <= hi0 && x( i, 1 ) >= lo1 && x( i, 1 ) <= hi1 &&
                               x( i, 2 ) >= lo2 && x( i, 2 ) <= hi2 );
    }

    static std::string idList( const std::vector<std::int64_t>& ids )
    {
        std::ostringstream os;
        for ( std::size_t k = 0; k < ids.size() && k < 5; ++k )
            os << ( k ? ", " : "" ) << ids[k];
        if ( ids.size() > 5 )
            os << ", ...";
        return os.str();
    }

    // ", particle id N" for the fastest fluid particle, or "".
    std::string fastestFluid() const
    {
        const HostParticles h = snapshot();
        double best = -1.0;
        std::int64_t id = -1;
        for ( int i = 0; i < h.size(); ++i )
        {
            if ( h.type[i] != Fluid )
                continue;
            const double u2 = h.u[3 * i] * h.u[3 * i] + h.u[3 * i + 1] * h.u[3 * i + 1] + h.u[3 * i + 2] * h.u[3 * i + 2];
            const double v = u2 == u2 ? u2 : 1.0e300;
            if ( v > best )
            {
                best = v;
                id = h.id[i];
            }
        }
        return id >= 0 ? ", particle id " + std::to_string( id ) : "";
    }

    double time() const override { return _time; }
    int numParticles() const override { return _s.n; }
    HostParticles snapshot() const override { return toHost( _s, _case.dim ); }

    SolverState state() const override
    {
        SolverState s;
        s.dim = _case.dim;
        s.step = _step;
        s.time = _time;
        s.u_max = _u_max;
        const int n = _s.n;
        auto copy3 = [n]( const vector_view& v, std::vector<double>& out ) {
            const auto h = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), v );
            out.resize( 3 * n );
            for ( int i = 0; i < n; ++i )
                for ( int a = 0; a < 3; ++a )
                    out[3 * i + a] = h( i, a );
        };
        auto copy1 = [n]( const auto& v, auto& out ) {
            const auto h = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), v );
            out.assign( h.data(), h.data() + n );
        };
        copy3( _s.x, s.x );
        copy3( _s.u, s.u );
        copy3( _x_ref_pressure, s.x_ref );
        copy3( _x_ref_velocity, s.x_ref_velocity );
        s.velocity_skin = _velocity_skin;
        copy1( _s.p, s.p );
        copy1( _s.density, s.density );
        copy1( _s.density_prev, s.density_prev );
        copy1( _s.type, s.type );
        copy1( _s.id, s.id );
        return s;
    }

    void restore( const SolverState& s ) override
    {
        const int n = _s.n;
        if ( s.dim != _case.dim || s.size() != n )
            throw std::runtime_error( "the checkpoint holds " + std::to_string( s.size() ) + " particles in " +
                                      std::to_string( s.dim ) + "D; this case has " + std::to_string( n ) +
                                      " in " + std::to_string( _case.dim ) + "D" );
        // The fluid may have been renumbered; walls and dummies never are.
        const auto type = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), _s.type );
        const auto id = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), _s.id );
        for ( int i = 0; i < n; ++i )
            if ( s.type[i] != type( i ) || ( i >= _fluid && s.id[i] != id( i ) ) )
                throw std::runtime_error( "the checkpoint's particle " + std::to_string( i ) +
                                          " (id " + std::to_string( s.id[i] ) + ") does not match this case's" );
        load( s );
    }

    void removeParticles( const std::vector<std::int64_t>& ids ) override
    {
        const SolverState kept = withoutIds( state(), ids );
        int fluid = 0;
        for ( const int t : kept.type )
            fluid += t == Fluid;
        // The arrays keep their size; the particles are the first n of them.
        _fluid = fluid;
        _s.n = _spare.n = kept.size();
        const std::vector<int> blocks{ _fluid, _fluid + _walls, _s.n };
        // Walls and dummies are where they were (only their indices moved): the cells they are near are kept.
        _search_velocity.setBlocks( blocks, true, true );
        _search_pressure.setBlocks( blocks, true, true );
        _probe_ids = probeParticles( _case, particlesOf( kept ) );
        load( kept );
    }

    // A state of this solver's particles (in its order) into its arrays, and the lists built where it last
    // built them.
    void load( const SolverState& s )
    {
        const int n = _s.n;
        auto put3 = [n]( const std::vector<double>& in, const vector_view& v ) {
            auto h = Kokkos::create_mirror_view( Kokkos::HostSpace(), v );
            for ( int i = 0; i < n; ++i )
                for ( int a = 0; a < 3; ++a )
                    h( i, a ) = in[3 * i + a];
            Kokkos::deep_copy( v, h );
        };
        auto put1 = [n]( const auto& in, const auto& v ) {
            auto h = Kokkos::create_mirror_view( Kokkos::HostSpace(), v );
            for ( int i = 0; i < n; ++i )
                h( i ) = in[i];
            Kokkos::deep_copy( v, h );
        };
        put3( s.x, _s.x );
        put3( s.u, _s.u );
        put3( s.x_ref, _x_ref_pressure );
        put3( s.x_ref_velocity.empty() ? s.x_ref : s.x_ref_velocity, _x_ref_velocity );
        put1( s.p, _s.p );
        if ( !s.density.empty() )
            put1( s.density, _s.density );
        put1( s.density_prev, _s.density_prev );
        put1( s.type, _s.type );
        put1( s.id, _s.id );
        _step = s.step;
        _time = s.time;
        _u_max = s.u_max;
        // The lists as the run last built them, at the positions it built them at.
        ExecutionSpace space;
        _velocity_skin = s.velocity_skin >= 0.0 ? std::min( s.velocity_skin, _case.neighbor_skin * _case.l0 )
                                                : _case.neighbor_skin * _case.l0;
        _search_velocity.build( space, _x_ref_velocity, _s.n, _fluid, _list_velocity, velocityCutoff() );
        _search_pressure.build( space, _x_ref_pressure, _s.n, _fluid + _walls, _list_pressure );
        _velocity_list_valid = _pressure_list_valid = true;
        // A state without n^k (a perturbed one, kmps-stability): n^k from its positions, as the step that made
        // them would have.
        if ( s.density.empty() )
            densityAtCurrentPositions( space );
        space.fence();
    }

    Front front() const override
    {
        const Box box = domainBox( _case );
        return leadingEdge( ExecutionSpace(), _s, box.lo[0], box.hi[0], _case.l0, _case.front_gap,
                            0.5 * _case.tank_size[1], _case.front_band );
    }

    std::vector<ProbeReading> probes() const override
    {
        std::vector<ProbeReading> r;
        for ( std::size_t k = 0; k < _case.probes.size(); ++k )
            r.push_back( readProbe( ExecutionSpace(), _op_pressure, _s, _case.probes[k].position, _probe_ids[k] ) );
        return r;
    }

    void setProfiling( const bool on ) override
    {
        _profile = on;
        _cg.setProfiling( on );
        _ssor.setProfiling( on );
        _deflated.setProfiling( on );
        _times = StageTimes();
    }
    StageTimes stageTimes() const override { return _times; }

    std::size_t memoryBytes() const override
    {
        std::size_t b = 0;
        for ( const auto* s : { &_s, &_spare } )
            b += viewBytes( s->x ) + viewBytes( s->u ) + viewBytes( s->p ) + viewBytes( s->density ) +
                 viewBytes( s->density_prev ) + viewBytes( s->type ) + viewBytes( s->id );
        for ( const auto* l : { &_list_velocity, &_list_pressure } )
            b += viewBytes( l->offsets ) + viewBytes( l->neighbors );
        b += viewBytes( _x_ref_velocity ) + viewBytes( _x_ref_pressure ) + viewBytes( _lap_u ) + viewBytes( _grad_p ) +
             viewBytes( _du ) + viewBytes( _n_star ) + viewBytes( _p_unknowns ) + viewBytes( _pair_weights ) +
             viewBytes( _source_star ) + viewBytes( _div_u_star ) + viewBytes( _nu_t ) + viewBytes( _cell_of_row ) +
             viewBytes( _row_layers );
        b += _search_velocity.bytes() + _search_pressure.bytes() + _order_cells.bytes() + _ppe.bytes() + _cg.bytes() + _ssor.bytes() + _deflated.bytes();
        return b;
    }

    double streamTriad( const long n, const int repeat ) const override
    {
        ExecutionSpace space;
        Kokkos::View<double*, memory> a( "kmps::bench::stream_a", n ), b( "kmps::bench::stream_b", n ),
            c( "kmps::bench::stream_c", n );
        Kokkos::deep_copy( b, 1.0 );
        Kokkos::deep_copy( c, 2.0 );
        double best = 0.0;
        for ( int k = 0; k < repeat; ++k )
        {
            space.fence();
            Kokkos::Timer timer;
            const double scalar = 3.0;
            Kokkos::parallel_for(
                "kmps::bench::stream_triad", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
                KOKKOS_LAMBDA( const long i ) { a( i ) = b( i ) + scalar * c( i ); } );
            space.fence();
            best = std::max( best, 3.0 * sizeof( double ) * n / timer.seconds() );
        }
        return best;
    }

    double meetingSeconds( const int count ) const override
    {
        return ScaledCG<ExecutionSpace, memory>::meetingSeconds( ExecutionSpace(), count );
    }

    // n^k at the current positions, at the pressure radius, for the rows that carry a pressure: Eq. 4's n, or n~
    // with method.source_density = "compatible" (the particles' number_density then holds n~, in the frames too).
    // (The members below are public because nvcc refuses device lambdas in private member functions.)
    void densityAtCurrentPositions( const ExecutionSpace& space )
    {
        if ( _case.source_density_compatible )
            sourceNumberDensity( space, _op_pressure, _s.x, _list_pressure, _s.density, _fluid + _walls );
        else
            numberDensity( space, _op_pressure, _s.x, _list_pressure, _s.density, _fluid + _walls );
    }

    // Stage 1: two Verlet lists with a skin, each rebuilt when some fluid particle has moved half the skin since it
    // was built: the velocity radius's for the fluid rows, used at the start of a step (x^k) only, and the pressure
    // radius's for the fluid and wall rows, used at x* and at x^{k+1} (and by the collisions at x^k). Kept apart, the
    // dear velocity list is rebuilt at most once a step, however often the pressure list is.
    void updateVelocityList( const ExecutionSpace& space, const double dt )
    {
        if ( !listValid( space, _velocity_list_valid, _x_ref_velocity, _velocity_skin ) )
            rebuildVelocityList( space, dt );
    }

    void updatePressureList( const ExecutionSpace& space )
    {
        if ( !listValid( space, _pressure_list_valid, _x_ref_pressure, _case.neighbor_skin * _case.l0 ) )
            rebuildPressureList( space );
    }

    bool listValid( const ExecutionSpace& space, const bool built, const vector_view& x_ref, const double skin ) const
    {
        return built && verletListValid( maxDisplacement( space, _s.x, x_ref, _fluid ), skin );
    }

    // The velocity list's skin, chosen at each build (skinThatPays): the fastest particle moves u_max dt a step.
    double chooseVelocitySkin( const double dt ) const
    {
        return skinThatPays( _case.neighbor_skin * _case.l0, velocityListRadius( _case ), _case.dim, _u_max * dt );
    }

    // The velocity list's radius: re plus its skin.
    double velocityCutoff() const
    {
        return velocityListRadius( _case ) + _velocity_skin;
    }

    void rebuildVelocityList( const ExecutionSpace& space, const double dt )
    {
        _velocity_skin = chooseVelocitySkin( dt );
        _search_velocity.build( space, _s.x, _s.n, _fluid, _list_velocity, velocityCutoff() );
        Kokkos::deep_copy( space, _x_ref_velocity, _s.x );
        _velocity_list_valid = true;
        if ( _profile )
        {
            ++_times.velocity_list_builds;
            _times.velocity_list_builds_without_skin += _velocity_skin == 0.0;
        }
    }

    void rebuildPressureList( const ExecutionSpace& space )
    {
        _search_pressure.build( space, _s.x, _s.n, _fluid + _walls, _list_pressure );
        Kokkos::deep_copy( space, _x_ref_pressure, _s.x );
        _pressure_list_valid = true;
        if ( _profile )
            ++_times.pressure_list_builds;
    }

    // Renumbers the fluid particles in cell order, for memory locality; ids go with them. Wall and dummy
    // particles never move and keep the order the constructor gave them. The cells are of about l0
    // (`_order_cells`): particles near in space are near in memory for every stage, and a list's rows, which visit
    // their candidates cell by cell and each cell by index, come in nearly increasing index order.
    void reorder( const ExecutionSpace& space )
    {
        ScopedRegion region( "kmps::reorder" );
        _order_cells.buildCells( space, _s.x, _fluid );
        const auto order = _order_cells.cellParticles();
        const auto from = _s;
        const auto to = _spare;
        const int fluid = _fluid;
        Kokkos::parallel_for(
            "kmps::reorder::permute", Kokkos::RangePolicy<ExecutionSpace>( space, 0, _s.n ),
            KOKKOS_LAMBDA( const int i ) {
                const int j = i < fluid ? order( i ) : i;
                for ( int a = 0; a < 3; ++a )
                {
                    to.x( i, a ) = from.x( j, a );
                    to.u( i, a ) = from.u( j, a );
                }
                to.p( i ) = from.p( j );
                to.density( i ) = from.density( j );
                to.density_prev( i ) = from.density_prev( j );
                to.type( i ) = from.type( j );
                to.id( i ) = from.id( j );
            } );
        std::swap( _s, _spare );
    }

    // The layers by which the single-launch scaled CG of several threads splits its rows (ScaledCG::solve): each
    // unknown's slab of one spacing l0 along the last axis (z in 3D, y in 2D), the slowest of the particles' cell
    // order, so that a layer's rows lie together in the row order and the renumbering keeps the rows' locality (by
    // the longest extent instead, the copy into slices took twice as long at 3e5 unknowns). None (an empty view)
    // where that CG does not run so.
    Kokkos::View<const int*, memory> rowLayers( const ExecutionSpace& space,
                                                const PressureSystem<ExecutionSpace, memory>& system )
    {
        const int unknowns = system.unknowns;
        if ( _cg.kernels() != CGKernels::SingleLaunch || space.concurrency() < 2 || unknowns == 0 ||
             !Kokkos::SpaceAccessibility<Kokkos::HostSpace, typename memory::memory_space>::accessible )
            return {};
        if ( static_cast<int>( _row_layers.extent( 0 ) ) < unknowns )
            _row_layers = Kokkos::View<int*, memory>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::layers" ), unknowns + unknowns / 8 );
        const auto layers = _row_layers;
        const auto particle_of = system.particle_of;
        const auto pos = _s.x;
        const int axis = _case.dim - 1;
        const Box box = domainBox( _case );
        const double lo = box.lo[axis], inverse_l0 = 1.0 / _case.l0;
        const int top = static_cast<int>( ( box.hi[axis] - lo ) * inverse_l0 ) + 1;
        // Clamped (a position outside the box, or not finite, takes an end layer: the step's health check reports
        // such a particle).
        Kokkos::parallel_for(
            "kmps::ppe::layers", Kokkos::RangePolicy<ExecutionSpace>( space, 0, unknowns ), KOKKOS_LAMBDA( const int r ) {
                const double at = ( pos( particle_of( r ), axis ) - lo ) * inverse_l0;
                layers( r ) = at >= 0.0 ? ( at < top ? static_cast<int>( at ) : top ) : 0;
            } );
        return Kokkos::subview( _row_layers, Kokkos::make_pair( 0, unknowns ) );
    }

    // The PPE by the deflated scaled CG: each row's coarse cell (side solver.deflation l0, over the domain box)
    // from its particle's position x*.
    SolveInfo solveDeflated( const ExecutionSpace& space, const PressureSystem<ExecutionSpace, memory>& system,
                             const Kokkos::View<double*, memory>& x )
    {
        const Box box = domainBox( _case );
        const double side = _case.deflation * _case.l0;
        const int dim = _case.dim;
        int cells_per_axis[3] = { 1, 1, 1 };
        for ( int d = 0; d < dim; ++d )
            cells_per_axis[d] = static_cast<int>( std::floor( ( box.hi[d] - box.lo[d] ) / side ) ) + 1;
        const int nx = cells_per_axis[0], ny = cells_per_axis[1], nz = cells_per_axis[2];
        const AggregateGrid grid{ nx, ny, nz };
        const int unknowns = system.unknowns;
        if ( static_cast<int>( _cell_of_row.extent( 0 ) ) < unknowns )
            _cell_of_row = Kokkos::View<int*, memory>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::deflation::cell_of_row" ),
                unknowns + unknowns / 8 );
        const auto cell_of_row = _cell_of_row;
        const auto particle_of = system.particle_of;
        const auto pos = _s.x;
        const double lo0 = box.lo[0], lo1 = box.lo[1], lo2 = box.lo[2];
        Kokkos::parallel_for(
            "kmps::ppe::deflation::cells", Kokkos::RangePolicy<ExecutionSpace>( space, 0, unknowns ),
            KOKKOS_LAMBDA( const int r ) {
                const int i = particle_of( r );
                // Clamped before the conversion (a position outside the box, or not finite, takes an edge cell;
                // the step's health check reports such a particle).
                const auto cell = []( const double at, const int count ) {
                    const double c = math::floor( at );
                    return c >= 0.0 ? ( c < count ? static_cast<int>( c ) : count - 1 ) : 0;
                };
                const int cx = cell( ( pos( i, 0 ) - lo0 ) / side, nx );
                const int cy = cell( ( pos( i, 1 ) - lo1 ) / side, ny );
                const int cz = dim == 3 ? cell( ( pos( i, 2 ) - lo2 ) / side, nz ) : 0;
                cell_of_row( r ) = ( cz * ny + cy ) * nx + cx;
            } );
        return _deflated.solve( system.A, system.b, x, Kokkos::subview( _cell_of_row, Kokkos::make_pair( 0, unknowns ) ),
                                grid );
    }

    // The PPE by hypre's AMG-preconditioned CG, on the host (no copy on CPU backends).
    SolveInfo solveByHypre( const PressureSystem<ExecutionSpace, memory>& system,
                            const Kokkos::View<double*, memory>& x )
    {
        const auto row_map = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), system.A.graph.row_map );
        const auto entries = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), system.A.graph.entries );
        const auto values = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), system.A.values );
        const auto b = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), system.b );
        const auto xh = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), x );
        SolveInfo info;
        if ( system.unknowns > 0 )
        {
            const HypreResult r = _hypre->solve( system.unknowns, row_map.data(), entries.data(), values.data(),
                                                 b.data(), xh.data() );
            info.iterations = r.iterations;
            info.residual = r.residual;
            info.converged = r.converged;
            info.setup_seconds = r.setup_seconds;
            info.iteration_seconds = r.solve_seconds;
        }
        else
            info.converged = true;
        Kokkos::deep_copy( x, xh );
        return info;
    }

    // Runs f as one stage: fenced and timed when profiling.
    template <class F>
    void timed( const ExecutionSpace& space, const int stage, F&& f )
    {
        if ( !_profile )
        {
            f();
            return;
        }
        space.fence();
        Kokkos::Timer timer;
        f();
        space.fence();
        _times.seconds[stage] += timer.seconds();
    }

  private:
    Case _case;
    Operator _op_velocity, _op_pressure;
    NeighborSearch<ExecutionSpace, memory> _search_velocity, _search_pressure;
    // Cells of about l0 that give the particles their order (constructor, reorder): finer than the lists' cells where
    // those are coarse, for the locality of every stage's rows (the CG's above all).
    NeighborSearch<ExecutionSpace, memory> _order_cells;
    Particles<memory> _s, _spare;
    int _fluid = 0, _walls = 0;
    NeighborList<memory> _list_velocity, _list_pressure;
    vector_view _x_ref_velocity, _x_ref_pressure; // where each list was built
    bool _velocity_list_valid = false, _pressure_list_valid = false;
    double _velocity_skin = 0.0; // [m] the skin the velocity list was last built with
    vector_view _lap_u, _grad_p, _du;
    Kokkos::View<double*, memory> _nu_t; // the eddy viscosity (method.turbulence = "sps"; empty otherwise)
    Kokkos::View<double*, memory> _n_star, _p_unknowns, _pair_weights;
    Kokkos::View<double*, memory> _source_star; // n~* (method.source_density = "compatible"; empty otherwise)
    Kokkos::View<double*, memory> _div_u_star;  // <div u*> at x* (method.source = "mixed"; empty otherwise)
    PressureAssembly<ExecutionSpace, memory> _ppe;
    ScaledCG<ExecutionSpace, memory> _cg;
    SsorCG<ExecutionSpace, memory> _ssor;
    DeflatedCG<ExecutionSpace, memory> _deflated;
    Kokkos::View<int*, memory> _cell_of_row; // the deflation's coarse cell of each PPE row
    Kokkos::View<int*, memory> _row_layers;  // the single-launch CG's layer of each PPE row
    std::unique_ptr<HyprePCG> _hypre;
    double _shifting_stiffness; // K0 of Shifting.hpp
    SourceDensityConstants _source; // n~0 and the scale of method.source_density = "compatible"
    std::vector<std::int64_t> _probe_ids;
    double _time = 0.0;
    double _u_max = 0.0;
    double _u_limit = 0.0;
    long _step = 0;
    int _unconverged = 0; // consecutive steps whose CG did not converge
    bool _profile = false;
    StageTimes _times;
};

} // namespace kmps
