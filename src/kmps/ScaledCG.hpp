#pragma once
// The scaled (diagonally preconditioned) conjugate gradient of Kakuda et al. Three implementations of the same
// iteration, chosen by [solver] kernels:
//  - "three-kernel": three kernels and two reductions per iteration (q = A p with p.q; the updates of x and r
//    with r.z and r.r, z = D^-1 r never stored; p = z + beta p);
//  - "single-launch": the same three phases inside one kernel for the whole solve, run by one team of all the
//    threads with a barrier between phases: no launch or fork/join per iteration, which is what small CPU runs
//    pay for. (One team is one GPU block, so not for GPUs.) Its product A p runs over a copy of the matrix in
//    slices of 8 rows (SlicedRows below), whose 8 independent sums a CPU overlaps: the same sums in the same
//    order as the CRS rows, so the same bits, 12-15 % faster than the row-by-row loop on this project's machine.
//    Given a layer for each row (solve's `row_layers`), its threads work on the rows renumbered by layer, so
//    that each thread's rows form a slab and the threads share the rows of the planes between slabs only.
//  - "kokkos-kernels": Kokkos Kernels' spmv, dot, axpby and mult, seven calls per iteration.
// "auto" (the default) is single-launch on CPU backends and three-kernel on GPUs.
#include <kmps/HugePages.hpp>
#include <kmps/io/Case.hpp>
#include <kmps/KokkosCompat.hpp>

#include <KokkosBlas1_axpby.hpp>
#include <KokkosBlas1_dot.hpp>
#include <KokkosBlas1_mult.hpp>
#include <KokkosSparse_CrsMatrix.hpp>
#include <KokkosSparse_spmv.hpp>

#include <chrono>
#include <cmath>
#include <string>
#include <thread>
#include <vector>

namespace kmps
{

struct SolveInfo
{
    int iterations = 0;
    double residual = 0.0; // ||b - A x|| / ||b||
    bool converged = false;
    double iteration_seconds = 0.0; // time in the iterations (fenced), when profiling
    double setup_seconds = 0.0;     // setup (AMG; deflation; the single-launch CG's slices), when profiling
};

// The three phases of one scaled-CG iteration at row i, shared by the three-kernel and single-launch forms.
// 1: q_i = (A p)_i; returns p_i q_i, a term of p.Ap.
template <class Matrix, class Vector>
KOKKOS_INLINE_FUNCTION double cgProductRow( const Matrix& A, const Vector& p, const Vector& q, const int i )
{
    double s = 0.0;
    for ( int k = A.row_map( i ); k < A.row_map( i + 1 ); ++k )
        s += A.values( k ) * p( A.entries( k ) );
    q( i ) = s;
    return p( i ) * s;
}

// 2: x_i += alpha p_i, r_i -= alpha q_i; adds r_i z_i (z = D^-1 r) and r_i^2 to `sums`.
template <class Vector>
KOKKOS_INLINE_FUNCTION void cgUpdateRow( const Vector& x, const Vector& r, const Vector& p, const Vector& q,
                                         const Vector& dinv, const double alpha, const int i, SumPair& sums )
{
    x( i ) += alpha * p( i );
    const double ri = r( i ) - alpha * q( i );
    r( i ) = ri;
    sums.first += ri * dinv( i ) * ri;
    sums.second += ri * ri;
}

// 3: p_i = z_i + beta p_i.
template <class Vector>
KOKKOS_INLINE_FUNCTION void cgDirectionRow( const Vector& p, const Vector& r, const Vector& dinv, const double beta,
                                            const int i )
{
    p( i ) = dinv( i ) * r( i ) + beta * p( i );
}

// The CRS arrays as the row phases read them.
template <class RowMap, class Entries, class Values>
struct CrsRows
{
    RowMap row_map;
    Entries entries;
    Values values;
};

// The matrix in slices of 8 consecutive rows ("SELL-8"): slice c holds its rows' entries column by column,
// entry k of lane l at offsets(c) + 8 k + l, each row padded to the slice's longest with zero values at a column of
// the slice's first row. The slices follow a split of the rows into `parts` equal ranges (each part's rows cut into
// slices from its first row), the split of a team-level loop over the rows, so that each thread of the
// single-launch CG takes the slices of exactly the rows it takes in the other phases.
template <class MemorySpace>
struct SlicedRows
{
    static constexpr int width = 8;
    Kokkos::View<int*, MemorySpace> offsets; // per slice, into columns/values; one more at the end
    Kokkos::View<int*, MemorySpace> columns;
    Kokkos::View<double*, MemorySpace> values;
    int rows = 0;
    int parts = 1;
    int rows_per_part = 0;   // ceil(rows / parts): part t has rows [t r, min(rows, (t + 1) r))
    int slices_per_part = 0; // ceil(rows_per_part / width); slice c is part c / slices_per_part's

