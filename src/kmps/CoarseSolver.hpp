#pragma once
// The coarse problem of the deflated CG (DeflatedCG.hpp): a small sparse symmetric positive definite matrix
// E = Z^T A Z, one row per aggregate, factored once per solve by Eigen's sparse LDL^T (fill-reducing ordering)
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

    // Factors the k x k matrix of the triplets (duplicates are summed). False when it is not positive definite.
    bool factor( int k, const std::vector<int>& rows, const std::vector<int>& columns,
                 const std::vector<double>& values );
    // e = E^-1 c (k values each).
    void solve( const double* c, double* e ) const;

  private:
    struct Impl;
    std::unique_ptr<Impl> _impl;
};

} // namespace kmps
