#pragma once
// An option beside the paper's scaled CG (solver.method = "ssor-pcg"): the CG preconditioned by block-Jacobi
// symmetric SOR, in Eisenstat's form.
//
// The rows are cut into B blocks of consecutive rows (solver.blocks; the particles are in cell order, so a block
// is a patch of the fluid). Within a block, A = L + D + U (strictly lower, diagonal, strictly upper); C is what
// couples the blocks. With D~ = D / omega the preconditioner is
//     M = (D~ + L) D~^-1 (D~ + U),
// symmetric positive definite for 0 < omega < 2 (U = L^T as A is symmetric). Eisenstat's trick runs the CG on
// B y = (D~ + L)^-1 b with B = (D~ + L)^-1 A (D~ + U)^-1 and D~ as its preconditioner: since
//     A = (D~ + L) + (D~ + U) + (D - 2 D~) + C,
// B p = t + (D~ + L)^-1 (p + (D - 2 D~) t + C t) with t = (D~ + U)^-1 p: one backward sweep (the upper half of each
// block) and one forward sweep (the whole row: its lower half on the sweep's result, every entry on t) per
// iteration, about one pass over the matrix, the cost of the scaled CG's A p. The forward sweep also forms A t,
// so the true residual b - A x is updated alongside (x advances by alpha t) and the iteration stops on
// ||b - A x|| / ||b|| <= tolerance, the scaled CG's criterion: equal accuracy, fewer iterations.
//
// The blocks are independent within a sweep: one thread takes whole blocks. The preconditioner depends on the
// number of blocks only, and the dot products are summed per block and then over blocks in block order, so for a
// given solver.blocks the single-launch form (CPU backends) gives the same bits for every thread count and on
// Serial. By default there are two blocks per thread: the answer then depends on the thread count (within the
// tolerance). The three-kernel form (GPUs) sums blocks by Kokkos' reductions.
#include <kmps/io/Case.hpp>
#include <kmps/KokkosCompat.hpp>
#include <kmps/ScaledCG.hpp>

#include <KokkosSparse_CrsMatrix.hpp>

#include <cmath>
#include <string>

namespace kmps
{

// A's rows reordered for the sweeps: entry row_map(i) is the diagonal; then the off-diagonal entries of the same
// block below the diagonal ([row_map(i) + 1, lower_end(i)), by increasing column), above it ([lower_end(i),
// upper_end(i)), by decreasing column), and those of other blocks ([upper_end(i), row_map(i + 1)), in the CRS
// order). Each sweep's sum takes the rows it has just computed last (the nearest first), so that the rest of the
// sum does not wait for them.
template <class MemorySpace>
struct SsorRows
{
    Kokkos::View<const int*, MemorySpace> row_map;
    Kokkos::View<int*, MemorySpace> lower_end, upper_end, columns;
    Kokkos::View<double*, MemorySpace> values;
    Kokkos::View<double*, MemorySpace> d, inv_d; // D~_i = D_i / omega and its inverse
    int rows = 0;
    int blocks = 1;
    int rows_per_block = 1;
    double omega = 1.0;

