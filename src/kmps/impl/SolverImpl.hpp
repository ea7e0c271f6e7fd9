#pragma once
// The solver for one backend. step() is the algorithm of the paper, stage by stage.
#include <kmps/Density.hpp>
#include <kmps/Diagnostics.hpp>
#include <kmps/Geometry.hpp>
#include <kmps/Lattice.hpp>
#include <kmps/NeighborList.hpp>
#include <kmps/PressurePoisson.hpp>
#include <kmps/ScaledCG.hpp>
#include <kmps/Solver.hpp>
#include <kmps/Update.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace kmps
{

template <class ExecutionSpace>
class Solver : public SolverBase
{
  public:
    using memory = Kokkos::Device<ExecutionSpace, typename ExecutionSpace::memory_space>;
    using vector_view = Kokkos::View<double* [3], memory>;

    Solver( const Case& c, const HostParticles& initial )
        : _case( c )
        , _op_velocity( makeOperator( c.weight, c.dim, c.l0, c.velocity_radius ) )
        , _op_pressure( makeOperator( c.weight, c.dim, c.l0, c.pressure_radius ) )
        , _s( toDevice<memory>( initial ) )
        , _spare( initial.size() )
        , _search_velocity( domainBox( c ), c.dim, std::max( c.velocity_radius, c.pressure_radius ) * c.l0 )
        , _search_pressure( domainBox( c ), c.dim, c.pressure_radius * c.l0 )
        , _lap_u( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::velocity_laplacian" ), initial.size() )
        , _grad_p( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::pressure_gradient" ), initial.size() )
        , _du( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::collision_velocity" ), initial.size() )
        , _n_star( "kmps::number_density_predicted", initial.size() )
        , _cg( c.cg_tolerance, c.cg_max_iterations )
    {
        // A speed no dam break reaches: ten times the free-fall speed from the tank's height.
        double g = 0.0;
        for ( int d = 0; d < 3; ++d )
            g += c.gravity[d] * c.gravity[d];
        _u_limit = g > 0.0 ? 10.0 * std::sqrt( 2.0 * std::sqrt( g ) * c.tank_size[c.dim - 1] )
                           : std::numeric_limits<double>::infinity();
        // Each probe follows the pressure-carrying particle nearest to it at t = 0, a wall particle if any.
        for ( const auto& probe : c.probes )
        {
            std::int64_t best = -1;
            double best_d2 = std::numeric_limits<double>::max();
            int best_rank = 3;
            for ( int i = 0; i < initial.size(); ++i )
            {
                if ( initial.type[i] == Dummy )
                    continue;
                double d2 = 0.0;
                for ( int a = 0; a < 3; ++a )
                    d2 += ( initial.x[3 * i + a] - probe.position[a] ) * ( initial.x[3 * i + a] - probe.position[a] );
                const int rank = initial.type[i] == Wall ? 0 : 1;
                if ( rank < best_rank || ( rank == best_rank && d2 < best_d2 ) )
                {
                    best = initial.id[i];
                    best_d2 = d2;
                    best_rank = rank;
                }
            }
            _probe_ids.push_back( best );
        }
        ExecutionSpace space;
        densityAtCurrentPositions( space );
        Kokkos::deep_copy( space, _s.density_prev, _s.density );
        _u_max = maxFluidSpeed( space, _s );
    }

    StepInfo step() override
    {
        ExecutionSpace space;
        const Case& c = _case;
        const int n = _s.n;

        // Delta t from the CFL condition u_max dt / l0 <= C, capped by dt_max and the viscous limit.
        double dt = std::min( c.dt_max, c.diffusion_number * c.l0 * c.l0 / c.viscosity );
        if ( _u_max > 0.0 )
            dt = std::min( dt, c.courant * c.l0 / _u_max );

        // Stages 1-2 at the current positions x^k (the velocity-radius neighbor list, n^k) were done at the end
        // of the last step, or by the constructor.

        // 5a. Explicit prediction: viscosity (Eq. 6) and gravity, then collisions.
        predict( space, _op_velocity, c.viscosity, c.gravity, dt, _s, _list_velocity, _lap_u );
        if ( c.collision )
            collide( space, c.collision_distance * c.l0, c.restitution, dt, _s, _list_velocity, _du );

        // 1-2 again at the predicted positions, for the pressure radius: n*.
        _search_pressure.build( space, _s.x, n, _list_pressure );
        numberDensity( space, _op_pressure, _s.x, _list_pressure, _n_star, n );

        // 3. The pressure Poisson equation with the source of Eq. 7 (or the standard one), by scaled CG,
        //    warm-started from the last pressure.
        const PressureParameters par{ c.source, c.beta, c.gamma, c.surface_threshold, c.density, c.compressibility };
        const auto system = assemblePressure( space, _op_pressure, par, dt, _s.x, _s.type, _list_pressure, _n_star,
                                              _s.density, _s.density_prev, n );
        const auto p = _s.p;
        const auto unknown = system.unknown;
        int unknowns = 0;
        Kokkos::parallel_reduce(
            "kmps::ppe::warm_start", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
            KOKKOS_LAMBDA( const int i, int& count ) {
                if ( unknown( i ) )
                    ++count;
                else
                    p( i ) = 0.0;
            },
            Kokkos::Sum<int>( unknowns ) );
        const SolveInfo info = _cg.solve( system.A, system.b, p );
        if ( c.clamp_negative_pressure )
            Kokkos::parallel_for(
                "kmps::ppe::clamp", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
                KOKKOS_LAMBDA( const int i ) {
                    if ( p( i ) < 0.0 )
                        p( i ) = 0.0;
                } );

        // 4-5b. Pressure gradient (Eq. 5) and the correction of velocity and position.
        correct( space, _op_pressure, c.density, dt, _s, _list_pressure, _grad_p );

        _time += dt;
        ++_step;

        // 1-2 at the new positions x^{k+1}, for the next step and for the writers: n^{k+1}; n^k becomes n^{k-1}.
        std::swap( _s.density, _s.density_prev );
        if ( c.reorder_interval > 0 && _step % c.reorder_interval == 0 )
            reorder( space );
        densityAtCurrentPositions( space );
        _u_max = maxFluidSpeed( space, _s );

        StepInfo s;
        s.step = _step;
        s.time = _time;
        s.dt = dt;
        s.u_max = _u_max;
        s.unknowns = unknowns;
        s.cg = info;
        if ( !std::isfinite( _u_max ) || _u_max > _u_limit || !std::isfinite( info.residual ) )
        {
            std::ostringstream os;
            os << "blow-up at step " << _step << ", t = " << _time << " s: largest fluid speed " << _u_max
               << " m/s (limit " << _u_limit << " m/s), CG residual " << info.residual << " after "
               << info.iterations << " iterations";
            throw BlowUp( os.str() );
        }
        return s;
    }

    double time() const override { return _time; }
    int numParticles() const override { return _s.n; }
    HostParticles snapshot() const override { return toHost( _s, _case.dim ); }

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

    // Stages 1 and 2 at the current positions: the velocity-radius neighbor list (used by the prediction of the
    // next step) and from it n^k at the pressure radius.
    void densityAtCurrentPositions( const ExecutionSpace& space )
    {
        _search_velocity.build( space, _s.x, _s.n, _list_velocity );
        numberDensity( space, _op_pressure, _s.x, _list_velocity, _s.density, _s.n );
    }

    // Renumbers the particles in cell order, for memory locality; ids go with them. (Public because nvcc refuses
    // device lambdas in private member functions.)
    void reorder( const ExecutionSpace& space )
    {
        ScopedRegion region( "kmps::reorder" );
        _search_velocity.buildCells( space, _s.x, _s.n );
        const auto order = _search_velocity.cellParticles();
        const auto from = _s;
        const auto to = _spare;
        Kokkos::parallel_for(
            "kmps::reorder::permute", Kokkos::RangePolicy<ExecutionSpace>( space, 0, _s.n ),
            KOKKOS_LAMBDA( const int i ) {
                const int j = order( i );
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

  private:
    Case _case;
    Operator _op_velocity, _op_pressure;
    Particles<memory> _s, _spare;
    NeighborSearch<ExecutionSpace, memory> _search_velocity, _search_pressure;
    NeighborList<memory> _list_velocity, _list_pressure;
    vector_view _lap_u, _grad_p, _du;
    Kokkos::View<double*, memory> _n_star;
    ScaledCG<ExecutionSpace, memory> _cg;
    std::vector<std::int64_t> _probe_ids;
    double _time = 0.0;
    double _u_max = 0.0;
    double _u_limit = 0.0;
    long _step = 0;
};

} // namespace kmps
