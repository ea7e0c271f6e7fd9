#pragma once
// The paper's scaled CG with a coarse correction: deflation by aggregates (solver.deflation = H, in spacings; 0,
// the default, is the scaled CG as the paper has it).
//
// The scaled CG needs as many iterations as the system is wide (480 per step in the 2D 20k case): D^-1 damps the
// short waves of the residual and leaves the long ones. Deflation takes the long ones out by a coarse problem: the
// rows are grouped into aggregates, the particles in one cube (square) of side H l0 of a fixed grid over the
// domain; Z (n x k) is 1 where row i belongs to aggregate a. With E = Z^T A Z (k x k, SPD) and the projector
// P = I - A Z E^-1 Z^T, the CG runs on P A x^ = P b with D^-1 as before (Vuik, Segal & Meijerink 1999; "DEF1" of
// Tang et al. 2009), and x = Z E^-1 Z^T b + P^T x^. Its residual P (b - A x^) is b - A x of that final x, so it
// stops on ||b - A x|| / ||b||, the scaled CG's own criterion: equal accuracy. Per iteration, besides the scaled
// CG's work: Z^T (A p) (a sum per aggregate), one coarse solve (CoarseSolver: Eigen's sparse LDL^T, factored once
// per solve, solved by its two halves on two threads) and A Z e (a few entries per row).
//
// E is built row by row, in CRS, with the pattern of the grid rather than of the coupling: aggregate a's row holds
// every occupied cell within `reach` cells of a's on each axis (the largest such offset of a pair of rows that A
// couples, is 1 where the aggregates are wider than the pressure radius), zeros included; E's sums run over the
// rows in their order, so E is the same on any thread count. The aggregates are numbered by nested dissection of
// their cells (renumberByDissection) and E is factored in that order: no graph ordering per step (the coupling
// changes somewhere every step, and once the water splashes so does the set of occupied cells). The first cut's
// slab is crossed by no coupling, so L has no entry between the two halves it leaves: what the solve by parts
// relies on (CoarseSolver.hpp).
//
// CPU backends only (the coarse solve is host code): the whole solve is one kernel of one team, as the
// single-launch scaled CG, with its product A p by slices of 8 rows.
#include <kmps/CoarseSolver.hpp>
#include <kmps/ScaledCG.hpp>