    KOKKOS_INLINE_FUNCTION int begin( const int b ) const { return b * rows_per_block; }
    KOKKOS_INLINE_FUNCTION int end( const int b ) const
    {
        return ( b + 1 ) * rows_per_block < rows ? ( b + 1 ) * rows_per_block : rows;
    }
};

// The vectors of one solve.
template <class MemorySpace>
struct SsorVectors
{
    Kokkos::View<double*, MemorySpace> x, r, rhat, p, t, u, q;
};

// Backward sweep at row i: p_i = D~_i rhat_i + beta p_i (the new direction, when `direction`), then
// t_i = (p_i - sum_{j > i in the block} a_ij t_j) / D~_i. A block takes its rows from the last to the first.
template <class MemorySpace>
KOKKOS_INLINE_FUNCTION void ssorBackwardRow( const SsorRows<MemorySpace>& m, const SsorVectors<MemorySpace>& v,
                                             const int i, const bool direction, const double beta )
{
    const double d = m.d( i );
    double pi = v.p( i );
    if ( direction )
    {
        pi = d * v.rhat( i ) + beta * pi;
        v.p( i ) = pi;
    }
    // Two partial sums (even and odd entries): half the chain of dependent additions a row waits for.
    double s0 = 0.0, s1 = 0.0;
    const int first = m.lower_end( i ), last = m.upper_end( i );
    int k = first;
    for ( ; k + 1 < last; k += 2 )
    {
        s0 += m.values( k ) * v.t( m.columns( k ) );
        s1 += m.values( k + 1 ) * v.t( m.columns( k + 1 ) );
    }
    if ( k < last )
        s0 += m.values( k ) * v.t( m.columns( k ) );
    v.t( i ) = ( pi - ( s0 + s1 ) ) * m.inv_d( i );
}

// Forward sweep at row i (after every block's backward sweep): u = (D~ + L)^-1 (p + (D - 2 D~) t + C t) and
// q = A t; returns p_i (B p)_i = p_i (t_i + u_i). The upper half of A t is not summed again: the backward sweep
// made it p_i - D~_i t_i. A block takes its rows from the first to the last.
template <class MemorySpace>
KOKKOS_INLINE_FUNCTION double ssorForwardRow( const SsorRows<MemorySpace>& m, const SsorVectors<MemorySpace>& v,
                                              const int i )
{
    const double omega = m.omega;
    const int k0 = m.row_map( i ), lower = m.lower_end( i ), upper = m.upper_end( i ), k1 = m.row_map( i + 1 );
    const double d = m.d( i ), ti = v.t( i ), pi = v.p( i );
    double other_t = 0.0;
    for ( int k = upper; k < k1; ++k )
        other_t += m.values( k ) * v.t( m.columns( k ) );
    double lower_t0 = 0.0, lower_t1 = 0.0, lower_u0 = 0.0, lower_u1 = 0.0; // even and odd entries
    int k = k0 + 1;
    for ( ; k + 1 < lower; k += 2 )
    {
        const int j0 = m.columns( k ), j1 = m.columns( k + 1 );
        const double a0 = m.values( k ), a1 = m.values( k + 1 );
        lower_t0 += a0 * v.t( j0 );
        lower_u0 += a0 * v.u( j0 );
        lower_t1 += a1 * v.t( j1 );
        lower_u1 += a1 * v.u( j1 );
    }
    if ( k < lower )
    {
        const int j = m.columns( k );
        lower_t0 += m.values( k ) * v.t( j );
        lower_u0 += m.values( k ) * v.u( j );
    }
    const double ui = ( pi + ( omega - 2.0 ) * d * ti + other_t - ( lower_u0 + lower_u1 ) ) * m.inv_d( i );
    v.u( i ) = ui;
    v.q( i ) = ( omega - 1.0 ) * d * ti + pi + ( lower_t0 + lower_t1 ) + other_t;
    return pi * ( ti + ui );
}

// The sweeps over blocks b0 and b1 = b0 + 1 in lockstep (b1 = -1: b0 alone): their rows are independent, so a
// CPU overlaps the two chains of dependent rows. Each block's sum is its own, in its row order: the same bits as
// one block after the other.
template <class MemorySpace>
KOKKOS_INLINE_FUNCTION void ssorBackwardBlocks( const SsorRows<MemorySpace>& m, const SsorVectors<MemorySpace>& v,
                                                const int b0, const int b1, const bool direction, const double beta )
{
    const int e0 = m.end( b0 ), n0 = e0 - m.begin( b0 );
    const int e1 = b1 < 0 ? 0 : m.end( b1 ), n1 = b1 < 0 ? 0 : e1 - m.begin( b1 );
    const int both = n0 < n1 ? n0 : n1;
    for ( int k = 0; k < both; ++k )
    {
        ssorBackwardRow( m, v, e0 - 1 - k, direction, beta );
        ssorBackwardRow( m, v, e1 - 1 - k, direction, beta );
    }
    for ( int k = both; k < n0; ++k )
        ssorBackwardRow( m, v, e0 - 1 - k, direction, beta );
    for ( int k = both; k < n1; ++k )
        ssorBackwardRow( m, v, e1 - 1 - k, direction, beta );
}

template <class MemorySpace>
KOKKOS_INLINE_FUNCTION void ssorForwardBlocks( const SsorRows<MemorySpace>& m, const SsorVectors<MemorySpace>& v,
                                               const int b0, const int b1, double& pw0, double& pw1 )
{
    const int f0 = m.begin( b0 ), n0 = m.end( b0 ) - f0;
    const int f1 = b1 < 0 ? 0 : m.begin( b1 ), n1 = b1 < 0 ? 0 : m.end( b1 ) - f1;
    const int both = n0 < n1 ? n0 : n1;
    pw0 = 0.0;
    pw1 = 0.0;
    for ( int k = 0; k < both; ++k )
    {
        pw0 += ssorForwardRow( m, v, f0 + k );
        pw1 += ssorForwardRow( m, v, f1 + k );
    }
    for ( int k = both; k < n0; ++k )
        pw0 += ssorForwardRow( m, v, f0 + k );
    for ( int k = both; k < n1; ++k )
        pw1 += ssorForwardRow( m, v, f1 + k );
}

// The updates at row i: x += alpha t, r -= alpha A t, rhat -= alpha B p; adds rhat_i D~_i rhat_i and r_i^2.
template <class MemorySpace>
KOKKOS_INLINE_FUNCTION void ssorUpdateRow( const SsorRows<MemorySpace>& m, const SsorVectors<MemorySpace>& v,
                                           const double alpha, const int i, SumPair& sums )
{
    const double ti = v.t( i );
    v.x( i ) += alpha * ti;
    const double ri = v.r( i ) - alpha * v.q( i );
    v.r( i ) = ri;
    const double rh = v.rhat( i ) - alpha * ( ti + v.u( i ) );
    v.rhat( i ) = rh;
    sums.first += rh * m.d( i ) * rh;
    sums.second += ri * ri;
}

template <class ExecutionSpace, class MemorySpace>
class SsorCG
{
  public:
    using vector = Kokkos::View<double*, MemorySpace>;
    using matrix = KokkosSparse::CrsMatrix<double, int, Kokkos::Device<ExecutionSpace, typename MemorySpace::memory_space>,
                                           void, int>;

