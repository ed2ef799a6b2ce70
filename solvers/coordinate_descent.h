#pragma once
// Cyclic coordinate descent for penalized least squares in Gram form: the weighted elastic net
// (lasso, elastic net and adaptive lasso are special cases) one coefficient at a time, and the
// group lasso one group (a row of Gamma) at a time. Each update is an exact minimization along
// its coordinate or block, so the objective never increases. An independent solver used to check
// the active-set solver of solvers/penalized_regression.h, and usable on its own.
//
// Gram form of a least-squares problem with m rows: G = Theta^T Theta / m (p x p, symmetric
// positive semi-definite), c = Theta^T y / m; from the triangular factor R of [Theta | Y]
// (StreamingQr), G = R11^T R11 / m and c = R11^T R12 / m. Then
//   (1/(2m)) ||y - Theta g||^2 = 0.5 g^T G g - c^T g + ||y||^2 / (2m).
//
// Reference (docs/methods.md [15]): Friedman, Hastie and Tibshirani 2010, coordinate descent for
// the lasso and elastic net, with the soft-thresholding update used here.

#include <Eigen/Core>
#include <string>

#include "core/termination.h"

namespace mfdc {

struct CoordinateDescentOptions {
  /// Stop when the largest violation of the optimality (KKT) conditions, divided by
  /// `kkt_scale`, is at most this. Default 1e-12.
  double tolerance = 1e-12;
  /// What violations are measured against (e.g. the penalty weight alpha); must be > 0.
  /// Default 1.
  double kkt_scale = 1;
  /// Maximum number of full cycles over the coordinates (or groups). Default 1,000,000.
  int max_sweeps = 1000000;

  bool IsValid(std::string* error) const;
};

struct CoordinateDescentSummary {
  enum class Status {
    kConverged,  // KKT conditions hold to `tolerance`
    kMaxSweeps,  // max_sweeps cycles done; the result is the last iterate
  };
  Status status = Status::kConverged;
  std::string message;
  Termination termination() const { return status == Status::kConverged ? Termination::kSuccess : Termination::kNoConvergence; }
  bool ok() const { return termination() != Termination::kFailure; }
  int sweeps = 0;
  /// Largest KKT violation of the result divided by kkt_scale (see each solver for the terms).
  double kkt_violation = 0;
  /// Value of the Gram-form objective at the result (without the constant ||y||^2 / (2m)).
  double objective = 0;
};

/// Minimizes 0.5 g^T G g - c^T g + sum_j l1_j |g_j| + 0.5 l2 ||g||^2 by cyclic coordinate
/// descent, each step g_j = S(c_j - sum_{i != j} G_ji g_i, l1_j) / (G_jj + l2) with S the soft
/// threshold. G: p x p, c: p, l1: p non-negative weights, l2 >= 0. `g` (size p) is the warm start
/// on entry (resized and zeroed when its size is not p) and the result on exit. KKT conditions,
/// with q = G g - c + l2 g: q_j + l1_j sign(g_j) = 0 where g_j != 0, |q_j| <= l1_j where g_j = 0.
/// A coordinate with G_jj + l2 = 0 is left at zero. Returns true when converged.
bool CoordinateDescentElasticNet(const CoordinateDescentOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& G,
                                 const Eigen::Ref<const Eigen::VectorXd>& c, const Eigen::Ref<const Eigen::VectorXd>& l1,
                                 double l2, Eigen::VectorXd* g, CoordinateDescentSummary* summary);

/// Minimizes sum_k (0.5 g_k^T G g_k - c_k^T g_k) + sum_j w_j ||Gamma_j,:||_2 over Gamma (p x n,
/// columns g_k) by block coordinate descent over the rows of Gamma. The data term's Hessian in
/// row j is G_jj I, so each block step is exact: z = Gamma_j - q_j / G_jj with q = G Gamma - C,
/// then Gamma_j = z max(0, 1 - w_j / (G_jj ||z||)). C: p x n, w: p non-negative group weights.
/// `gamma` is the warm start on entry (zeroed when not p x n). KKT conditions: q_j + w_j
/// Gamma_j / ||Gamma_j|| = 0 for a non-zero row, ||q_j|| <= w_j for a zero row. Returns true
/// when converged.
bool BlockCoordinateDescentGroupLasso(const CoordinateDescentOptions& options,
                                      const Eigen::Ref<const Eigen::MatrixXd>& G,
                                      const Eigen::Ref<const Eigen::MatrixXd>& C,
                                      const Eigen::Ref<const Eigen::VectorXd>& w, Eigen::MatrixXd* gamma,
                                      CoordinateDescentSummary* summary);

}  // namespace mfdc
