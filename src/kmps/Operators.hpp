#pragma once
// The MPS differential operators on particles: gradient (Eq. 5) and Laplacian (Eq. 6).
#include <kmps/Lattice.hpp>
#include <kmps/NeighborList.hpp>
#include <kmps/Particles.hpp>
#include <kmps/WeightedRow.hpp>

namespace kmps
{

// Eq. 5:  <grad phi>_i = d/n0 sum_{j != i} (phi_j - phi_hat_i) (r_j - r_i) w_ij / |r_j - r_i|^2,
// over the neighbors j that carry phi (type != Dummy). With `local_minimum`, phi_hat_i is the smallest phi among
// i and those neighbors (standard MPS for the pressure: every pair then pushes apart); without, phi_hat_i = phi_i.
template <class ExecutionSpace, class MemorySpace>
void gradient( const ExecutionSpace& space, const Operator& op, const Kokkos::View<double* [3], MemorySpace>& x,
               const Kokkos::View<int*, MemorySpace>& type, const NeighborList<MemorySpace>& list,
               const Kokkos::View<double*, MemorySpace>& phi, const bool local_minimum,
               const Kokkos::View<double* [3], MemorySpace>& grad, const int n )
{
    const auto offsets = list.offsets;
    const auto neighbors = list.neighbors;
    const WeightKind kind = op.weight;
    const double re = op.re;
    const double coef = op.dim / op.n0;
    Kokkos::parallel_for(
        "kmps::gradient::eq5", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ), KOKKOS_LAMBDA( const int i ) {
            double phi_hat = phi( i );
            if ( local_minimum )
                for ( int k = offsets( i ); k < offsets( i + 1 ); ++k )
                {
                    const int j = neighbors( k );
                    const double dx = x( j, 0 ) - x( i, 0 ), dy = x( j, 1 ) - x( i, 1 ), dz = x( j, 2 ) - x( i, 2 );
                    if ( type( j ) != Dummy && dx * dx + dy * dy + dz * dz < re * re && phi( j ) < phi_hat )
                        phi_hat = phi( j );
                }
            double g[3] = { 0.0, 0.0, 0.0 };
            forEachWeightedNeighbor( kind, re, offsets, neighbors, x, i,
                                     [&]( const int j, const double* d, const double r2, const double w ) {
                                         if ( type( j ) == Dummy || w == 0.0 )
                                             return;
                                         const double f = ( phi( j ) - phi_hat ) * w / r2;
                                         for ( int a = 0; a < 3; ++a )
                                             g[a] += f * d[a];
                                     } );
            for ( int a = 0; a < 3; ++a )
                grad( i, a ) = coef * g[a];
        } );
}

// Eq. 6:  <lap phi>_i = 2d/(n0 lambda) sum_{j != i} (phi_j - phi_i) w_ij, for each component of a vector field,
// over every neighbor (walls and dummies carry their own, zero, velocity: no slip).
template <class ExecutionSpace, class MemorySpace>
void laplacian( const ExecutionSpace& space, const Operator& op, const Kokkos::View<double* [3], MemorySpace>& x,
                const NeighborList<MemorySpace>& list, const Kokkos::View<double* [3], MemorySpace>& phi,
                const Kokkos::View<double* [3], MemorySpace>& lap, const int n )
{
    const auto offsets = list.offsets;
    const auto neighbors = list.neighbors;
    const WeightKind kind = op.weight;
    const double re = op.re;
    const double coef = 2.0 * op.dim / ( op.n0 * op.lambda );
    Kokkos::parallel_for(
        "kmps::laplacian::eq6", Kokkos::RangePolicy<ExecutionSpace>( space, 0, n ), KOKKOS_LAMBDA( const int i ) {
            double s[3] = { 0.0, 0.0, 0.0 };
            const double phi_i[3] = { phi( i, 0 ), phi( i, 1 ), phi( i, 2 ) };
            forEachWeightedNeighbor( kind, re, offsets, neighbors, x, i,
                                     [&]( const int j, const double*, const double, const double w ) {
                                         for ( int a = 0; a < 3; ++a )
                                             s[a] += ( phi( j, a ) - phi_i[a] ) * w;
                                     } );
            for ( int a = 0; a < 3; ++a )
                lap( i, a ) = coef * s[a];
        } );
}

} // namespace kmps