    // blocks: the number of blocks, 0 for the default: two per thread on CPU backends (each block boundary costs
    // iterations: 104, 135, 146 and 187 per step for 1, 2, 4 and 16 blocks on the 2D 20k case), one per 32 rows on
    // GPUs.
    SsorCG( const double tolerance, const int max_iterations, const double omega, const int blocks,
            const CGKernels kernels = CGKernels::Auto )
        : _tolerance( tolerance )
        , _max_iterations( max_iterations )
        , _omega( omega )
        , _blocks( blocks )
        , _kernels( kernels )
    {
        if ( _kernels == CGKernels::Auto || _kernels == CGKernels::KokkosKernels )
            _kernels = host_accessible ? CGKernels::SingleLaunch : CGKernels::ThreeKernel;
    }

    CGKernels kernels() const { return _kernels; }
    void setProfiling( const bool on ) { _profile = on; }

    // The number of blocks for a matrix of n rows.
    int blocksFor( const int n ) const
    {
        int b = _blocks;
        if ( b <= 0 )
            b = host_accessible ? 2 * ExecutionSpace().concurrency() : ( n + 31 ) / 32;
        return std::max( 1, std::min( b, std::max( n, 1 ) ) );
    }

    // Solves A x = b from the initial guess in x (warm start). A's first entry in each row is its diagonal.
    SolveInfo solve( const matrix& A, const vector& b, const vector& x )
    {
        ScopedRegion region( "kmps::ppe::solve" );
        const int n = A.numRows();
        ExecutionSpace space;
        reserve( n, A.nnz() );
        arrange( space, A );
        const SsorRows<MemorySpace> m = _rows;
        const auto range = Kokkos::make_pair( 0, n );
        const SsorVectors<MemorySpace> v{ x,
                                          Kokkos::subview( _r, range ),
                                          Kokkos::subview( _rhat, range ),
                                          Kokkos::subview( _p, range ),
                                          Kokkos::subview( _t, range ),
                                          Kokkos::subview( _u, range ),
                                          Kokkos::subview( _q, range ) };

        // Block by block: r = b - A x; rhat = (D~ + L)^-1 r; p = D~ rhat; the block's b.b, rhat.D~rhat and r.r,
        // summed over the blocks in their order (the same bits for any thread count).
        if ( static_cast<int>( _partials.extent( 0 ) ) < 3 * m.blocks )
        {
            _partials = Kokkos::View<double*, MemorySpace>( "kmps::ppe::ssor::partials", 3 * m.blocks );
            _partials_host = Kokkos::create_mirror_view( _partials );
        }
        const auto partials = _partials;
        const int nb = m.blocks;
        Kokkos::parallel_for(
            "kmps::ppe::ssor::start", Kokkos::RangePolicy<ExecutionSpace>( space, 0, nb ),
            KOKKOS_LAMBDA( const int blk ) {
                double sum_bb = 0.0, sum_rz = 0.0, sum_rr = 0.0;
                for ( int i = m.begin( blk ); i < m.end( blk ); ++i )
                {
                    double ax = 0.0, low = 0.0;
                    for ( int k = m.row_map( i ); k < m.row_map( i + 1 ); ++k )
                        ax += m.values( k ) * x( m.columns( k ) );
                    for ( int k = m.row_map( i ) + 1; k < m.lower_end( i ); ++k )
                        low += m.values( k ) * v.rhat( m.columns( k ) );
                    const double ri = b( i ) - ax, d = m.d( i );
                    const double rh = ( ri - low ) * m.inv_d( i );
                    v.r( i ) = ri;
                    v.rhat( i ) = rh;
                    v.p( i ) = d * rh;
                    sum_bb += b( i ) * b( i );
                    sum_rz += rh * d * rh;
                    sum_rr += ri * ri;
                }
                partials( blk ) = sum_bb;
                partials( nb + blk ) = sum_rz;
                partials( 2 * nb + blk ) = sum_rr;
            } );
        Kokkos::deep_copy( _partials_host, partials );
        const auto sums_host = _partials_host;
        double bb = 0.0, rz = 0.0, rr = 0.0;
        for ( int blk = 0; blk < nb; ++blk )
        {
            bb += sums_host( blk );
            rz += sums_host( nb + blk );
            rr += sums_host( 2 * nb + blk );
        }

        SolveInfo info;
        const double bnorm = std::sqrt( bb );
        if ( bnorm == 0.0 )
        {
            Kokkos::deep_copy( x, 0.0 );
            info.converged = true;
            return info;
        }
        info.residual = std::sqrt( rr ) / bnorm;
        Kokkos::Timer timer;
        if ( _kernels == CGKernels::SingleLaunch )
            iterateInOneKernel( space, v, rz, bnorm, info );
        else
            iterateByKernels( space, v, rz, bnorm, info );
        if ( _profile )
        {
            space.fence();
            info.iteration_seconds = timer.seconds();
        }
        info.converged = info.residual <= _tolerance;
        return info;
    }