    KOKKOS_INLINE_FUNCTION int firstRow( const int c ) const
    {
        return ( c / slices_per_part ) * rows_per_part + width * ( c % slices_per_part );
    }
    // The number of rows of slice c (0 to width).
    KOKKOS_INLINE_FUNCTION int sliceRows( const int c ) const
    {
        const int t = c / slices_per_part;
        const int part_end = ( t + 1 ) * rows_per_part < rows ? ( t + 1 ) * rows_per_part : rows;
        const int n = part_end - firstRow( c );
        return n < 0 ? 0 : ( n < width ? n : width );
    }
};

// Phase 1 on slice c: q_i = (A p)_i for its rows, each sum in the order of the row's CRS entries; adds p_i q_i to
// `sum` in row order. The same bits as cgProductRow on each of the rows.
template <class MemorySpace, class Vector>
KOKKOS_INLINE_FUNCTION void cgProductSlice( const SlicedRows<MemorySpace>& sliced, const Vector& p, const Vector& q,
                                            const int c, double& sum )
{
    constexpr int w = SlicedRows<MemorySpace>::width;
    double acc[w] = { 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0 };
    const int begin = sliced.offsets( c ), end = sliced.offsets( c + 1 );
    for ( int k = begin; k < end; k += w )
        for ( int l = 0; l < w; ++l )
            acc[l] += sliced.values( k + l ) * p( sliced.columns( k + l ) );
    const int first = sliced.firstRow( c ), count = sliced.sliceRows( c );
    for ( int l = 0; l < count; ++l )
    {
        q( first + l ) = acc[l];
        sum += p( first + l ) * acc[l];
    }
}

template <class ExecutionSpace, class MemorySpace>
class ScaledCG
{
  public:
    using vector = Kokkos::View<double*, MemorySpace>;
    using matrix = KokkosSparse::CrsMatrix<double, int, Kokkos::Device<ExecutionSpace, typename MemorySpace::memory_space>,
                                           void, int>;

    ScaledCG( const double tolerance, const int max_iterations, const CGKernels kernels = CGKernels::Auto )
        : _tolerance( tolerance )
        , _max_iterations( max_iterations )
        , _kernels( kernels )
    {
        if ( _kernels == CGKernels::Auto )
            _kernels = Kokkos::SpaceAccessibility<Kokkos::HostSpace, typename MemorySpace::memory_space>::accessible
                           ? CGKernels::SingleLaunch
                           : CGKernels::ThreeKernel;
    }

    CGKernels kernels() const { return _kernels; }

    // With profiling on, the iterations are fenced and timed (SolveInfo::iteration_seconds).
    void setProfiling( const bool on ) { _profile = on; }

    using layers = Kokkos::View<const int*, MemorySpace>;

