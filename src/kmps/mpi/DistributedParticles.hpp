#pragma once
// The particles of one rank in a Cabana AoSoA: the owned particles first, then the ghosts (copies of other ranks'
// particles within the halo width of this rank's block). One exchange follows CabanaMD's step loop:
//   migrate()     owned particles to the rank whose block holds them (Cabana::Distributor), ghosts dropped;
//   sortByCell()  re-bin the owned particles by type (fluid, wall, dummy), then by cell of the block (locality,
//                 and each stage's rows one range, as the single-node solver keeps them);
//   updateHalo()  the ghost lists rebuilt from the owned positions (Cabana::Halo) and every field gathered;
//   gather()      the fields gathered again through the same halo (owner -> ghost), positions included.
#include <kmps/KokkosCompat.hpp>
#include <kmps/Particles.hpp>
#include <kmps/mpi/Decomposition.hpp>

#include <Cabana_Core.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

namespace kmps::mpi
{

// The fields of a particle, in AoSoA member order.
enum Field : std::size_t
{
    Position = 0,    // double[3] [m]
    Velocity = 1,    // double[3] [m/s]
    Pressure = 2,    // double [Pa]
    Density = 3,     // double: n^k (the number density at the pressure radius)
    DensityPrev = 4, // double: n^{k-1} (Eq. 7)
    Type = 5,        // int: ParticleType
    Id = 6,          // std::int64_t: stable identity
};

using ParticleMembers = Cabana::MemberTypes<double[3], double[3], double, double, double, int, std::int64_t>;

template <class ExecutionSpace, class MemorySpace>
class DistributedParticles
{
  public:
    using execution_space = ExecutionSpace;
    using memory_space = MemorySpace;
    using aosoa_type = Cabana::AoSoA<ParticleMembers, MemorySpace>;
    using halo_type = Cabana::Halo<MemorySpace>;

    explicit DistributedParticles( const BlockDecomposition& decomposition )
        : _decomposition( decomposition )
        , _aosoa( "kmps::mpi::particles" )
    {
    }

    const BlockDecomposition& decomposition() const { return _decomposition; }
    // New block faces (BlockDecomposition::rebalance); the particles go to their new owners at the next migrate().
    bool rebalance( const std::array<std::vector<double>, 3>& weight ) { return _decomposition.rebalance( weight ); }
    aosoa_type& aosoa() { return _aosoa; }
    const aosoa_type& aosoa() const { return _aosoa; }
    int owned() const { return _owned; }
    int ghosts() const { return _ghosts; }
    int size() const { return _owned + _ghosts; }
    // The halo of the last updateHalo() (null before the first).
    const std::shared_ptr<halo_type>& halo() const { return _halo; }
    // How the last migration was planned: over the 3^d neighbor blocks (true) or by discovering the topology
    // (a particle went beyond them).
    bool lastMigrationToNeighbors() const { return _to_neighbors; }

    // Takes `h` as this rank's owned particles (any of them may belong elsewhere: migrate() sends them).
    void setOwned( const HostParticles& h )
    {
        const int n = h.size();
        Cabana::AoSoA<ParticleMembers, Kokkos::HostSpace> host( "kmps::mpi::particles_host", n );
        auto x = Cabana::slice<Position>( host );
        auto u = Cabana::slice<Velocity>( host );
        auto p = Cabana::slice<Pressure>( host );
        auto nk = Cabana::slice<Density>( host );
        auto np = Cabana::slice<DensityPrev>( host );
        auto type = Cabana::slice<Type>( host );
        auto id = Cabana::slice<Id>( host );
        for ( int i = 0; i < n; ++i )
        {
            for ( int k = 0; k < 3; ++k )
            {
                x( i, k ) = h.x[3 * i + k];
                u( i, k ) = h.u.empty() ? 0.0 : h.u[3 * i + k];
            }
            p( i ) = h.p.empty() ? 0.0 : h.p[i];
            nk( i ) = h.density.empty() ? 0.0 : h.density[i];
            np( i ) = nk( i );
            type( i ) = h.type[i];
            id( i ) = h.id[i];
        }
        _aosoa.resize( n );
        Cabana::deep_copy( _aosoa, host );
        _owned = n;
        _ghosts = 0;
    }