    // The bytes an iteration must move at the least, for n rows and nnz entries: each off-diagonal entry once
    // (values and columns: the upper ones in the backward sweep, the others in the forward sweep); per row, in the
    // backward sweep the group bounds, D~ and its inverse, p (read and written), rhat and t; in the forward sweep
    // the row bounds, D~ and its inverse, t, p, u and q; in the update x, r and rhat (read and written), t, q, u
    // and D~.
    static double bytesPerIteration( const long n, const long nnz )
    {
        return 12.0 * static_cast<double>( nnz - n ) + ( 8.0 + 16.0 + 16.0 + 8.0 + 8.0 ) * n +
               ( 16.0 + 16.0 + 8.0 + 8.0 + 16.0 ) * n + ( 48.0 + 24.0 + 8.0 ) * n;
    }

    std::size_t bytes() const
    {
        return 8 * sizeof( double ) * _r.extent( 0 ) +
               sizeof( int ) * ( _rows.lower_end.span() + _rows.upper_end.span() + _rows.columns.span() ) +
               sizeof( double ) * _rows.values.span() + sizeof( double ) * _partials.span();
    }

    // The iterations in one kernel (CPU backends): one team of every thread, each taking whole blocks. Every dot
    // product is summed per block into `partials` and then, by every thread alike, over the blocks in their order.
    // (Public because nvcc refuses device lambdas in private member functions.)
    void iterateInOneKernel( const ExecutionSpace& space, const SsorVectors<MemorySpace>& v, const double rz_start,
                             const double bnorm, SolveInfo& info )
    {
        using policy = Kokkos::TeamPolicy<ExecutionSpace>;
        using member = typename policy::member_type;
        const SsorRows<MemorySpace> m = _rows;
        const int nb = m.blocks, pairs = ( nb + 1 ) / 2;
        if ( _result.extent( 0 ) == 0 )
            _result = Kokkos::View<double*, MemorySpace>( "kmps::ppe::ssor::result", 2 );
        const auto partials = _partials;
        const auto result = _result;
        const double tolerance = _tolerance, residual_start = info.residual;
        const int max_iterations = _max_iterations;
        const int team_size =
            policy( space, 1, 1 ).team_size_max( KOKKOS_LAMBDA( const member& ){}, Kokkos::ParallelForTag() );
        const auto body = KOKKOS_LAMBDA( const member& team )
        {
            double rz = rz_start, residual = residual_start, beta = 0.0;
            int iterations = 0;
            const auto sumOf = [&]( const int slot ) {
                double s = 0.0;
                for ( int blk = 0; blk < nb; ++blk )
                    s += partials( slot * nb + blk );
                return s;
            };
            while ( residual > tolerance && iterations < max_iterations )
            {
                Kokkos::parallel_for( Kokkos::TeamThreadRange( team, pairs ), [&]( const int pair ) {
                    ssorBackwardBlocks( m, v, 2 * pair, 2 * pair + 1 < nb ? 2 * pair + 1 : -1, iterations > 0, beta );
                } );
                team.team_barrier();
                Kokkos::parallel_for( Kokkos::TeamThreadRange( team, pairs ), [&]( const int pair ) {
                    double pw0 = 0.0, pw1 = 0.0;
                    ssorForwardBlocks( m, v, 2 * pair, 2 * pair + 1 < nb ? 2 * pair + 1 : -1, pw0, pw1 );
                    partials( 2 * pair ) = pw0;
                    if ( 2 * pair + 1 < nb )
                        partials( 2 * pair + 1 ) = pw1;
                } );
                team.team_barrier();
                const double pw = sumOf( 0 );
                if ( !( pw > 0.0 ) )
                    break;
                const double alpha = rz / pw;
                Kokkos::parallel_for( Kokkos::TeamThreadRange( team, nb ), [&]( const int blk ) {
                    SumPair s;
                    for ( int i = m.begin( blk ); i < m.end( blk ); ++i )
                        ssorUpdateRow( m, v, alpha, i, s );
                    partials( nb + blk ) = s.first;
                    partials( 2 * nb + blk ) = s.second;
                } );
                team.team_barrier();
                const double rz_next = sumOf( 1 );
                beta = rz_next / rz;
                rz = rz_next;
                ++iterations;
                residual = math::sqrt( sumOf( 2 ) ) / bnorm;
            }
            Kokkos::single( Kokkos::PerTeam( team ), [&]() {
                result( 0 ) = iterations;
                result( 1 ) = residual;
            } );
        };
        Kokkos::parallel_for( "kmps::ppe::ssor::single_launch", policy( space, 1, team_size ), body );
        const auto host = Kokkos::create_mirror_view_and_copy( Kokkos::HostSpace(), _result );
        info.iterations = static_cast<int>( host( 0 ) );
        info.residual = host( 1 );
    }