    // Solves A x = b from the initial guess in x (warm start). `row_layers` (optional: one per row, 0 or more):
    // the single-launch CG of several threads splits the rows among them in the order of their layers (rows of a
    // layer in their order), where it would split them in row order. A layer is meant as a slab of space (the
    // Solver's: one spacing thick, along the last axis), so that the threads share the rows of the planes between
    // their slabs only: in row order the threads of the 3D dam break at 10^4 particles shared 74 % of the rows
    // (fluid rows first, then wall rows), and the caches moving the shared ones between the cores took as long as
    // the second thread saved.
    SolveInfo solve( const matrix& A, const vector& b, const vector& x, const layers& row_layers = layers() )
    {
        ScopedRegion region( "kmps::ppe::solve" );
        const int n = A.numRows();
        reserve( n );
        const auto range = Kokkos::make_pair( 0, n );
        const vector r = Kokkos::subview( _r, range ), z = Kokkos::subview( _z, range ),
                     p = Kokkos::subview( _p, range ), q = Kokkos::subview( _q, range ),
                     dinv = Kokkos::subview( _dinv, range );
        const auto row_map = A.graph.row_map;
        const auto entries = A.graph.entries;
        const auto values = A.values;
        const CrsRows<decltype( row_map ), decltype( entries ), decltype( values )> rows{ row_map, entries, values };
        ExecutionSpace space;

        // The single-launch CG's rows: in slices for its team, renumbered by layer where there are layers and
        // several threads (the CG's vectors then in the new numbering, x copied into it and back).
        Kokkos::Timer setup_timer;
        const int team_size = _kernels == CGKernels::SingleLaunch ? teamSize( space ) : 1;
        constexpr bool host =
            Kokkos::SpaceAccessibility<Kokkos::HostSpace, typename MemorySpace::memory_space>::accessible;
        const bool renumber = host && team_size > 1 && static_cast<int>( row_layers.extent( 0 ) ) == n && n > 0;
        if ( renumber )
            renumberByLayer( row_layers );
        if ( _kernels == CGKernels::SingleLaunch )
            sliceRows( space, A, team_size, renumber );
        const Kokkos::View<const int*, MemorySpace> new_of_old = renumber ? _new_of_old : layers();
        double setup_seconds = 0.0;
        if ( _profile )
        {
            space.fence();
            setup_seconds = setup_timer.seconds();
        }

        // D^-1; r = b - A x; p = D^-1 r; r.z, r.r and b.b (row i of A at position k of the CG's vectors).
        double bb = 0.0;
        SumPair sums;
        Kokkos::parallel_reduce(
            "kmps::ppe::cg::start", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
            KOKKOS_LAMBDA( const int i, double& sum ) {
                double d = 0.0, ax = 0.0;
                for ( int k = row_map( i ); k < row_map( i + 1 ); ++k )
                {
                    if ( entries( k ) == i )
                        d += values( k );
                    ax += values( k ) * x( entries( k ) );
                }
                const int k = renumber ? new_of_old( i ) : i;
                dinv( k ) = 1.0 / d;
                r( k ) = b( i ) - ax;
                sum += b( i ) * b( i );
            },
            Kokkos::Sum<double>( bb ) );
        Kokkos::parallel_reduce(
            "kmps::ppe::cg::start_dots", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
            KOKKOS_LAMBDA( const int i, SumPair& s ) {
                const double zi = dinv( i ) * r( i );
                p( i ) = zi;
                s.first += r( i ) * zi;
                s.second += r( i ) * r( i );
            },
            sums );

        SolveInfo info;
        info.setup_seconds = setup_seconds;
        const double bnorm = std::sqrt( bb );
        if ( bnorm == 0.0 )
        {
            Kokkos::deep_copy( x, 0.0 );
            info.converged = true;
            return info;
        }
        double rz = sums.first;
        info.residual = std::sqrt( sums.second ) / bnorm;
        Kokkos::Timer timer;
        if ( _kernels == CGKernels::KokkosKernels )
            Kokkos::deep_copy( z, p );
        if ( _kernels == CGKernels::SingleLaunch && renumber )
        {
            // x in the new numbering (in z, which the single-launch CG does not use), and back.
            Kokkos::parallel_for(
                "kmps::ppe::cg::renumber_x", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
                KOKKOS_LAMBDA( const int i ) { z( new_of_old( i ) ) = x( i ); } );
            iterateInOneKernel( space, n, z, rz, bnorm, team_size, info );
            Kokkos::parallel_for(
                "kmps::ppe::cg::number_x_back", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
                KOKKOS_LAMBDA( const int i ) { x( i ) = z( new_of_old( i ) ); } );
        }
        else if ( _kernels == CGKernels::SingleLaunch )
            iterateInOneKernel( space, n, x, rz, bnorm, team_size, info );
        while ( _kernels != CGKernels::SingleLaunch && info.residual > _tolerance &&
                info.iterations < _max_iterations )
        {
            double rr = 0.0, rz_next = 0.0;
            if ( _kernels == CGKernels::ThreeKernel )
            {
                // q = A p and p.q in one pass over the matrix.
                double pAp = 0.0;
                Kokkos::parallel_reduce(
                    "kmps::ppe::cg::spmv_dot", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
                    KOKKOS_LAMBDA( const int i, double& sum ) { sum += cgProductRow( rows, p, q, i ); },
                    Kokkos::Sum<double>( pAp ) );
                if ( !( pAp > 0.0 ) ) // breakdown (or NaN): stop and report the residual reached
                    break;
                const double alpha = rz / pAp;
                SumPair next;
                Kokkos::parallel_reduce(
                    "kmps::ppe::cg::update", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
                    KOKKOS_LAMBDA( const int i, SumPair& sums ) { cgUpdateRow( x, r, p, q, dinv, alpha, i, sums ); },
                    Kokkos::Sum<SumPair>( next ) );
                rz_next = next.first;
                rr = next.second;
                const double beta = rz_next / rz;
                Kokkos::parallel_for(
                    "kmps::ppe::cg::direction", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
                    KOKKOS_LAMBDA( const int i ) { cgDirectionRow( p, r, dinv, beta, i ); } );
            }
            else
            {
                KokkosSparse::spmv( "N", 1.0, A, p, 0.0, q );
                const double pAp = KokkosBlas::dot( p, q );
                if ( !( pAp > 0.0 ) )
                    break;
                const double alpha = rz / pAp;
                KokkosBlas::axpby( alpha, p, 1.0, x );
                KokkosBlas::axpby( -alpha, q, 1.0, r );
                KokkosBlas::mult( 0.0, z, 1.0, dinv, r );
                rz_next = KokkosBlas::dot( r, z );
                KokkosBlas::axpby( 1.0, z, rz_next / rz, p );
                rr = KokkosBlas::dot( r, r );
            }
            rz = rz_next;
            ++info.iterations;
            info.residual = std::sqrt( rr ) / bnorm;
        }
        if ( _profile )
        {
            space.fence();
            info.iteration_seconds = timer.seconds();
        }
        info.converged = info.residual <= _tolerance;
        return info;
    }

