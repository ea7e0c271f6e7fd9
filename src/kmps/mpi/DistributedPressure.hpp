#pragma once
// The pressure Poisson equation across ranks. Each rank holds the rows of its owned pressure unknowns (the rows of
// PressurePoisson.hpp, the same weights and the same free-surface rule), numbered globally as the rank's offset
// (an exclusive scan of the row counts) plus the local row. A row's columns are local: [0, rows) the owned
// unknowns, [rows, rows + ghost_columns) the unknowns among the ghosts, whose values a column halo brings from
// their owners (through the particle halo of DistributedParticles) before each product.
#include <kmps/io/Case.hpp>
#include <kmps/KokkosCompat.hpp>
#include <kmps/Lattice.hpp>
#include <kmps/NeighborList.hpp>
#include <kmps/Particles.hpp>
#include <kmps/PressurePoisson.hpp>
#include <kmps/WeightedRow.hpp>
#include <kmps/mpi/DistributedParticles.hpp>

#include <Cabana_Core.hpp>
#include <KokkosSparse_CrsMatrix.hpp>
#include <KokkosSparse_spmv.hpp>

#include <cstdint>
#include <memory>

namespace kmps::mpi
{

// Brings the ghost columns of a vector [owned rows | ghost columns] from their owners: the owned rows are put in
// particle order into a buffer of one value per local particle, gathered through the particle halo, and the
// ghosts' values taken out into the ghost columns.
template <class ExecutionSpace, class MemorySpace, class T>
class ColumnHalo
{
  public:
    using view = Kokkos::View<T*, MemorySpace>;
    using buffer_type = Cabana::AoSoA<Cabana::MemberTypes<T>, MemorySpace>;
    using halo_type = Cabana::Halo<MemorySpace>;

    ColumnHalo() = default;
    ColumnHalo( const std::shared_ptr<halo_type>& halo, const Kokkos::View<int*, MemorySpace>& particle_of_row,
                const Kokkos::View<int*, MemorySpace>& particle_of_ghost_column, const int rows,
                const int ghost_columns )
        : _halo( halo )
        , _particle_of_row( particle_of_row )
        , _particle_of_ghost_column( particle_of_ghost_column )
        , _rows( rows )
        , _ghost_columns( ghost_columns )
        , _buffer( "kmps::mpi::column_halo::buffer", halo->numLocal() + halo->numGhost() )
    {
        auto slice = Cabana::slice<0>( _buffer );
        _gather = std::make_shared<gather_type>( *halo, slice );
    }

    // v has rows + ghost_columns entries; the first rows are read, the others written. Collective.
    void update( const view& v ) const
    {
        ScopedRegion region( "kmps::mpi::column_halo" );
        auto slice = Cabana::slice<0>( _buffer );
        const auto particle_of_row = _particle_of_row;
        const auto particle_of_ghost = _particle_of_ghost_column;
        const int rows = _rows;
        Kokkos::parallel_for(
            "kmps::mpi::column_halo::pack", Kokkos::RangePolicy<ExecutionSpace>( 0, rows ),
            KOKKOS_LAMBDA( const int r ) { slice( particle_of_row( r ) ) = v( r ); } );
        _gather->apply( ExecutionSpace() );
        Kokkos::parallel_for(
            "kmps::mpi::column_halo::unpack", Kokkos::RangePolicy<ExecutionSpace>( 0, _ghost_columns ),
            KOKKOS_LAMBDA( const int c ) { v( rows + c ) = slice( particle_of_ghost( c ) ); } );
    }

  private:
    using slice_type = decltype( Cabana::slice<0>( std::declval<buffer_type&>() ) );
    using gather_type = Cabana::Gather<halo_type, slice_type>;
    std::shared_ptr<halo_type> _halo;
    Kokkos::View<int*, MemorySpace> _particle_of_row, _particle_of_ghost_column;
    int _rows = 0, _ghost_columns = 0;
    buffer_type _buffer;
    std::shared_ptr<gather_type> _gather;
};

template <class ExecutionSpace, class MemorySpace>
struct DistributedPressureSystem
{
    using device = Kokkos::Device<ExecutionSpace, typename MemorySpace::memory_space>;
    using matrix = KokkosSparse::CrsMatrix<double, int, device, void, int>;
    using vector = Kokkos::View<double*, MemorySpace>;

    matrix A;                                              // rows x (rows + ghost_columns), local columns
    Kokkos::View<int*, MemorySpace> column_of;             // local particle -> local column, -1 where p = 0
    Kokkos::View<int*, MemorySpace> particle_of_row;       // row -> owned particle
    Kokkos::View<int*, MemorySpace> particle_of_ghost;     // ghost column -> local particle (a ghost)
    Kokkos::View<std::int64_t*, MemorySpace> global_column; // local column -> global row id
    Kokkos::View<int*, MemorySpace> isolated;              // per row: 1 where isolatedRow (p = 0: zero source)
    ColumnHalo<ExecutionSpace, MemorySpace, double> halo;
    int rows = 0, ghost_columns = 0;
    std::int64_t offset = 0, global_rows = 0; // this rank's first global row; the rows of all ranks
    MPI_Comm comm = MPI_COMM_NULL;