    // The iterations as three kernels each (GPUs): the backward sweeps, the forward sweeps with p.Bp, the updates
    // with the two dots.
    void iterateByKernels( const ExecutionSpace& space, const SsorVectors<MemorySpace>& v, double rz,
                           const double bnorm, SolveInfo& info )
    {
        const SsorRows<MemorySpace> m = _rows;
        const int n = m.rows;
        double beta = 0.0;
        while ( info.residual > _tolerance && info.iterations < _max_iterations )
        {
            const bool direction = info.iterations > 0;
            Kokkos::parallel_for(
                "kmps::ppe::ssor::backward", Kokkos::RangePolicy<ExecutionSpace>( space, 0, m.blocks ),
                KOKKOS_LAMBDA( const int blk ) { ssorBackwardBlocks( m, v, blk, -1, direction, beta ); } );
            double pw = 0.0;
            Kokkos::parallel_reduce(
                "kmps::ppe::ssor::forward", Kokkos::RangePolicy<ExecutionSpace>( space, 0, m.blocks ),
                KOKKOS_LAMBDA( const int blk, double& sum ) {
                    double pw0 = 0.0, pw1 = 0.0;
                    ssorForwardBlocks( m, v, blk, -1, pw0, pw1 );
                    sum += pw0;
                },
                Kokkos::Sum<double>( pw ) );
            if ( !( pw > 0.0 ) )
                break;
            const double alpha = rz / pw;
            SumPair next;
            Kokkos::parallel_reduce(
                "kmps::ppe::ssor::update", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ),
                KOKKOS_LAMBDA( const int i, SumPair& s ) { ssorUpdateRow( m, v, alpha, i, s ); },
                Kokkos::Sum<SumPair>( next ) );
            beta = next.first / rz;
            rz = next.first;
            ++info.iterations;
            info.residual = std::sqrt( next.second ) / bnorm;
        }
    }