    // The bytes one iteration of the fused kernels must move at the least, for a matrix of n rows and nnz
    // entries: the matrix once (values, column indices, row offsets), p gathered once, and the vectors each
    // kernel reads and writes (spmv: p, q; update: x, p, r, q, D^-1 and x, r back; direction: r, D^-1, p and p).
    static double bytesPerIteration( const long n, const long nnz )
    {
        return 12.0 * nnz + 4.0 * ( n + 1 ) + 8.0 * ( 2 * n ) + 8.0 * ( 7 * n ) + 8.0 * ( 4 * n );
    }

    const SlicedRows<MemorySpace>& slicedRows() const { return _sliced; }

    std::size_t bytes() const
    {
        return 5 * sizeof( double ) * _r.extent( 0 ) + sizeof( int ) * ( _sliced.offsets.span() + _sliced.columns.span() ) +
               sizeof( double ) * _sliced.values.span() + sizeof( int ) * ( _new_of_old.span() + _old_of_new.span() );
    }

    // The size of the single-launch CG's team (every thread), known before the launch: the slices follow its
    // split of the rows.
    static int teamSize( const ExecutionSpace& space )
    {
        using policy = Kokkos::TeamPolicy<ExecutionSpace>;
        using member = typename policy::member_type;
        return policy( space, 1, 1 ).team_size_max( KOKKOS_LAMBDA( const member& ){}, Kokkos::ParallelForTag() );
    }