    int columns() const { return rows + ghost_columns; }
    // A vector over the local columns (owned rows, then ghost columns), zeroed.
    vector columnVector( const std::string& label ) const { return vector( label, columns() ); }
};

// y = A x across ranks: the ghost columns of x brought from their owners, then Kokkos Kernels' spmv on the owned
// rows. x has the system's columns() entries, y its rows. Collective.
template <class ExecutionSpace, class MemorySpace>
void multiply( const DistributedPressureSystem<ExecutionSpace, MemorySpace>& system,
               const Kokkos::View<double*, MemorySpace>& x, const Kokkos::View<double*, MemorySpace>& y )
{
    ScopedRegion region( "kmps::mpi::ppe::spmv" );
    system.halo.update( x );
    KokkosSparse::spmv( "N", 1.0, system.A, x, 0.0, y );
}

// Assembles the rows of this rank's pressure unknowns (PressurePoisson.hpp's rows: the diagonal first, then the
// unknown neighbors within re in list order), with n* from `n_star`: an unknown is a fluid or wall
// particle with n* >= beta_s n0, owned or ghost alike (a ghost carries its owner's n*, so both ranks agree).
// `x` holds the positions of the local particles (owned, then ghosts) and `list` their neighbors, with rows for
// the owned particles (NeighborSearch::build(space, x, owned + ghosts, owned, list)); the particles' halo must be
// current. Collective (the offsets and the global ids of the ghost columns).
// `type` and `n_star`: the types and n* of the local particles (owned, then ghosts), Views or slices.
template <class ExecutionSpace, class MemorySpace, class Types, class NStar>
DistributedPressureSystem<ExecutionSpace, MemorySpace>
assemblePressureMatrix( const Operator& op, const PressureParameters& par, const double dt,
                        const DistributedParticles<ExecutionSpace, MemorySpace>& particles,
                        const Kokkos::View<double* [3], MemorySpace>& x, const NeighborList<MemorySpace>& list,
                        const Types& type, const NStar& n_star )
{
    ScopedRegion region( "kmps::mpi::ppe::assemble" );
    using system_type = DistributedPressureSystem<ExecutionSpace, MemorySpace>;
    system_type s;
    s.comm = particles.decomposition().comm();
    const int owned = particles.owned(), local = particles.size();
    const double threshold = par.surface_threshold * op.n0;

    // Owned unknowns -> rows, ghost unknowns -> ghost columns.
    s.column_of = Kokkos::View<int*, MemorySpace>( "kmps::mpi::ppe::column_of", local );
    const auto column_of = s.column_of;
    auto unknown = KOKKOS_LAMBDA( const int i ) { return type( i ) != Dummy && n_star( i ) >= threshold; };
    int rows = 0, ghost_columns = 0;
    Kokkos::parallel_scan(
        "kmps::mpi::ppe::rows", Kokkos::RangePolicy<ExecutionSpace>( 0, owned ),
        KOKKOS_LAMBDA( const int i, int& sum, const bool final ) {
            const bool u = unknown( i );
            if ( final )
                column_of( i ) = u ? sum : -1;
            sum += u ? 1 : 0;
        },
        rows );
    Kokkos::parallel_scan(
        "kmps::mpi::ppe::ghost_columns", Kokkos::RangePolicy<ExecutionSpace>( owned, local ),
        KOKKOS_LAMBDA( const int i, int& sum, const bool final ) {
            const bool u = unknown( i );
            if ( final )
                column_of( i ) = u ? rows + sum : -1;
            sum += u ? 1 : 0;
        },
        ghost_columns );
    s.rows = rows;
    s.ghost_columns = ghost_columns;
    s.particle_of_row = Kokkos::View<int*, MemorySpace>( "kmps::mpi::ppe::particle_of_row", rows );
    s.particle_of_ghost = Kokkos::View<int*, MemorySpace>( "kmps::mpi::ppe::particle_of_ghost", ghost_columns );
    const auto particle_of_row = s.particle_of_row;
    const auto particle_of_ghost = s.particle_of_ghost;
    Kokkos::parallel_for(
        "kmps::mpi::ppe::inverse_map", Kokkos::RangePolicy<ExecutionSpace>( 0, local ), KOKKOS_LAMBDA( const int i ) {
            const int c = column_of( i );
            if ( c >= 0 && i < owned )
                particle_of_row( c ) = i;
            else if ( c >= 0 )
                particle_of_ghost( c - rows ) = i;
        } );

    // Global numbering: this rank's offset, then the ghost columns' global ids from their owners.
    std::int64_t my_rows = rows, offset = 0, total = 0;
    MPI_Exscan( &my_rows, &offset, 1, MPI_INT64_T, MPI_SUM, s.comm );
    MPI_Allreduce( &my_rows, &total, 1, MPI_INT64_T, MPI_SUM, s.comm );
    if ( particles.decomposition().rank() == 0 )
        offset = 0; // MPI_Exscan leaves rank 0's result undefined
    s.offset = offset;
    s.global_rows = total;
    if ( !particles.halo() )
        throw std::logic_error( "kmps::mpi::assemblePressureMatrix: the particles have no halo (updateHalo)" );
    s.halo = ColumnHalo<ExecutionSpace, MemorySpace, double>( particles.halo(), particle_of_row, particle_of_ghost,
                                                              rows, ghost_columns );
    s.global_column = Kokkos::View<std::int64_t*, MemorySpace>( "kmps::mpi::ppe::global_column", rows + ghost_columns );
    const auto global_column = s.global_column;
    Kokkos::parallel_for(
        "kmps::mpi::ppe::global_rows", Kokkos::RangePolicy<ExecutionSpace>( 0, rows ),
        KOKKOS_LAMBDA( const int r ) { global_column( r ) = offset + r; } );
    ColumnHalo<ExecutionSpace, MemorySpace, std::int64_t>( particles.halo(), particle_of_row, particle_of_ghost, rows,
                                                           ghost_columns )
        .update( global_column );

    // Row lengths, offsets, then the rows: PressurePoisson.hpp's coefficients.
    const auto offsets = list.offsets;
    const auto neighbors = list.neighbors;
    const double re2 = op.re * op.re;
    Kokkos::View<int*, MemorySpace> row_map( "kmps::mpi::ppe::row_map", rows + 1 );
    int nnz = 0;
    Kokkos::parallel_scan(
        "kmps::mpi::ppe::count", Kokkos::RangePolicy<ExecutionSpace>( 0, rows + 1 ),
        KOKKOS_LAMBDA( const int r, int& sum, const bool final ) {
            int count = 0;
            if ( r < rows )
            {
                const int i = particle_of_row( r );
                count = 1;
                for ( int k = offsets( i ); k < offsets( i + 1 ); ++k )
                {
                    const int j = neighbors( k );
                    const double dx = x( j, 0 ) - x( i, 0 ), dy = x( j, 1 ) - x( i, 1 ), dz = x( j, 2 ) - x( i, 2 );
                    if ( column_of( j ) >= 0 && dx * dx + dy * dy + dz * dz < re2 )
                        ++count;
                }
            }
            if ( final )
                row_map( r ) = sum;
            sum += count;
        },
        nnz );
    Kokkos::View<int*, MemorySpace> entries( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::mpi::ppe::entries" ),
                                             nnz );
    Kokkos::View<double*, MemorySpace> values( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::mpi::ppe::values" ),
                                               nnz );
    const WeightKind kind = op.weight;
    const double re = op.re;
    const double coef = 2.0 * op.dim / ( op.n0 * op.lambda * par.density );
    const int dim = op.dim;
    const double diag_shift = par.compressibility / ( dt * dt );
    const bool shift_walls = par.compressibility_walls;
    s.isolated = Kokkos::View<int*, MemorySpace>( "kmps::mpi::ppe::isolated", rows );
    const auto isolated = s.isolated;
    Kokkos::parallel_for(
        "kmps::mpi::ppe::assemble", Kokkos::RangePolicy<ExecutionSpace>( 0, rows ), KOKKOS_LAMBDA( const int r ) {
            const int i = particle_of_row( r );
            const int diag_slot = row_map( r );
            int e = diag_slot + 1;
            double diag = 0.0;
            forEachWeightedNeighbor( kind, re, dim, offsets, neighbors, x, i,
                                     [&]( const int j, const double*, const double r2, const double w_ij ) {
                                         if ( r2 >= re2 )
                                             return;
                                         pressureRowTerm( type( j ), column_of( j ), coef, w_ij, diag,
                                                          [&]( const int column, const double v ) {
                                                              entries( e ) = column;
                                                              values( e ) = v;
                                                              ++e;
                                                          } );
                                     } );
            double diagonal = rowDiagonal( diag, diag_shift, shift_walls, type( i ) ), unused = 0.0;
            isolated( r ) = isolatedRow( diag, coef, op.n0, diagonal, unused );
            entries( diag_slot ) = r;
            values( diag_slot ) = diagonal;
        } );
    s.A = typename system_type::matrix( "kmps::mpi::ppe::matrix", rows, rows + ghost_columns, nnz, values, row_map,
                                        entries );
    return s;
}

// The same with the particles' Type and Density fields as the types and n*.
template <class ExecutionSpace, class MemorySpace>
DistributedPressureSystem<ExecutionSpace, MemorySpace>
assemblePressureMatrix( const Operator& op, const PressureParameters& par, const double dt,
                        const DistributedParticles<ExecutionSpace, MemorySpace>& particles,
                        const Kokkos::View<double* [3], MemorySpace>& x, const NeighborList<MemorySpace>& list )
{
    return assemblePressureMatrix<ExecutionSpace, MemorySpace>( op, par, dt, particles, x, list,
                                                                Cabana::slice<Type>( particles.aosoa() ),
                                                                Cabana::slice<Density>( particles.aosoa() ) );
}

} // namespace kmps::mpi
