#pragma once
// The coarse problem of the deflated CG (DeflatedCG.hpp): a small sparse symmetric positive definite matrix
// E = Z^T A Z, one row per aggregate, factored once per solve by Eigen's sparse LDL^T in the given order
// and solved once per iteration. Host code, compiled apart from the Kokkos kernels.
#include <memory>
#include <vector>

namespace kmps
{

// E = L D L^T, for solves by parts: L unit lower triangular, its strictly lower part by columns (column j: rows
// rows[start[j]] ... in increasing order, with values), and D.
struct CoarseFactor
{
    int k = 0;
    const int* start = nullptr;
    const int* rows = nullptr;
    const double* values = nullptr;
    const double* diag = nullptr;
};

// e = E^-1 c by parts (DeflatedCG's nested dissection numbers E so): rows [0, split[0]) and [split[0], split[1])
// are not coupled, and the slab [split[1], k) comes last, so that L has no entry between the two parts and each
// of their triangular solves can run on a thread of its own. In place (x holds c, then e); `slab0` and `slab1`
// collect what the two parts subtract from the slab's rows (k - split[1] values each). The same arithmetic
// whichever thread runs which part, so the same bits on any thread count.
// 1. Forward, part `part` (0 or 1): x_i -= L_ij x_j within the part; the slab's share into slab0/slab1.
inline void coarseForwardPart( const CoarseFactor& f, const int split[2], const int part, double* x, double* to_slab )
{
    const int first = part == 0 ? 0 : split[0], last = part == 0 ? split[0] : split[1];
    for ( int s = 0; s < f.k - split[1]; ++s )
        to_slab[s] = 0.0;
    for ( int j = first; j < last; ++j )
    {
        const double xj = x[j];
        for ( int p = f.start[j]; p < f.start[j + 1]; ++p )
        {
            const int i = f.rows[p];
            if ( i < last )
                x[i] -= f.values[p] * xj;
            else
                to_slab[i - split[1]] += f.values[p] * xj;
        }
    }
}
// 2. The slab, after both parts: forward, x /= D on the slab, backward on the slab.
inline void coarseSlab( const CoarseFactor& f, const int split[2], double* x, const double* slab0, const double* slab1 )
{
    for ( int i = split[1]; i < f.k; ++i )
        x[i] = ( x[i] - slab0[i - split[1]] ) - slab1[i - split[1]];
    for ( int j = split[1]; j < f.k; ++j )
        for ( int p = f.start[j]; p < f.start[j + 1]; ++p )
            x[f.rows[p]] -= f.values[p] * x[j];
    for ( int i = split[1]; i < f.k; ++i )
        x[i] /= f.diag[i];
    for ( int j = f.k - 1; j >= split[1]; --j )
    {
        double xj = x[j];
        for ( int p = f.start[j]; p < f.start[j + 1]; ++p )
            xj -= f.values[p] * x[f.rows[p]];
        x[j] = xj;
    }
}
// 3. Backward, part `part`, after the slab: x /= D, then x_j -= L_ij x_i over the rows below j.
inline void coarseBackwardPart( const CoarseFactor& f, const int split[2], const int part, double* x )
{
    const int first = part == 0 ? 0 : split[0], last = part == 0 ? split[0] : split[1];
    for ( int i = first; i < last; ++i )
        x[i] /= f.diag[i];
    for ( int j = last - 1; j >= first; --j )
    {
        double xj = x[j];
        for ( int p = f.start[j]; p < f.start[j + 1]; ++p )
            xj -= f.values[p] * x[f.rows[p]];
        x[j] = xj;
    }
}

class CoarseSolver
{
  public:
    CoarseSolver();
    ~CoarseSolver();
    CoarseSolver( CoarseSolver&& ) noexcept;
    CoarseSolver& operator=( CoarseSolver&& ) noexcept;

    // Factors the k x k matrix given in CRS (row a: columns[start[a]] ... columns[start[a + 1] - 1], in order),
    // of symmetric pattern, in the order of its rows (the caller's is fill-reducing: DeflatedCG's nested
    // dissection); its lower triangle (column <= row) is read. False when it is not positive definite. The
    // symbolic factorization is kept while the pattern stays the same.
    bool factor( int k, const std::vector<int>& start, const std::vector<int>& columns,
                 const std::vector<double>& values );
    // e = E^-1 c (k values each), by Eigen.
    void solve( const double* c, double* e ) const;
    // The last factorization, for coarseForwardPart, coarseSlab and coarseBackwardPart.
    CoarseFactor factorization() const;
    // How many of the factorizations so far kept the previous one's ordering and symbolic factorization.
    int patternsKept() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> _impl;
};

} // namespace kmps