#include <algorithm>
#include <array>
#include <climits>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace kmps
{

// The fixed grid of the aggregates: cells per axis (1 on the axes a 2D case lacks); cell (x, y, z) has the id
// (z ny + y) nx + x.
struct AggregateGrid
{
    int nx = 1, ny = 1, nz = 1;
    int cells() const { return nx * ny * nz; }
};

template <class ExecutionSpace, class MemorySpace>
class DeflatedCG
{
  public:
    using vector = Kokkos::View<double*, MemorySpace>;
    using matrix = typename ScaledCG<ExecutionSpace, MemorySpace>::matrix;
    static constexpr bool available =
        Kokkos::SpaceAccessibility<Kokkos::HostSpace, typename MemorySpace::memory_space>::accessible;

    DeflatedCG( const double tolerance, const int max_iterations )
        : _tolerance( tolerance )
        , _max_iterations( max_iterations )
        , _slicer( tolerance, max_iterations, CGKernels::SingleLaunch )
    {
    }

    void setProfiling( const bool on ) { _profile = on; }

    // The number of aggregates of the last solve.
    int aggregates() const { return _k; }

    // How often the last solves kept E's ordering and symbolic factorization (its pattern unchanged).
    int patternsKept() const { return _coarse.patternsKept(); }

    // Solves A x = b from the initial guess in x. cell_of_row(i): row i's cell of the grid, in [0, grid.cells()).
    // A's first entry in each row is its diagonal.
    SolveInfo solve( const matrix& A, const vector& b, const vector& x, const Kokkos::View<int*, MemorySpace>& cell_of_row,
                     const AggregateGrid& grid )
    {
        ScopedRegion region( "kmps::ppe::solve" );
        SolveInfo info;
        const int n = A.numRows();
        ExecutionSpace space;
        Kokkos::Timer setup_timer;
        reserve( n, A.nnz() );
        const auto row_map = A.graph.row_map;
        const auto entries = A.graph.entries;
        const auto values = A.values;
        const auto range = Kokkos::make_pair( 0, n );
        const vector r = Kokkos::subview( _r, range ), p = Kokkos::subview( _p, range ),
                     q = Kokkos::subview( _q, range ), dinv = Kokkos::subview( _dinv, range );
        const auto agg = Kokkos::subview( _agg, range );

        // Aggregates: the cells that hold a row, first numbered in cell order, with their cell coordinates.
        space.fence();
        const int cells = grid.cells();
        _id_of_cell.assign( cells, -1 );
        for ( int i = 0; i < n; ++i )
            _id_of_cell[cell_of_row( i )] = 0;
        int k = 0;
        _agg_cell.clear();
        for ( int cell = 0; cell < cells; ++cell )
            if ( _id_of_cell[cell] == 0 )
            {
                _id_of_cell[cell] = k++;
                _agg_cell.push_back( { cell % grid.nx, ( cell / grid.nx ) % grid.ny, cell / ( grid.nx * grid.ny ) } );
            }
        _k = k;
        for ( int i = 0; i < n; ++i )
            agg( i ) = _id_of_cell[cell_of_row( i )];

        // A Z: row i's entries summed per aggregate of their column (at most the row's length of them, kept at
        // the row's own offsets); `reach`, the largest offset on an axis between the cells of two coupled aggregates.
        const auto az_count = _az_count;
        const auto az_columns = _az_columns;
        const auto az_values = _az_values;
        const std::array<int, 3>* const agg_cell = _agg_cell.data();
        int reach = 0;
        Kokkos::parallel_reduce(
            "kmps::ppe::deflation::AZ", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
            [=]( const int i, int& far ) {
                // Slot 0 is the row's own aggregate (its diagonal's), which most entries share: summed in a
                // register, the others where they are kept. Each sum in the row's order.
                const int begin = row_map( i );
                const int own = agg( i );
                double own_sum = 0.0;
                az_columns( begin ) = own;
                int count = 1;
                for ( int e = begin; e < row_map( i + 1 ); ++e )
                {
                    const int a = agg( entries( e ) );
                    if ( a == own )
                    {
                        own_sum += values( e );
                        continue;
                    }
                    int slot = 1;
                    while ( slot < count && az_columns( begin + slot ) != a )
                        ++slot;
                    if ( slot == count )
                    {
                        az_columns( begin + count ) = a;
                        az_values( begin + count ) = 0.0;
                        ++count;
                    }
                    az_values( begin + slot ) += values( e );
                }
                az_values( begin ) = own_sum;
                az_count( i ) = count;
                const auto& mine = agg_cell[agg( i )];
                for ( int e = begin; e < begin + count; ++e )
                {
                    const auto& other = agg_cell[az_columns( e )];
                    for ( int d = 0; d < 3; ++d )
                    {
                        const int offset = other[d] > mine[d] ? other[d] - mine[d] : mine[d] - other[d];
                        far = offset > far ? offset : far;
                    }
                }
            },
            Kokkos::Max<int>( reach ) );
        // The aggregates renumbered by nested dissection of their cells (CoarseSolver factors E in that order); A Z
        // packed, renumbered, into `width` slots per row (the most any row has), contiguous: row i's at
        // i * width, the unused ones at the row's own aggregate with the value 0 (which adds nothing to any sum:
        // the same bits as the row's entries alone).
        renumberByDissection( reach );
        int width = 0;
        Kokkos::parallel_reduce(
            "kmps::ppe::deflation::AZ_width", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
            [=]( const int i, int& most ) { most = az_count( i ) > most ? az_count( i ) : most; },
            Kokkos::Max<int>( width ) );
        _width = width;
        if ( static_cast<std::size_t>( _azp_columns.extent( 0 ) ) < static_cast<std::size_t>( n ) * width )
        {
            const std::size_t capacity = static_cast<std::size_t>( n + n / 8 ) * width;
            _azp_columns = Kokkos::View<int*, MemorySpace>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::deflation::AZ_packed_columns" ), capacity );
            _azp_values = Kokkos::View<double*, MemorySpace>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::deflation::AZ_packed_values" ), capacity );
        }
        const auto azp_columns = _azp_columns;
        const auto azp_values = _azp_values;
        const int* const renumber = _renumber.data();
        Kokkos::parallel_for(
            "kmps::ppe::deflation::renumber", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ), [=]( const int i ) {
                const int own = renumber[agg( i )];
                agg( i ) = own;
                const int from = row_map( i ), count = az_count( i );
                int* const columns = azp_columns.data() + static_cast<std::size_t>( i ) * width;
                double* const packed = azp_values.data() + static_cast<std::size_t>( i ) * width;
                for ( int s = 0; s < count; ++s )
                {
                    columns[s] = renumber[az_columns( from + s )];
                    packed[s] = az_values( from + s );
                }
                for ( int s = count; s < width; ++s )
                {
                    columns[s] = own;
                    packed[s] = 0.0;
                }
            } );
        space.fence();
        _agg_start.assign( k + 1, 0 );
        for ( int i = 0; i < n; ++i )
            ++_agg_start[agg( i ) + 1];
        for ( int a = 0; a < k; ++a )
            _agg_start[a + 1] += _agg_start[a];
        _agg_rows.resize( n );
        _agg_fill.assign( _agg_start.begin(), _agg_start.end() - 1 );
        for ( int i = 0; i < n; ++i )
            _agg_rows[_agg_fill[agg( i )]++] = i;

        // E = Z^T (A Z) in CRS, row a: the occupied cells within `reach` of a's on each axis, in aggregate order,
        // each the sum over a's rows, in their order, of their A Z entries in that column.
        _e_start.resize( k + 1 );
        const int* const id_of_cell = _id_of_cell.data();
        int* const e_start = _e_start.data();
        const AggregateGrid g = grid;
        const std::array<int, 3>* const cell_of_agg = _agg_cell.data(); // renumbered
        auto eachNeighbor = [=]( const int a, auto&& visit ) {
            const auto& c = cell_of_agg[a];
            for ( int z = c[2] - reach; z <= c[2] + reach; ++z )
                for ( int y = c[1] - reach; y <= c[1] + reach; ++y )
                    for ( int x = c[0] - reach; x <= c[0] + reach; ++x )
                        if ( x >= 0 && x < g.nx && y >= 0 && y < g.ny && z >= 0 && z < g.nz )
                            if ( const int b = id_of_cell[( z * g.ny + y ) * g.nx + x]; b >= 0 )
                                visit( b );
        };
        Kokkos::parallel_for(
            "kmps::ppe::deflation::E_count", Kokkos::RangePolicy<ExecutionSpace>( space, 0, k ), [=]( const int a ) {
                int count = 0;
                eachNeighbor( a, [&]( int ) { ++count; } );
                e_start[a + 1] = count;
            } );
        space.fence();
        e_start[0] = 0;
        for ( int a = 0; a < k; ++a )
            e_start[a + 1] += e_start[a];
        _e_columns.resize( e_start[k] );
        _e_values.resize( e_start[k] );
        int* const e_columns = _e_columns.data();
        double* const e_values = _e_values.data();
        const int* const agg_start = _agg_start.data();
        const int* const agg_rows = _agg_rows.data();
        Kokkos::parallel_for(
            "kmps::ppe::deflation::E", Kokkos::RangePolicy<ExecutionSpace>( space, 0, k ), [=]( const int a ) {
                int* const columns = e_columns + e_start[a];
                double* const sums = e_values + e_start[a];
                const int length = e_start[a + 1] - e_start[a];
                int at = 0;
                eachNeighbor( a, [&]( const int b ) {
                    int slot = at++; // insertion into the columns in order
                    for ( ; slot > 0 && columns[slot - 1] > b; --slot )
                        columns[slot] = columns[slot - 1];
                    columns[slot] = b;
                } );
                for ( int u = 0; u < length; ++u )
                    sums[u] = 0.0;
                for ( int u = agg_start[a]; u < agg_start[a + 1]; ++u )
                {
                    const int i = agg_rows[u];
                    const int* const row_columns = azp_columns.data() + static_cast<std::size_t>( i ) * width;
                    const double* const row_values = azp_values.data() + static_cast<std::size_t>( i ) * width;
                    for ( int s = 0; s < width; ++s )
                    {
                        const int b = row_columns[s];
                        int lo = 0, hi = length - 1; // the columns are in order; b is among them (within reach)
                        while ( lo < hi )
                        {
                            const int mid = ( lo + hi ) / 2;
                            if ( columns[mid] < b )
                                lo = mid + 1;
                            else
                                hi = mid;
                        }
                        sums[lo] += row_values[s];
                    }
                }
            } );
        space.fence();
        if ( k > 0 && !_coarse.factor( k, _e_start, _e_columns, _e_values ) )
        {
            info.residual = std::numeric_limits<double>::quiet_NaN(); // reported as a failed solve
            return info;
        }
        if ( static_cast<int>( _e.size() ) < k )
            _e.resize( k + k / 4 );
        _factor = _coarse.factorization();
        _slab0.resize( k - _split[1] );
        _slab1.resize( k - _split[1] );
        info.setup_seconds = setup_timer.seconds();

        // r = b - A x; D^-1; b.b.
        double bb = 0.0;
        Kokkos::parallel_reduce(
            "kmps::ppe::deflation::start", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
            [=]( const int i, double& sum ) {
                double ax = 0.0;
                for ( int e = row_map( i ); e < row_map( i + 1 ); ++e )
                    ax += values( e ) * x( entries( e ) );
                dinv( i ) = 1.0 / values( row_map( i ) );
                r( i ) = b( i ) - ax;
                sum += b( i ) * b( i );
            },
            Kokkos::Sum<double>( bb ) );
        const double bnorm = std::sqrt( bb );
        if ( bnorm == 0.0 )
        {
            Kokkos::deep_copy( x, 0.0 );
            info.converged = true;
            return info;
        }
        // r^ = P r = r - A Z E^-1 Z^T r; p = D^-1 r^; r^.z and r^.r^.
        coarseSolve( space, n, r );
        SumPair sums;
        const double* e_coarse = _e.data();
        Kokkos::parallel_reduce(
            "kmps::ppe::deflation::project", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
            [=]( const int i, SumPair& s ) {
                double ri = r( i );
                const int* const columns = azp_columns.data() + static_cast<std::size_t>( i ) * width;
                const double* const packed = azp_values.data() + static_cast<std::size_t>( i ) * width;
                for ( int s = 0; s < width; ++s )
                    ri -= packed[s] * e_coarse[columns[s]];
                r( i ) = ri;
                const double zi = dinv( i ) * ri;
                p( i ) = zi;
                s.first += ri * zi;
                s.second += ri * ri;
            },
            sums );
        info.residual = std::sqrt( sums.second ) / bnorm;

        Kokkos::Timer timer;
        iterate( space, A, x, sums.first, bnorm, info );

        // x = x^ + Z E^-1 Z^T (b - A x^).
        Kokkos::parallel_for(
            "kmps::ppe::deflation::final_residual", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
            [=]( const int i ) {
                double ax = 0.0;
                for ( int e = row_map( i ); e < row_map( i + 1 ); ++e )
                    ax += values( e ) * x( entries( e ) );
                r( i ) = b( i ) - ax;
            } );
        coarseSolve( space, n, r );
        Kokkos::parallel_for(
            "kmps::ppe::deflation::correct", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
            [=]( const int i ) { x( i ) += e_coarse[agg( i )]; } );
        space.fence();
        if ( _profile )
            info.iteration_seconds = timer.seconds();
        info.converged = info.residual <= _tolerance;
        return info;
    }

    std::size_t bytes() const
    {
        return 4 * sizeof( double ) * _r.extent( 0 ) + 2 * sizeof( int ) * _agg.extent( 0 ) +
               sizeof( int ) * _az_columns.span() + sizeof( double ) * _az_values.span() +
               sizeof( int ) * _azp_columns.span() + sizeof( double ) * _azp_values.span() +
               _slicer.bytes();
    }

  private:
    // Nested dissection of the aggregates' cells (George 1973): the cells are split across the longer axis of their
    // box by a slab `reach` cells thick, which no coupling crosses; the two halves are numbered first, each in the
    // same way, then the slab. Factored in that order, E keeps the fill of L near the least a grid allows, without
    // a graph ordering per step (which the coupling, changing somewhere every step, would otherwise ask for).
    // Sets _renumber (cell-order id -> new id), _agg_cell and _id_of_cell in the new numbering.
    void renumberByDissection( const int reach )
    {
        const int k = _k;
        _order.resize( k );
        for ( int a = 0; a < k; ++a )
            _order[a] = a;
        _scratch.resize( k );
        _renumber.resize( k );
        int placed = 0;
        struct Part
        {
            int first, last; // [first, last) of _order, in cell order
            bool slab;       // a slab: numbered as it is
        };
        std::vector<Part> todo{ { 0, k, false } }; // a stack: the part on top is numbered (or split) next
        while ( !todo.empty() )
        {
            const Part part = todo.back();
            todo.pop_back();
            int axis = -1, cut = 0;
            if ( !part.slab && part.last - part.first > 8 )
            {
                int lo[3] = { INT_MAX, INT_MAX, INT_MAX }, hi[3] = { INT_MIN, INT_MIN, INT_MIN };
                for ( int u = part.first; u < part.last; ++u )
                    for ( int d = 0; d < 3; ++d )
                    {
                        lo[d] = std::min( lo[d], _agg_cell[_order[u]][d] );
                        hi[d] = std::max( hi[d], _agg_cell[_order[u]][d] );
                    }
                for ( int d = 0; d < 3; ++d ) // an axis long enough for a slab with cells on both sides
                    if ( hi[d] - lo[d] >= reach + 1 && ( axis < 0 || hi[d] - lo[d] > hi[axis] - lo[axis] ) )
                        axis = d;
                if ( axis >= 0 ) // the slab [cut, cut + reach): the one leaving the two sides the most even
                {
                    _histogram.assign( hi[axis] - lo[axis] + 1, 0 );
                    for ( int u = part.first; u < part.last; ++u )
                        ++_histogram[_agg_cell[_order[u]][axis] - lo[axis]];
                    int best = -1, below = 0, total = part.last - part.first;
                    for ( int c = lo[axis] + 1; c + reach <= hi[axis]; ++c )
                    {
                        below += _histogram[c - 1 - lo[axis]];
                        int slab = 0;
                        for ( int w = 0; w < reach; ++w )
                            slab += _histogram[c + w - lo[axis]];
                        const int above = total - below - slab;
                        const int uneven = below > above ? below - above : above - below;
                        if ( best < 0 || uneven < best )
                        {
                            best = uneven;
                            cut = c;
                        }
                    }
                }
            }
            if ( part.first == 0 && part.last == k && !part.slab )
                _split[0] = _split[1] = k; // no split: all of E in part 0
            if ( axis < 0 )
            {
                for ( int u = part.first; u < part.last; ++u )
                    _renumber[_order[u]] = placed++;
                continue;
            }
            // A stable partition into: below the slab, above it, the slab.
            int below = 0, above = 0;
            for ( int u = part.first; u < part.last; ++u )
            {
                const int c = _agg_cell[_order[u]][axis];
                below += c < cut;
                above += c >= cut + reach;
            }
            int at[3] = { part.first, part.first + below, part.first + below + above };
            for ( int u = part.first; u < part.last; ++u )
            {
                const int c = _agg_cell[_order[u]][axis];
                _scratch[at[c < cut ? 0 : c >= cut + reach ? 1 : 2]++] = _order[u];
            }
            std::copy( _scratch.begin() + part.first, _scratch.begin() + part.last, _order.begin() + part.first );
            if ( part.first == 0 && part.last == k && !part.slab )
            {
                _split[0] = below;
                _split[1] = below + above;
            }
            todo.push_back( { part.first + below + above, part.last, true } );
            todo.push_back( { part.first + below, part.first + below + above, false } );
            todo.push_back( { part.first, part.first + below, false } );
        }
        _agg_cell_next.resize( k );
        for ( int a = 0; a < k; ++a )
            _agg_cell_next[_renumber[a]] = _agg_cell[a];
        std::swap( _agg_cell, _agg_cell_next );
        for ( int& id : _id_of_cell )
            if ( id >= 0 )
                id = _renumber[id];
    }

    // _e = E^-1 Z^T v (the same arithmetic as the iterations' solve by parts).
    void coarseSolve( const ExecutionSpace& space, const int n, const vector& v )
    {
        space.fence();
        std::fill( _e.begin(), _e.begin() + _k, 0.0 );
        for ( int i = 0; i < n; ++i )
            _e[_agg( i )] += v( i );
        coarseForwardPart( _factor, _split, 0, _e.data(), _slab0.data() );
        coarseForwardPart( _factor, _split, 1, _e.data(), _slab1.data() );
        coarseSlab( _factor, _split, _e.data(), _slab0.data(), _slab1.data() );
        coarseBackwardPart( _factor, _split, 0, _e.data() );
        coarseBackwardPart( _factor, _split, 1, _e.data() );
    }

    // The iterations, one kernel: one team of every thread; thread t takes the rows (and slices) of part t.
    void iterate( const ExecutionSpace& space, const matrix& A, const vector& x, const double rz_start,
                  const double bnorm, SolveInfo& info )
    {
        using policy = Kokkos::TeamPolicy<ExecutionSpace>;
        using member = typename policy::member_type;
        const int n = A.numRows();
        const auto range = Kokkos::make_pair( 0, n );
        const vector r = Kokkos::subview( _r, range ), p = Kokkos::subview( _p, range ),
                     q = Kokkos::subview( _q, range ), dinv = Kokkos::subview( _dinv, range );
        const auto agg = _agg;
        const int width = _width;
        const int* const azp_columns = _azp_columns.data();
        const double* const azp_values = _azp_values.data();
        const int team_size = policy( space, 1, 1 ).team_size_max( [=]( const member& ) {}, Kokkos::ParallelForTag() );
        _slicer.sliceRows( space, A, team_size );
        const SlicedRows<MemorySpace> sliced = _slicer.slicedRows();
        const int k = _k;
        if ( static_cast<int>( _partial.size() ) < team_size * k )
            _partial.resize( team_size * k + k );
        double* const partial = _partial.data();
        double* const e_coarse = _e.data();
        const CoarseFactor factor = _factor;
        const int split[2] = { _split[0], _split[1] };
        double* const slab0 = _slab0.data();
        double* const slab1 = _slab1.data();
        const double tolerance = _tolerance;
        const int max_iterations = _max_iterations;
        int iterations = 0;
        double residual = info.residual;
        const double residual_start = info.residual;
        const auto body = [=, &iterations, &residual]( const member& team ) {
            const int t = team.team_rank(), nt = team.team_size();
            const int first = t * sliced.rows_per_part;
            const int last = first + sliced.rows_per_part < n ? first + sliced.rows_per_part : n;
            double* const mine = partial + t * k;
            double rz = rz_start, res = residual_start;
            int it = 0;
            while ( res > tolerance && it < max_iterations )
            {
                // q = A p (slices of part t), and part t's sums of q per aggregate.
                double unused = 0.0;
                for ( int s = t * sliced.slices_per_part; s < ( t + 1 ) * sliced.slices_per_part; ++s )
                    cgProductSlice( sliced, p, q, s, unused );
                for ( int a = 0; a < k; ++a )
                    mine[a] = 0.0;
                for ( int i = first; i < last; ++i )
                    mine[agg( i )] += q( i );
                team.team_barrier();
                // c = Z^T A p over the parts in their order, into e; e = E^-1 c by its two parts (threads 0 and
                // 1, or thread 0 alone), then its slab (thread 0).
                Kokkos::parallel_for( Kokkos::TeamThreadRange( team, k ), [&]( const int a ) {
                    double s = 0.0;
                    for ( int u = 0; u < nt; ++u )
                        s += partial[u * k + a];
                    e_coarse[a] = s;
                } );
                team.team_barrier();
                const int second = nt > 1 ? 1 : 0;
                if ( t == 0 )
                    coarseForwardPart( factor, split, 0, e_coarse, slab0 );
                if ( t == second )
                    coarseForwardPart( factor, split, 1, e_coarse, slab1 );
                team.team_barrier();
                if ( t == 0 )
                    coarseSlab( factor, split, e_coarse, slab0, slab1 );
                team.team_barrier();
                if ( t == 0 )
                    coarseBackwardPart( factor, split, 0, e_coarse );
                if ( t == second )
                    coarseBackwardPart( factor, split, 1, e_coarse );
                team.team_barrier();
                // w = P A p = q - A Z e, kept in q; p.w.
                double pw = 0.0;
                Kokkos::parallel_reduce(
                    Kokkos::TeamThreadRange( team, nt ),
                    [&]( const int part, double& sum ) {
                        const int from = part * sliced.rows_per_part;
                        const int to = from + sliced.rows_per_part < n ? from + sliced.rows_per_part : n;
                        for ( int i = from; i < to; ++i )
                        {
                            double w = q( i );
                            const int* const columns = azp_columns + static_cast<std::size_t>( i ) * width;
                            const double* const packed = azp_values + static_cast<std::size_t>( i ) * width;
                            for ( int s = 0; s < width; ++s )
                                w -= packed[s] * e_coarse[columns[s]];
                            q( i ) = w;
                            sum += p( i ) * w;
                        }
                    },
                    Kokkos::Sum<double>( pw ) );
                if ( !( pw > 0.0 ) )
                    break;
                const double alpha = rz / pw;
                SumPair next;
                Kokkos::parallel_reduce(
                    Kokkos::TeamThreadRange( team, n ),
                    [&]( const int i, SumPair& sums ) { cgUpdateRow( x, r, p, q, dinv, alpha, i, sums ); },
                    Kokkos::Sum<SumPair>( next ) );
                const double beta = next.first / rz;
                Kokkos::parallel_for( Kokkos::TeamThreadRange( team, n ),
                                      [&]( const int i ) { cgDirectionRow( p, r, dinv, beta, i ); } );
                team.team_barrier();
                rz = next.first;
                ++it;
                res = std::sqrt( next.second ) / bnorm;
            }
            if ( t == 0 )
            {
                iterations = it;
                residual = res;
            }
        };
        Kokkos::parallel_for( "kmps::ppe::deflation::iterate", policy( space, 1, team_size ), body );
        space.fence();
        info.iterations = iterations;
        info.residual = residual;
    }

    void reserve( const int n, const int nnz )
    {
        if ( static_cast<int>( _r.extent( 0 ) ) < n )
        {
            const int capacity = n + n / 8;
            auto alloc = [capacity]( const char* label ) {
                return vector( Kokkos::view_alloc( Kokkos::WithoutInitializing, std::string( label ) ), capacity );
            };
            _r = alloc( "kmps::ppe::deflation::r" );
            _p = alloc( "kmps::ppe::deflation::p" );
            _q = alloc( "kmps::ppe::deflation::Ap" );
            _dinv = alloc( "kmps::ppe::deflation::inverse_diagonal" );
            _agg = Kokkos::View<int*, MemorySpace>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::deflation::aggregate" ), capacity );
            _az_count = Kokkos::View<int*, MemorySpace>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::deflation::AZ_count" ), capacity );
        }
        if ( static_cast<int>( _az_columns.extent( 0 ) ) < nnz )
        {
            const int capacity = nnz + nnz / 8;
            _az_columns = Kokkos::View<int*, MemorySpace>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::deflation::AZ_columns" ), capacity );
            _az_values = Kokkos::View<double*, MemorySpace>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::deflation::AZ_values" ), capacity );
        }
    }

    double _tolerance;
    int _max_iterations;
    bool _profile = false;
    ScaledCG<ExecutionSpace, MemorySpace> _slicer; // its product by slices
    vector _r, _p, _q, _dinv;
    Kokkos::View<int*, MemorySpace> _agg, _az_count, _az_columns, _azp_columns;
    Kokkos::View<double*, MemorySpace> _az_values, _azp_values; // A Z at A's row offsets; packed (_width per row)
    int _width = 0;
    std::vector<int> _id_of_cell, _agg_start, _agg_fill, _agg_rows, _e_start, _e_columns;
    std::vector<int> _order, _scratch, _renumber, _histogram;
    std::vector<std::array<int, 3>> _agg_cell, _agg_cell_next;
    std::vector<double> _e_values, _e, _partial, _slab0, _slab1;
    CoarseFactor _factor;
    int _split[2] = { 0, 0 }; // E's two uncoupled parts, [0, _split[0]) and [_split[0], _split[1]); then its slab
    CoarseSolver _coarse;
    int _k = 0;
};

} // namespace kmps