    // Of a particle set every rank holds alike, keeps the particles this rank owns.
    void setOwnedFromAll( const HostParticles& all )
    {
        const auto map = _decomposition.map();
        std::vector<int> mine;
        for ( int i = 0; i < all.size(); ++i )
            if ( map.rankOf( all.x[3 * i], all.x[3 * i + 1], all.x[3 * i + 2] ) == _decomposition.rank() )
                mine.push_back( i );
        HostParticles h;
        h.dim = all.dim;
        for ( const int i : mine )
            h.append( all, i );
        setOwned( h );
    }

    // Owned particles to the ranks whose blocks hold them; ghosts are dropped (updateHalo() rebuilds them).
    // Collective.
    void migrate()
    {
        ScopedRegion region( "kmps::mpi::migrate" );
        _aosoa.resize( _owned );
        _ghosts = 0;
        const int n = _owned;
        Kokkos::View<int*, MemorySpace> destination(
            Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::mpi::migrate::destination" ), n );
        const auto x = Cabana::slice<Position>( _aosoa );
        const auto map = _decomposition.map();
        const auto& neighbors = _decomposition.neighbors();
        Kokkos::View<int*, Kokkos::HostSpace> host_neighbors( "kmps::mpi::neighbors", neighbors.size() );
        for ( std::size_t k = 0; k < neighbors.size(); ++k )
            host_neighbors( k ) = neighbors[k];
        const auto neighbor_ranks = Kokkos::create_mirror_view_and_copy( MemorySpace(), host_neighbors );
        const int count = static_cast<int>( neighbors.size() );
        int beyond = 0;
        Kokkos::parallel_reduce(
            "kmps::mpi::migrate::owner", Kokkos::RangePolicy<ExecutionSpace>( 0, n ),
            KOKKOS_LAMBDA( const int i, int& far ) {
                const int r = map.rankOf( x( i, 0 ), x( i, 1 ), x( i, 2 ) );
                destination( i ) = r;
                bool neighbor = false;
                for ( int k = 0; k < count; ++k )
                    neighbor = neighbor || neighbor_ranks( k ) == r;
                far += neighbor ? 0 : 1;
            },
            Kokkos::Sum<int>( beyond ) );
        // Every rank must plan the same way: the neighbor topology only when no particle of any rank leaves it.
        int beyond_anywhere = 0;
        MPI_Allreduce( &beyond, &beyond_anywhere, 1, MPI_INT, MPI_SUM, _decomposition.comm() );
        _to_neighbors = beyond_anywhere == 0;
        if ( _to_neighbors )
        {
            Cabana::Distributor<MemorySpace> distributor( _decomposition.comm(), destination, neighbors );
            Cabana::migrate( ExecutionSpace(), distributor, _aosoa );
        }
        else
        {
            Cabana::Distributor<MemorySpace> distributor( _decomposition.comm(), destination );
            Cabana::migrate( ExecutionSpace(), distributor, _aosoa );
        }
        _owned = static_cast<int>( _aosoa.size() );
        _halo.reset();
    }

    // The owned particles binned by type (fluid, then wall, then dummy) and within a type by cell of this rank's
    // block (cells of a quarter of the halo width; particles outside the block go to its border cells). Ghosts are
    // dropped, as after migrate(). Afterwards ownedOfType(t) counts the owned particles of types up to t.
    void sortByCell()
    {
        ScopedRegion region( "kmps::mpi::sort" );
        _aosoa.resize( _owned );
        _ghosts = 0;
        _halo.reset();
        if ( _owned == 0 )
        {
            countTypes();
            return;
        }
        const Box block = _decomposition.block( _decomposition.rank() );
        const int dim = _decomposition.dim();
        const double side = 0.25 * _decomposition.haloWidth();
        int cells[3] = { 1, 1, 1 };
        double lo[3] = { 0.0, 0.0, 0.0 };
        for ( int d = 0; d < dim; ++d )
        {
            lo[d] = block.lo[d];
            cells[d] = std::max( 1, static_cast<int>( std::ceil( ( block.hi[d] - block.lo[d] ) / side ) ) );
        }
        const int nx = cells[0], ny = cells[1], nz = cells[2];
        const double lx = lo[0], ly = lo[1], lz = lo[2];
        const auto x = Cabana::slice<Position>( _aosoa );
        const auto type = Cabana::slice<Type>( _aosoa );
        const int ncells = nx * ny * nz;
        Kokkos::View<int*, MemorySpace> key( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::mpi::sort::cell" ),
                                             _owned );
        Kokkos::parallel_for(
            "kmps::mpi::sort::cell", Kokkos::RangePolicy<ExecutionSpace>( 0, _owned ), KOKKOS_LAMBDA( const int i ) {
                auto index = []( const double s, const int n ) {
                    return !( s >= 0.0 ) ? 0 : ( s >= n ? n - 1 : static_cast<int>( s ) );
                };
                const int cx = index( ( x( i, 0 ) - lx ) / side, nx );
                const int cy = index( ( x( i, 1 ) - ly ) / side, ny );
                const int cz = index( ( x( i, 2 ) - lz ) / side, nz );
                key( i ) = type( i ) * ncells + cx + nx * ( cy + ny * cz );
            } );
        const auto bins = Cabana::binByKey( key, 3 * ncells );
        Cabana::permute( bins, _aosoa );
        countTypes();
    }

    // Owned particles of type t or lower (Fluid, Wall, Dummy), after sortByCell(): they are the first ones.
    int ownedOfType( const int t ) const { return _of_type[t]; }

    // The ghost lists from the owned positions: each owned particle goes as a ghost to every neighbor rank whose
    // owned region (its block, open to infinity at the domain's boundary) grown by the halo width holds it; then
    // every field is gathered. Collective.
    void updateHalo()
    {
        ScopedRegion region( "kmps::mpi::halo" );
        _aosoa.resize( _owned );
        _ghosts = 0;
        const int me = _decomposition.rank();
        const double h = _decomposition.haloWidth();
        std::vector<int> others;
        for ( const int r : _decomposition.neighbors() )
            if ( r != me )
                others.push_back( r );
        const int count = static_cast<int>( others.size() );
        Kokkos::View<double* [6], Kokkos::HostSpace> host_boxes( "kmps::mpi::halo::boxes", count );
        Kokkos::View<int*, Kokkos::HostSpace> host_ranks( "kmps::mpi::halo::neighbor_ranks", count );
        for ( int k = 0; k < count; ++k )
        {
            const Box b = _decomposition.ownedRegion( others[k] );
            for ( int d = 0; d < 3; ++d )
            {
                host_boxes( k, d ) = b.lo[d] - h;
                host_boxes( k, 3 + d ) = b.hi[d] + h;
            }
            host_ranks( k ) = others[k];
        }
        const auto boxes = Kokkos::create_mirror_view_and_copy( MemorySpace(), host_boxes );
        const auto ranks = Kokkos::create_mirror_view_and_copy( MemorySpace(), host_ranks );
        const auto x = Cabana::slice<Position>( _aosoa );
        const int n = _owned;
        auto inside = KOKKOS_LAMBDA( const int i, const int k )
        {
            bool in = true;
            for ( int d = 0; d < 3; ++d )
                in = in && x( i, d ) >= boxes( k, d ) && x( i, d ) < boxes( k, 3 + d );
            return in;
        };
        // Count, scan, fill: the export list in particle order, ranks ascending within a particle.
        Kokkos::View<int*, MemorySpace> offset( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::mpi::halo::offset" ),
                                                n + 1 );
        int exports = 0;
        Kokkos::parallel_scan(
            "kmps::mpi::halo::count", Kokkos::RangePolicy<ExecutionSpace>( 0, n + 1 ),
            KOKKOS_LAMBDA( const int i, int& sum, const bool final ) {
                int c = 0;
                if ( i < n )
                    for ( int k = 0; k < count; ++k )
                        c += inside( i, k ) ? 1 : 0;
                if ( final )
                    offset( i ) = sum;
                sum += c;
            },
            exports );
        Kokkos::View<int*, MemorySpace> export_ids( Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::mpi::halo::ids" ),
                                                    exports );
        Kokkos::View<int*, MemorySpace> export_ranks(
            Kokkos::view_alloc( Kokkos::WithoutInitializing, "kmps::mpi::halo::ranks" ), exports );
        Kokkos::parallel_for(
            "kmps::mpi::halo::fill", Kokkos::RangePolicy<ExecutionSpace>( 0, n ), KOKKOS_LAMBDA( const int i ) {
                int e = offset( i );
                for ( int k = 0; k < count; ++k )
                    if ( inside( i, k ) )
                    {
                        export_ids( e ) = i;
                        export_ranks( e ) = ranks( k );
                        ++e;
                    }
            } );
        _halo = std::make_shared<halo_type>( _decomposition.comm(), static_cast<std::size_t>( n ), export_ids,
                                             export_ranks, _decomposition.neighbors() );
        _ghosts = static_cast<int>( _halo->numGhost() );
        _aosoa.resize( _owned + _ghosts );
        gather();
    }

    // Every field, owner -> ghost, through the current halo. Collective.
    void gather()
    {
        ScopedRegion region( "kmps::mpi::gather" );
        if ( !_halo )
            throw std::logic_error( "kmps::mpi::DistributedParticles::gather before updateHalo" );
        Cabana::gather( *_halo, _aosoa );
    }

    // The owned particles and the ghosts on the host (owned first).
    HostParticles toHost( const bool with_ghosts = false ) const
    {
        auto host = Cabana::create_mirror_view_and_copy( Kokkos::HostSpace(), _aosoa );
        const auto x = Cabana::slice<Position>( host );
        const auto u = Cabana::slice<Velocity>( host );
        const auto p = Cabana::slice<Pressure>( host );
        const auto nk = Cabana::slice<Density>( host );
        const auto type = Cabana::slice<Type>( host );
        const auto id = Cabana::slice<Id>( host );
        HostParticles h;
        h.dim = _decomposition.dim();
        const int n = with_ghosts ? size() : _owned;
        for ( int i = 0; i < n; ++i )
        {
            for ( int k = 0; k < 3; ++k )
            {
                h.x.push_back( x( i, k ) );
                h.u.push_back( u( i, k ) );
            }
            h.p.push_back( p( i ) );
            h.density.push_back( nk( i ) );
            h.type.push_back( type( i ) );
            h.id.push_back( id( i ) );
        }
        return h;
    }

  private:
    void countTypes()
    {
        const auto type = Cabana::slice<Type>( _aosoa );
        int fluid = 0, wall = 0;
        Kokkos::parallel_reduce(
            "kmps::mpi::sort::types", Kokkos::RangePolicy<ExecutionSpace>( 0, _owned ),
            KOKKOS_LAMBDA( const int i, int& f, int& w ) {
                f += type( i ) == Fluid;
                w += type( i ) == Wall;
            },
            fluid, wall );
        _of_type[0] = fluid;
        _of_type[1] = fluid + wall;
        _of_type[2] = _owned;
    }

    BlockDecomposition _decomposition;
    int _of_type[3] = { 0, 0, 0 };
    aosoa_type _aosoa;
    int _owned = 0, _ghosts = 0;
    bool _to_neighbors = true;
    std::shared_ptr<halo_type> _halo;
};

} // namespace kmps::mpi
