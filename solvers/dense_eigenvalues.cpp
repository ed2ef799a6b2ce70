#include "solvers/dense_eigenvalues.h"

#include <fmt/format.h>

#include <cstddef>
#include <vector>

#include "core/error.h"

// Fortran LAPACK (LP64, gfortran calling convention: trailing hidden lengths of CHARACTER arguments).
extern "C" {
void dgeev_(const char* jobvl, const char* jobvr, const int* n, double* a, const int* lda, double* wr, double* wi,
            double* vl, const int* ldvl, double* vr, const int* ldvr, double* work, const int* lwork, int* info,
            std::size_t jobvl_len, std::size_t jobvr_len);
}

namespace mfdc {

Eigen::VectorXcd DenseEigenvalues(const Eigen::Ref<const Eigen::MatrixXd>& A) {
  if (A.rows() != A.cols()) throw InputError(fmt::format("eigenvalues of a {} x {} matrix: expected a square one", A.rows(), A.cols()));
  const int n = static_cast<int>(A.rows());
  if (n == 0) return Eigen::VectorXcd();
  Eigen::MatrixXd a = A;  // dgeev overwrites its input
  std::vector<double> wr(static_cast<size_t>(n)), wi(static_cast<size_t>(n)), work(1);
  double unused = 0;
  const int one = 1;
  int lwork = -1, info = 0;
  dgeev_("N", "N", &n, a.data(), &n, wr.data(), wi.data(), &unused, &one, &unused, &one, work.data(), &lwork, &info, 1, 1);
  lwork = static_cast<int>(work[0]);
  work.resize(static_cast<size_t>(lwork));
  dgeev_("N", "N", &n, a.data(), &n, wr.data(), wi.data(), &unused, &one, &unused, &one, work.data(), &lwork, &info, 1, 1);
  if (info != 0) {
    throw NumericalError(fmt::format("eigenvalues of a {} x {} matrix: LAPACK dgeev did not converge (info {})", n, n, info));
  }
  Eigen::VectorXcd lambda(n);
  for (int i = 0; i < n; ++i) lambda[i] = {wr[static_cast<size_t>(i)], wi[static_cast<size_t>(i)]};
  return lambda;
}

}  // namespace mfdc
