#pragma once
// The rightmost eigenvalues of a large sparse non-symmetric operator y = A x, by the Krylov-Schur
// method (Stewart, SIAM J. Matrix Anal. Appl. 23, 2001; Saad, "Numerical Methods for Large
// Eigenvalue Problems", 2nd ed., SIAM 2011): each round extends the factorization
//   A V_m = V_m H_m + h_{m+1,m} v_{m+1} e_m^T,  V_m^T V_m = I,
// by classical Gram-Schmidt with one reorthogonalization when a vector loses more than 30 % of
// its norm (Daniel, Gragg, Kaufman & Stewart 1976), takes the Ritz pairs (theta, V_m y) of H_m,
// and restarts with the Schur vectors of the rightmost half of them.
//
// Why not the implicitly restarted Arnoldi (Spectra's GenEigsSolver, ARPACK's dnaupd): on the
// strongly non-normal closed loops of large heterogeneous networks its Ritz estimates drift away
// from the true residuals after some restarts, so that it reports values far outside the
// spectrum as converged, or never converges (10^5 oscillators: 300 restarts without a verified
// value). Here the rightmost pair's residual is computed on the operator itself before it counts.
// Reference (docs/methods.md [33]): Sorensen 1992, the implicitly restarted Arnoldi method.
//
// A Krylov method can miss an eigenvalue its start vector hardly excites; the result is the
// rightmost eigenvalue the Krylov spaces found, not a proof that none lies further right.

#include <Eigen/Core>
#include <complex>
#include <functional>
#include <string>

#include "core/termination.h"

namespace mfdc {

struct RightmostArnoldiOptions {
  /// m, the Krylov dimension of each round (m + 1 vectors of the operator's size are stored).
  /// Default 30.
  Eigen::Index krylov_dimension = 30;
  /// Rounds before giving up. Default 300.
  Eigen::Index max_restarts = 300;
  /// Converged when the rightmost pair's residual ||A x - theta x|| / ||x|| is at most
  /// tolerance max(1, |theta|). Default 1e-8.
  double tolerance = 1e-8;
  /// Ritz pairs of the last round whose residuals are computed on the operator, rightmost first.
  /// Default 4.
  Eigen::Index pairs = 4;
  bool IsValid(std::string* error) const;
};

struct RightmostArnoldiSummary {
  enum class Status {
    kConverged,        // the rightmost Ritz pair met the tolerance on the operator
    kMaxRestarts,      // max_restarts rounds (or an exhausted space) without it; the values are the last round's
    kEigensolverFailed,  // the Ritz values of the Arnoldi matrix could not be computed; no values
  };
  Status status = Status::kEigensolverFailed;
  std::string message;
  Termination termination() const {
    return status == Status::kConverged ? Termination::kSuccess : status == Status::kMaxRestarts ? Termination::kNoConvergence : Termination::kFailure;
  }
  bool ok() const { return termination() != Termination::kFailure; }
  bool converged() const { return status == Status::kConverged; }
  Eigen::Index restarts = 0, operator_products = 0;
  /// The last round's Ritz values, by decreasing real part (at most `pairs`), and for each the
  /// residual ||A x - theta x|| / ||x|| computed on the operator.
  Eigen::VectorXcd ritz_values;
  Eigen::VectorXd residuals;
};

/// The rightmost eigenvalues of the operator `apply` (y = A x on `dim` values, dim >= 3).
/// Deterministic: the start vector is a fixed pseudo-random one. Throws InputError for invalid
/// options.
void ComputeRightmostEigenvalues(const RightmostArnoldiOptions& options, Eigen::Index dim,
                                 const std::function<void(const double* x, double* y)>& apply,
                                 RightmostArnoldiSummary* summary);

}  // namespace mfdc
