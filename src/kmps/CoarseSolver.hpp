#pragma once
// The coarse problem of the deflated CG (DeflatedCG.hpp): a small sparse symmetric positive definite matrix
// E = Z^T A Z, one row per aggregate, factored once per solve by Eigen's sparse LDL^T in the given order
// and solved once per iteration. Host code, compiled apart from the Kokkos kernels.
#include <memory>
#include <vector>

namespace kmps
{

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
    // e = E^-1 c (k values each).
    void solve( const double* c, double* e ) const;
    // How many of the factorizations so far kept the previous one's ordering and symbolic factorization.
    int patternsKept() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> _impl;
};

} // namespace kmps