    // A's entries grouped per row for the sweeps (SsorRows), for the current number of blocks: one pass.
    void arrange( const ExecutionSpace& space, const matrix& A )
    {
        SsorRows<MemorySpace>& s = _rows;
        s.row_map = A.graph.row_map;
        s.rows = A.numRows();
        s.blocks = blocksFor( s.rows );
        s.rows_per_block = std::max( 1, ( s.rows + s.blocks - 1 ) / s.blocks );
        s.omega = _omega;
        const SsorRows<MemorySpace> layout = s;
        const auto entries = A.graph.entries;
        const auto values = A.values;
        Kokkos::parallel_for(
            "kmps::ppe::ssor::arrange", Kokkos::RangePolicy<ExecutionSpace>( space, 0, s.rows ),
            KOKKOS_LAMBDA( const int i ) {
                const int k0 = layout.row_map( i ), k1 = layout.row_map( i + 1 );
                const int blk = i / layout.rows_per_block;
                const int first = layout.begin( blk ), last = layout.end( blk );
                layout.columns( k0 ) = entries( k0 );
                layout.values( k0 ) = values( k0 );
                layout.d( i ) = values( k0 ) / layout.omega;
                layout.inv_d( i ) = layout.omega / values( k0 );
                int e = k0 + 1;
                for ( int group = 0; group < 3; ++group )
                {
                    for ( int k = k0 + 1; k < k1; ++k )
                    {
                        const int j = entries( k );
                        const int g = j >= first && j < i ? 0 : ( j > i && j < last ? 1 : 2 );
                        if ( g == group )
                        {
                            layout.columns( e ) = j;
                            layout.values( e ) = values( k );
                            ++e;
                        }
                    }
                    if ( group == 0 )
                        layout.lower_end( i ) = e;
                    else if ( group == 1 )
                        layout.upper_end( i ) = e;
                }
                // Lower by increasing column, upper by decreasing column (insertion sorts of a few entries).
                const auto sort = [&]( const int from, const int to, const int sign ) {
                    for ( int a = from + 1; a < to; ++a )
                    {
                        const int c = layout.columns( a );
                        const double w = layout.values( a );
                        int z = a - 1;
                        for ( ; z >= from && sign * layout.columns( z ) > sign * c; --z )
                        {
                            layout.columns( z + 1 ) = layout.columns( z );
                            layout.values( z + 1 ) = layout.values( z );
                        }
                        layout.columns( z + 1 ) = c;
                        layout.values( z + 1 ) = w;
                    }
                };
                sort( k0 + 1, layout.lower_end( i ), 1 );
                sort( layout.lower_end( i ), layout.upper_end( i ), -1 );
            } );
    }

    const SsorRows<MemorySpace>& rows() const { return _rows; }

  private:
    static constexpr bool host_accessible =
        Kokkos::SpaceAccessibility<Kokkos::HostSpace, typename MemorySpace::memory_space>::accessible;

    void reserve( const int n, const int nnz )
    {
        if ( static_cast<int>( _r.extent( 0 ) ) < n )
        {
            const int capacity = n + n / 8;
            auto alloc = [capacity]( const char* label ) {
                return vector( Kokkos::view_alloc( Kokkos::WithoutInitializing, std::string( label ) ), capacity );
            };
            _r = alloc( "kmps::ppe::ssor::r" );
            _rhat = alloc( "kmps::ppe::ssor::rhat" );
            _p = alloc( "kmps::ppe::ssor::p" );
            _t = alloc( "kmps::ppe::ssor::t" );
            _u = alloc( "kmps::ppe::ssor::u" );
            _q = alloc( "kmps::ppe::ssor::At" );
            _rows.lower_end = Kokkos::View<int*, MemorySpace>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::ssor::lower_end" ), capacity );
            _rows.upper_end = Kokkos::View<int*, MemorySpace>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::ssor::upper_end" ), capacity );
            _rows.d = alloc( "kmps::ppe::ssor::diagonal" );
            _rows.inv_d = alloc( "kmps::ppe::ssor::inverse_diagonal" );
        }
        if ( static_cast<int>( _rows.columns.extent( 0 ) ) < nnz )
        {
            const int capacity = nnz + nnz / 8;
            _rows.columns = Kokkos::View<int*, MemorySpace>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::ssor::columns" ), capacity );
            _rows.values = Kokkos::View<double*, MemorySpace>(
                Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::ppe::ssor::values" ), capacity );
        }
    }

    double _tolerance;
    int _max_iterations;
    double _omega;
    int _blocks;
    CGKernels _kernels;
    bool _profile = false;
    vector _r, _rhat, _p, _t, _u, _q;
    SsorRows<MemorySpace> _rows;
    Kokkos::View<double*, MemorySpace> _partials, _result;
    typename Kokkos::View<double*, MemorySpace>::HostMirror _partials_host;
};

} // namespace kmps