    // The iterations of solve() as one kernel (single-launch) over the slices of sliceRows( space, A, team_size,
    // renumbered) and vectors of n rows (x in the slices' numbering): one team of every thread; each phase is a
    // team-level loop over the rows, whose reductions every thread receives. Each thread keeps the same rows in
    // every phase, so only the direction p crosses threads, after a barrier. (Public because nvcc refuses device
    // lambdas in private member functions.)
    void iterateInOneKernel( const ExecutionSpace& space, const int n, const vector& x, const double rz_start,
                             const double bnorm, const int team_size, SolveInfo& info )
    {
        using policy = Kokkos::TeamPolicy<ExecutionSpace>;
        using member = typename policy::member_type;
        const auto range = Kokkos::make_pair( 0, n );
        const vector r = Kokkos::subview( _r, range ), p = Kokkos::subview( _p, range ),
                     q = Kokkos::subview( _q, range ), dinv = Kokkos::subview( _dinv, range );
        if ( _result.extent( 0 ) == 0 )
            _result = Kokkos::View<double*, MemorySpace>( "kmps::ppe::cg::result", 2 );
        const auto result = _result;
        const double tolerance = _tolerance, residual_start = info.residual;
        const int max_iterations = _max_iterations;
        const SlicedRows<MemorySpace> sliced = _sliced;
        if constexpr ( Kokkos::SpaceAccessibility<Kokkos::HostSpace, typename MemorySpace::memory_space>::accessible )
        {
            // The stamps of the team's meeting points (below), zeroed for this solve.
            const int slots = meeting_points * team_size;
            if ( static_cast<int>( _stamps.extent( 0 ) ) < slot_ints * slots )
            {
                _stamps = Kokkos::View<int*, MemorySpace>( "kmps::ppe::cg::stamps", slot_ints * slots );
                _posted = Kokkos::View<double*, MemorySpace>( "kmps::ppe::cg::posted", slot_doubles * slots );
            }
            Kokkos::deep_copy( space, _stamps, 0 );
            const auto stamps = _stamps;
            const auto posted = _posted;
            const auto body = KOKKOS_LAMBDA( const member& team )
            {
                double rz = rz_start, residual = residual_start;
                int iterations = 0;
                // On a CPU the threads meet through slots of their own: a thread posts its partial sums and a
                // stamp (the iteration) into its slot, then waits until every slot of that point carries the stamp
                // and adds the partial sums in thread order (as Kokkos' team reduction joins them: the same bits).
                // Each thread spins on plain loads of the other's stamps, where Kokkos' team barrier polls with
                // atomic updates and pauses; on this project's 2-core machine the three meetings of an iteration
                // took most of the time the second thread saved (README, Performance). The three points have slots
                // of their own, so a thread that runs ahead never overwrites a sum another has yet to read.
                const int rank = team.team_rank(), size = team.team_size();
                const int chunk = ( n + size - 1 ) / size;
                const int row_begin = chunk * rank < n ? chunk * rank : n;
                const int row_end = row_begin + chunk < n ? row_begin + chunk : n;
                const auto meet = [&]( const int point, const int stamp, const double a, const double b,
                                       SumPair& total ) {
                    meetAt( stamps.data(), posted.data(), point, rank, size, stamp, a, b, total );
                };
                while ( residual > tolerance && iterations < max_iterations )
                {
                    const int stamp = iterations + 1;
                    double part_pAp = 0.0;
                    for ( int c = rank * sliced.slices_per_part; c < ( rank + 1 ) * sliced.slices_per_part; ++c )
                        cgProductSlice( sliced, p, q, c, part_pAp );
                    SumPair pAp;
                    meet( 0, stamp, part_pAp, 0.0, pAp );
                    if ( !( pAp.first > 0.0 ) )
                        break;
                    const double alpha = rz / pAp.first;
                    SumPair part, next;
                    for ( int i = row_begin; i < row_end; ++i )
                        cgUpdateRow( x, r, p, q, dinv, alpha, i, part );
                    meet( 1, stamp, part.first, part.second, next );
                    const double beta = next.first / rz;
                    for ( int i = row_begin; i < row_end; ++i )
                        cgDirectionRow( p, r, dinv, beta, i );
                    SumPair none;
                    meet( 2, stamp, 0.0, 0.0, none );
                    rz = next.first;
                    ++iterations;
                    residual = math::sqrt( next.second ) / bnorm;
                }
                Kokkos::single( Kokkos::PerTeam( team ), [&]() {
                    result( 0 ) = iterations;
                    result( 1 ) = residual;
                } );
            };
            Kokkos::parallel_for( "kmps::ppe::cg::single_launch", policy( space, 1, team_size ), body );
        }
        else
        {
            const auto body = KOKKOS_LAMBDA( const member& team )
            {
                double rz = rz_start, residual = residual_start;
                int iterations = 0;
                while ( residual > tolerance && iterations < max_iterations )
                {
                    // q = A p by slices, and p.Ap: each thread takes its part (the rows a team-level loop over
                    // the rows gives it) and adds p_i q_i in row order, as cgProductRow's loop would.
                    double pAp = 0.0;
                    Kokkos::parallel_reduce(
                        Kokkos::TeamThreadRange( team, sliced.parts ),
                        [&]( const int part, double& sum ) {
                            for ( int c = part * sliced.slices_per_part; c < ( part + 1 ) * sliced.slices_per_part;
                                  ++c )
                                cgProductSlice( sliced, p, q, c, sum );
                        },
                        Kokkos::Sum<double>( pAp ) );
                    if ( !( pAp > 0.0 ) )
                        break;
                    const double alpha = rz / pAp;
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
                    ++iterations;
                    residual = math::sqrt( next.second ) / bnorm;
                }
                Kokkos::single( Kokkos::PerTeam( team ), [&]() {
                    result( 0 ) = iterations;
                    result( 1 ) = residual;
                } );
            };
            Kokkos::parallel_for( "kmps::ppe::cg::single_launch", policy( space, 1, team_size ), body );
        }
        const auto host = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), _result );
        info.iterations = static_cast<int>( host( 0 ) );
        info.residual = host( 1 );
    }

    // The slices of A for a team of `parts` threads (a copy of the matrix, made at each solve: one pass over it);
    // `renumbered`: of A's rows and columns in the numbering of renumberByLayer (row i of A is the slices' row
    // newOfOld()( i ), its entries in their order).
    void sliceRows( const ExecutionSpace& space, const matrix& A, const int parts, const bool renumbered = false )
    {
        constexpr int w = SlicedRows<MemorySpace>::width;
        SlicedRows<MemorySpace>& s = _sliced;
        s.rows = A.numRows();
        s.parts = parts;
        s.rows_per_part = ( s.rows + parts - 1 ) / parts;
        s.slices_per_part = ( s.rows_per_part + w - 1 ) / w;
        const int slices = parts * s.slices_per_part;
        if ( static_cast<int>( s.offsets.extent( 0 ) ) < slices + 1 )
            s.offsets = Kokkos::View<int*, MemorySpace>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::cg::slice_offsets" ),
                slices + 1 + slices / 8 );
        const auto row_map = A.graph.row_map;
        const auto entries = A.graph.entries;
        const auto values = A.values;
        const SlicedRows<MemorySpace> layout = s;
        const auto offsets = s.offsets;
        const Kokkos::View<const int*, MemorySpace> old_of_new = renumbered ? _old_of_new : layers(),
                                                    new_of_old = renumbered ? _new_of_old : layers();
        int total = 0;
        Kokkos::parallel_scan(
            "kmps::ppe::cg::slice_scan", Kokkos::RangePolicy<ExecutionSpace>( space, 0, slices + 1 ),
            KOKKOS_LAMBDA( const int c, int& sum, const bool final ) {
                int longest = 0;
                const int first = c < slices ? layout.firstRow( c ) : 0, count = c < slices ? layout.sliceRows( c ) : 0;
                for ( int l = 0; l < count; ++l )
                {
                    const int row = renumbered ? old_of_new( first + l ) : first + l;
                    const int len = row_map( row + 1 ) - row_map( row );
                    longest = len > longest ? len : longest;
                }
                if ( final )
                    offsets( c ) = sum;
                sum += w * longest;
            },
            total );
        if ( static_cast<int>( s.columns.extent( 0 ) ) < total )
        {
            s.columns = Kokkos::View<int*, MemorySpace>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::cg::slice_columns" ), total + total / 8 );
            s.values = Kokkos::View<double*, MemorySpace>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::cg::slice_values" ), total + total / 8 );
            adviseHugePages( s.columns );
            adviseHugePages( s.values );
        }
        const auto columns = s.columns;
        const auto sliced_values = s.values;
        Kokkos::parallel_for(
            "kmps::ppe::cg::slice_fill", Kokkos::RangePolicy<ExecutionSpace>( space, 0, slices ),
            KOKKOS_LAMBDA( const int c ) {
                const int base = offsets( c ), longest = ( offsets( c + 1 ) - base ) / w;
                const int first = layout.firstRow( c ), count = layout.sliceRows( c );
                // Entry k of the slice's 8 rows at a time: the slice's storage written in order.
                int begin[w], len[w];
                for ( int l = 0; l < w; ++l )
                {
                    const int row = l < count ? ( renumbered ? old_of_new( first + l ) : first + l ) : 0;
                    begin[l] = l < count ? row_map( row ) : 0;
                    len[l] = l < count ? row_map( row + 1 ) - begin[l] : 0;
                }
                for ( int k = 0; k < longest; ++k )
                    for ( int l = 0; l < w; ++l )
                    {
                        const bool entry = k < len[l];
                        const int column = entry ? entries( begin[l] + k ) : first;
                        columns( base + w * k + l ) = entry && renumbered ? new_of_old( column ) : column;
                        sliced_values( base + w * k + l ) = entry ? values( begin[l] + k ) : 0.0;
                    }
            } );
    }

    // The numbering by layer: rows in the order of their layers, those of a layer in row order (a stable counting
    // sort, on the host: the single-launch CG runs on CPU backends only).
    void renumberByLayer( const layers& row_layers )
    {
        const int n = static_cast<int>( row_layers.extent( 0 ) );
        if ( static_cast<int>( _new_of_old.extent( 0 ) ) < n )
        {
            _new_of_old = Kokkos::View<int*, MemorySpace>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::cg::new_of_old" ), n + n / 8 );
            _old_of_new = Kokkos::View<int*, MemorySpace>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::cg::old_of_new" ), n + n / 8 );
        }
        if constexpr ( Kokkos::SpaceAccessibility<Kokkos::HostSpace, typename MemorySpace::memory_space>::accessible )
        {
            Kokkos::fence(); // the layers, written by a kernel
            int top = 0;
            for ( int i = 0; i < n; ++i )
                top = row_layers( i ) > top ? row_layers( i ) : top;
            _layer_starts.assign( top + 2, 0 );
            for ( int i = 0; i < n; ++i )
                ++_layer_starts[row_layers( i ) + 1];
            for ( int l = 0; l <= top; ++l )
                _layer_starts[l + 1] += _layer_starts[l];
            for ( int i = 0; i < n; ++i )
            {
                const int k = _layer_starts[row_layers( i )]++;
                _new_of_old( i ) = k;
                _old_of_new( k ) = i;
            }
        }
    }

    const Kokkos::View<int*, MemorySpace>& newOfOld() const { return _new_of_old; }

    // One meeting of the single-launch CG's team on a CPU, at meeting point `point` of iteration `stamp`: the
    // thread posts its partial sums (a, b) and the stamp into its slot, then waits until every slot of that point
    // carries the stamp and adds the partial sums in thread order (as Kokkos' team reduction joins them: the same
    // bits) into total.
    KOKKOS_INLINE_FUNCTION static void meetAt( int* const stamps, double* const posted, const int point,
                                               const int rank, const int size, const int stamp, const double a,
                                               const double b, SumPair& total )
    {
        double* const mine = posted + slot_doubles * ( point * size + rank );
        mine[0] = a;
        mine[1] = b;
        Kokkos::memory_fence(); // the sums before the stamp
        *static_cast<volatile int*>( stamps + slot_ints * ( point * size + rank ) ) = stamp;
        for ( int t = 0; t < size; ++t )
        {
#if !defined( __CUDA_ARCH__ )
            awaitStamp( stamps + slot_ints * ( point * size + t ), stamp );
#endif
            Kokkos::memory_fence(); // the stamp before the sums
            const double* const sums = posted + slot_doubles * ( point * size + t );
            total.first = t == 0 ? sums[0] : total.first + sums[0];
            total.second = t == 0 ? sums[1] : total.second + sums[1];
        }
    }

    // The single-launch CG's meeting, timed on this machine: `count` meetings of the team of every thread in one
    // kernel, with no work between them; seconds per meeting (0 on GPUs and with one thread). An iteration of
    // that CG holds three, and its threads share the rows of the planes between their parts through the same
    // caches: the small systems' iteration follows this figure as the large ones' follows the STREAM triad.
    static double meetingSeconds( const ExecutionSpace& space, const int count )
    {
        const int team_size = teamSize( space );
        if constexpr ( Kokkos::SpaceAccessibility<Kokkos::HostSpace, typename MemorySpace::memory_space>::accessible )
        {
            if ( team_size < 2 || count < 1 )
                return 0.0;
            using policy = Kokkos::TeamPolicy<ExecutionSpace>;
            using member = typename policy::member_type;
            Kokkos::View<int*, MemorySpace> stamps( "kmps::bench::meeting_stamps", slot_ints * meeting_points * team_size );
            Kokkos::View<double*, MemorySpace> posted( "kmps::bench::meeting_sums",
                                                       slot_doubles * meeting_points * team_size );
            space.fence();
            Kokkos::Timer timer;
            Kokkos::parallel_for(
                "kmps::bench::meetings", policy( space, 1, team_size ), KOKKOS_LAMBDA( const member& team ) {
                    SumPair total;
                    for ( int k = 1; k <= count; ++k )
                        meetAt( stamps.data(), posted.data(), k % meeting_points, team.team_rank(),
                                team.team_size(), ( k + meeting_points - 1 ) / meeting_points, 1.0, 0.0, total );
                } );
            space.fence();
            return timer.seconds() / count;
        }
        else
        {
            (void)space;
            return 0.0;
        }
    }

  private:
    void reserve( const int n )
    {
        if ( static_cast<int>( _r.extent( 0 ) ) >= n )
            return;
        const int capacity = n + n / 8;
        auto alloc = [capacity]( const char* label ) {
            vector v( Kokkos::view_alloc( Kokkos::WithoutInitializing, std::string( label ) ), capacity );
            adviseHugePages( v );
            return v;
        };
        _r = alloc( "kmps::ppe::cg::r" );
        _z = alloc( "kmps::ppe::cg::z" );
        _p = alloc( "kmps::ppe::cg::p" );
        _q = alloc( "kmps::ppe::cg::Ap" );
        _dinv = alloc( "kmps::ppe::cg::inverse_diagonal" );
    }

    double _tolerance;
    int _max_iterations;
    CGKernels _kernels;
    bool _profile = false;
    vector _r, _z, _p, _q, _dinv;
    Kokkos::View<double*, MemorySpace> _result;
    SlicedRows<MemorySpace> _sliced;
    // The single-launch CG's meeting points on a CPU: per point and thread a stamp and two partial sums, each slot a
    // cache line of its own.
    static constexpr int meeting_points = 3, slot_ints = 16, slot_doubles = 8;

    // Waits until *stamp reaches `value` (another thread of the team posts it). It spins on plain loads for up to
    // spin_budget, then sleeps between polls, so that threads beyond the free cores (several runs at once, a busy
    // machine) still come round. A sleep, however short asked, lasts some 60 us on Linux (its timer slack): a
    // budget of polls (4,096, a few microseconds) sent the threads of a 15 us iteration to sleep often on a
    // machine whose cores are shared, and made the 2D CG 7x slower (README, Performance); the clock is read once
    // every 1,024 polls.
    static void awaitStamp( const volatile int* const stamp, const int value )
    {
        using clock = std::chrono::steady_clock;
        clock::time_point start{};
        for ( long long polls = 1; *stamp < value; ++polls )
        {
            if ( polls % 1024 != 0 )
                continue;
            const clock::time_point now = clock::now();
            if ( polls == 1024 )
                start = now;
            else if ( now - start > spin_budget )
                std::this_thread::sleep_for( std::chrono::microseconds( 1 ) );
        }
    }
    static constexpr std::chrono::microseconds spin_budget{ 200 };
    Kokkos::View<int*, MemorySpace> _stamps;
    Kokkos::View<double*, MemorySpace> _posted;
    // The numbering by layer (renumberByLayer): the position of each row of A among the CG's rows, and back.
    Kokkos::View<int*, MemorySpace> _new_of_old, _old_of_new;
    std::vector<int> _layer_starts;
};

} // namespace kmps
