#include <kmps/Geometry.hpp>
#include <kmps/mpi/Decomposition.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace kmps::mpi
{

double haloWidth( const Case& c )
{
    return ( std::max( c.velocity_radius, c.pressure_radius ) + c.neighbor_skin ) * c.l0;
}

namespace
{

// Every way of writing `ranks` as a product of `dim` factors, x first.
void factorizations( const int ranks, const int dim, std::array<int, 3> prefix, const int axis,
                     std::vector<std::array<int, 3>>& out )
{
    if ( axis == dim - 1 )
    {
        prefix[axis] = ranks;
        out.push_back( prefix );
        return;
    }
    for ( int f = 1; f <= ranks; ++f )
        if ( ranks % f == 0 )
        {
            prefix[axis] = f;
            factorizations( ranks / f, dim, prefix, axis + 1, out );
        }
}

std::string joined( const int* v, const int dim )
{
    std::ostringstream s;
    for ( int d = 0; d < dim; ++d )
        s << ( d ? " x " : "" ) << v[d];
    return s.str();
}

} // namespace

BlockDecomposition::BlockDecomposition( MPI_Comm comm, const Box& domain, const int dim, const double halo_width )
    : _comm( comm )
    , _halo( halo_width )
    , _domain( domain )
{
    MPI_Comm_rank( comm, &_rank );
    MPI_Comm_size( comm, &_size );
    if ( dim < 2 || dim > 3 )
        throw DecompositionError( "kmps: a decomposition is for 2 or 3 dimensions, not " + std::to_string( dim ) );
    if ( !( halo_width > 0.0 ) )
        throw DecompositionError( "kmps: the halo width must be positive" );
    _map.dim = dim;
    for ( int d = 0; d < 3; ++d )
    {
        _map.lo[d] = domain.lo[d];
        if ( d < dim )
        {
            const double extent = domain.hi[d] - domain.lo[d];
            if ( !( extent > 0.0 ) )
                throw DecompositionError( "kmps: the domain box is empty along axis " + std::to_string( d ) );
            // Cells no narrower than the halo width (a box narrower than one has one cell).
            _map.cells[d] = std::max( 1, static_cast<int>( std::floor( extent / halo_width * ( 1.0 + 1.0e-12 ) ) ) );
            _map.cell[d] = extent / _map.cells[d];
        }
    }

    // The split with the least internal face area among those that give each rank a cell along every axis.
    std::vector<std::array<int, 3>> splits;
    factorizations( _size, dim, { 1, 1, 1 }, 0, splits );
    double best = std::numeric_limits<double>::infinity();
    for ( const auto& s : splits )
    {
        bool fits = true;
        double area = 0.0;
        for ( int d = 0; d < dim; ++d )
        {
            fits = fits && s[d] <= _map.cells[d];
            double face = 1.0;
            for ( int e = 0; e < dim; ++e )
                if ( e != d )
                    face *= domain.hi[e] - domain.lo[e];
            area += ( s[d] - 1 ) * face;
        }
        if ( fits && area < best )
        {
            best = area;
            for ( int d = 0; d < 3; ++d )
                _map.blocks[d] = s[d];
        }
    }
    if ( best == std::numeric_limits<double>::infinity() )
    {
        std::ostringstream m;
        m << "kmps: " << _size << " MPI ranks cannot be used here: the domain box spans "
          << joined( _map.cells, dim ) << " cells of the neighbour grid (cell >= the halo width " << halo_width
          << " m), and no split of " << _size
          << " ranks into blocks gives every rank at least one cell along each axis; run on fewer ranks";
        throw DecompositionError( m.str() );
    }

    for ( int d = 0; d < 3; ++d )
    {
        if ( _map.blocks[d] > BlockMap::max_blocks )
            throw DecompositionError( "kmps: " + std::to_string( _size ) + " MPI ranks would put " +
                                      std::to_string( _map.blocks[d] ) + " blocks along axis " + std::to_string( d ) +
                                      "; at most " + std::to_string( BlockMap::max_blocks ) + " are supported" );
        for ( int k = 0; k <= _map.blocks[d]; ++k )
            _map.first[d][k] = ( k * _map.cells[d] ) / _map.blocks[d];
    }

    const auto me = coordinates( _rank );
    for ( int dz = -1; dz <= 1; ++dz )
        for ( int dy = -1; dy <= 1; ++dy )
            for ( int dx = -1; dx <= 1; ++dx )
            {
                const int b[3] = { me[0] + dx, me[1] + dy, me[2] + dz };
                bool inside = true;
                for ( int d = 0; d < 3; ++d )
                    inside = inside && b[d] >= 0 && b[d] < _map.blocks[d];
                if ( inside )
                    _neighbors.push_back( _map.rankOfBlock( b[0], b[1], b[2] ) );
            }
    std::sort( _neighbors.begin(), _neighbors.end() );
    _neighbors.erase( std::unique( _neighbors.begin(), _neighbors.end() ), _neighbors.end() );
}

std::array<int, 3> BlockDecomposition::coordinates( const int rank ) const
{
    return { rank % _map.blocks[0], ( rank / _map.blocks[0] ) % _map.blocks[1],
             rank / ( _map.blocks[0] * _map.blocks[1] ) };
}

Box BlockDecomposition::block( const int rank ) const
{
    const auto b = coordinates( rank );
    Box box;
    for ( int d = 0; d < 3; ++d )
    {
        if ( d >= _map.dim )
        {
            box.lo[d] = _domain.lo[d];
            box.hi[d] = _domain.hi[d];
            continue;
        }
        box.lo[d] = b[d] == 0 ? _domain.lo[d] : _map.face( d, b[d] );
        box.hi[d] = b[d] == _map.blocks[d] - 1 ? _domain.hi[d] : _map.face( d, b[d] + 1 );
    }
    return box;
}

Box BlockDecomposition::ownedRegion( const int rank ) const
{
    const auto b = coordinates( rank );
    Box box = block( rank );
    constexpr double inf = std::numeric_limits<double>::infinity();
    for ( int d = 0; d < 3; ++d )
    {
        if ( d >= _map.dim || b[d] == 0 )
            box.lo[d] = -inf;
        if ( d >= _map.dim || b[d] == _map.blocks[d] - 1 )
            box.hi[d] = inf;
    }
    return box;
}

std::string BlockDecomposition::describe() const
{
    std::ostringstream s;
    s << _size << ( _size == 1 ? " rank" : " ranks" ) << " as " << joined( _map.blocks, _map.dim )
      << " blocks of a " << joined( _map.cells, _map.dim ) << " cell grid (halo width " << _halo << " m)";
    return s.str();
}

bool BlockDecomposition::rebalance( const std::array<std::vector<double>, 3>& weight )
{
    bool moved = false;
    for ( int d = 0; d < _map.dim; ++d )
    {
        const int n = _map.blocks[d], cells = _map.cells[d];
        if ( n == 1 || static_cast<int>( weight[d].size() ) != cells )
            continue;
        std::vector<double> cumulative( cells + 1, 0.0 );
        for ( int c = 0; c < cells; ++c )
            cumulative[c + 1] = cumulative[c] + weight[d][c];
        const double total = cumulative[cells];
        if ( !( total > 0.0 ) )
            continue;
        // Face k at the cell boundary where the weight below comes nearest to k/n of the total, within the room
        // that leaves a cell for every block.
        int first[BlockMap::max_blocks + 1];
        first[0] = 0;
        first[n] = cells;
        for ( int k = 1; k < n; ++k )
        {
            const double target = total * k / n;
            const int least = first[k - 1] + 1, most = cells - ( n - k );
            int best = least;
            for ( int c = least; c <= most; ++c )
                if ( std::fabs( cumulative[c] - target ) < std::fabs( cumulative[best] - target ) )
                    best = c;
            first[k] = best;
        }
        for ( int k = 0; k <= n; ++k )
        {
            moved = moved || first[k] != _map.first[d][k];
            _map.first[d][k] = first[k];
        }
    }
    return moved;
}

BlockDecomposition decomposeCase( MPI_Comm comm, const Case& c )
{
    return BlockDecomposition( comm, domainBox( c ), c.dim, haloWidth( c ) );
}

} // namespace kmps::mpi
