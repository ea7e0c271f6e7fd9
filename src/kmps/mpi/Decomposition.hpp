#pragma once
// The domain box of a case (domainBox in Geometry.hpp) split into one block per MPI rank: a Cartesian grid of
// blocks whose faces lie on the cells of a grid of side `halo width` (the largest influence radius plus the
// neighbor skin). Every block is at least one such cell wide along each axis, so that a particle's neighbors within
// the halo width are owned by its own block or by one of the 3^d blocks around it: ghosts come from neighbors only.
// A rank count that cannot give every rank a cell along each axis is refused (DecompositionError).
#include <kmps/io/Case.hpp>

#include <Kokkos_Core.hpp>
#include <mpi.h>

#include <array>
#include <stdexcept>
#include <string>
#include <vector>

namespace kmps::mpi
{

class DecompositionError : public std::runtime_error
{
  public:
    using std::runtime_error::runtime_error;
};

// How far ghosts reach: the largest influence radius plus the neighbor skin [m].
double haloWidth( const Case& c );

// The owner of a position: per axis the block of its cell, positions outside the box going to the border blocks.
// Plain data, copied into kernels.
struct BlockMap
{
    static constexpr int max_blocks = 64; // per axis
    int dim = 2;
    double lo[3] = { 0.0, 0.0, 0.0 };
    double cell[3] = { 1.0, 1.0, 1.0 }; // cell side per axis (the box extent over the cell count: >= halo width)
    int cells[3] = { 1, 1, 1 };
    int blocks[3] = { 1, 1, 1 };
    // Block k along an axis holds cells [first[axis][k], first[axis][k + 1]), at least one; first[axis][blocks]
    // = cells. Evenly at the start (floor(k C / n)), moved by a rebalance.
    int first[3][max_blocks + 1] = {};

    // The block along `axis` that holds cell c.
    KOKKOS_INLINE_FUNCTION int blockOfCell( const int axis, const int c ) const
    {
        int k = 0;
        while ( k + 1 < blocks[axis] && first[axis][k + 1] <= c )
            ++k;
        return k;
    }
    KOKKOS_INLINE_FUNCTION int cellOf( const int axis, const double x ) const
    {
        const double s = ( x - lo[axis] ) / cell[axis];
        if ( !( s >= 0.0 ) ) // below the box, or NaN
            return 0;
        return s >= cells[axis] ? cells[axis] - 1 : static_cast<int>( s );
    }
    // Ranks are numbered x fastest: rank = bx + nx (by + ny bz).
    KOKKOS_INLINE_FUNCTION int rankOfBlock( const int bx, const int by, const int bz ) const
    {
        return bx + blocks[0] * ( by + blocks[1] * bz );
    }
    KOKKOS_INLINE_FUNCTION int rankOf( const double x, const double y, const double z ) const
    {
        const int bx = blockOfCell( 0, cellOf( 0, x ) );
        const int by = dim > 1 ? blockOfCell( 1, cellOf( 1, y ) ) : 0;
        const int bz = dim > 2 ? blockOfCell( 2, cellOf( 2, z ) ) : 0;
        return rankOfBlock( bx, by, bz );
    }
    // The lower face of block k along axis (k = blocks: the upper face of the last one).
    KOKKOS_INLINE_FUNCTION double face( const int axis, const int k ) const
    {
        return lo[axis] + cell[axis] * static_cast<double>( first[axis][k] );
    }
};

class BlockDecomposition
{
  public:
    // Splits `domain` over the ranks of `comm` (collective only in that every rank must call it alike). Of the
    // splits ranks = nx ny (nz) that give every rank at least one cell per axis, the one with the least internal
    // face area (the halo traffic); none: DecompositionError, naming the cell counts.
    BlockDecomposition( MPI_Comm comm, const Box& domain, int dim, double halo_width );

    MPI_Comm comm() const { return _comm; }
    int rank() const { return _rank; }
    int size() const { return _size; }
    int dim() const { return _map.dim; }
    double haloWidth() const { return _halo; }
    const Box& domain() const { return _domain; }
    const BlockMap& map() const { return _map; }
    std::array<int, 3> blocks() const { return { _map.blocks[0], _map.blocks[1], _map.blocks[2] }; }
    std::array<int, 3> cells() const { return { _map.cells[0], _map.cells[1], _map.cells[2] }; }
    std::array<int, 3> coordinates( int rank ) const;
    // The block of a rank; the outer faces are those of the domain box.
    Box block( int rank ) const;
    // What a rank owns: its block, with the faces on the domain box's boundary moved out to infinity (positions
    // outside the box belong to the border blocks).
    Box ownedRegion( int rank ) const;
    // This rank and the ranks of the blocks around it (3^d at most), ascending, without repeats.
    const std::vector<int>& neighbors() const { return _neighbors; }
    // One line: "4 ranks as 2 x 2 blocks of a 33 x 15 cell grid (cell 0.051 m)".
    std::string describe() const;

    // Moves the block faces so that the blocks of each axis share the weight evenly: `weight[axis][c]` is the
    // weight in the slab of cells c along that axis (the same on every rank), each block keeps at least one cell.
    // Returns whether a face moved. (The split stays a product of one split per axis.)
    bool rebalance( const std::array<std::vector<double>, 3>& weight );

  private:
    MPI_Comm _comm;
    int _rank = 0, _size = 1;
    double _halo = 0.0;
    Box _domain;
    BlockMap _map;
    std::vector<int> _neighbors;
};

// The decomposition of a case's domain box by its halo width (refusals name the case's radii).
BlockDecomposition decomposeCase( MPI_Comm comm, const Case& c );

} // namespace kmps::mpi
