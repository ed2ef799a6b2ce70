#pragma once
// Penalized sparse regression for the identification Xdot = Theta Gamma (eq. 10): the lasso,
// adaptive lasso, elastic net and group lasso, as alternatives to the thresholding of Algorithm 1
// (solvers/stlsq.h). Like StlsqReduced, every fit works on the triangular factor R of
// [Theta | Y] (StreamingQr, solvers/least_squares.h), so a log of millions of rows costs O(p^2)
// once it is reduced:
//   ||y_k - Theta g||^2 = ||R11 g - R12_k||^2 + ||R(p:, p + k)||^2,
// R11 = R.topLeftCorner(p, p), R12_k = R.col(p + k).head(p), and objectives (and their values)
// follow from R and the number of rows m alone.
//
// Objectives, per target k (column y_k of Y, coefficients g = column k of Gamma), m rows, no
// intercept, no column scaling (unless normalize_columns):
//   lasso          (1/(2m)) ||y_k - Theta g||^2 + alpha ||g||_1
//   elastic net    (1/(2m)) ||y_k - Theta g||^2 + alpha l1_ratio ||g||_1 + 0.5 alpha (1 - l1_ratio) ||g||_2^2
//                  (scikit-learn's Lasso / ElasticNet with fit_intercept=False; lasso is l1_ratio = 1)
//   adaptive lasso (1/(2m)) ||y_k - Theta g||^2 + alpha sum_j w_jk |g_j|,  w_jk = 1 / max(|b_jk|, f)^gamma
//                  with b the least-squares fit (ridge fit when adaptive_ridge > 0) of every target on
//                  all terms, gamma = adaptive_gamma, and the guard f = 1e-12 max_jk |b_jk| (f = 1 if b
//                  is zero), so a term whose fit is exactly zero gets a finite, huge weight and stays
//                  out of the model.
//   group lasso    one group per library term across all targets (row j of Gamma), all targets at once:
//                  (1/(2m)) sum_k ||y_k - Theta g_k||^2 + alpha sum_j sqrt(n) ||Gamma_j,:||_2
//                  (weight sqrt(n), the square root of the group size, so alpha is on the scale of the
//                  lasso's: with n = 1 this is the lasso).
//
// Method (solver kCeres, the default): smooth, then finish exactly.
//  1. Smoothed problem, solved with Ceres (Levenberg-Marquardt, dense QR): residual blocks
//     (R11 g_k - R12_k) / sqrt(m) (the data term, p residuals per target), sqrt(alpha (1 - l1_ratio)) g
//     (the ridge part), and one block per penalized coefficient (per group for the group lasso)
//     whose residual is the coefficient (the row of Gamma) with a loss rho(s) = 2 lambda
//     (sqrt(s + eps^2) - eps), i.e. the cost lambda sqrt(g^2 + eps^2) - a smoothed lambda |g|
//     (lambda ||Gamma_j|| for a group). The loss is concave, so Ceres weights the block by
//     sqrt(rho'(s)) = sqrt(lambda / sqrt(s + eps^2)): each step is an iteratively reweighted
//     least-squares (majorize-minimize) step of the smoothed objective. eps decreases from 0.1 times
//     the coefficient scale by factors of 10 to 1e-7 of it, each stage warm-started from the last.
//  2. Exact finish from the support and signs of the smoothed solution. Lasso, elastic net and
//     adaptive lasso: an active-set (feature-sign) search: solve the KKT system on the active set
//     with fixed signs (a small least-squares solve on the columns of R11, accurate as QR), line
//     search from the current point to it stopping at the points where a coefficient changes sign
//     (which is then removed), add the zero coefficient that violates its KKT condition most, and
//     repeat until every KKT condition holds; each step lowers the objective. Group lasso: Newton's
//     method on the active groups (the objective is smooth there), a group whose step passes
//     through zero is removed, the worst violating zero group is added, until the block KKT
//     conditions hold.
// The result meets the KKT conditions to 1e-11 relative to alpha or better (rounding of the
// gradient; on the reference problems 1e-15 to 6e-12 for alpha = 0.1 to 1e-4); kCoordinateDescent solves
// the same objectives by cyclic coordinate descent (solvers/coordinate_descent.h) instead.
//
// KKT conditions, q = Theta^T (Theta g - y) / m + alpha (1 - l1_ratio) g, lambda_j the weight of |g_j|:
// q_j + lambda_j sign(g_j) = 0 where g_j != 0 and |q_j| <= lambda_j where g_j = 0 (group lasso:
// q_j + lambda Gamma_j / ||Gamma_j|| = 0 for a non-zero row, ||q_j|| <= lambda for a zero row,
// q_j the row of the data gradient). The reported violation is the largest one divided by alpha
// (by max_jk |Theta_j^T y_k| / m when alpha = 0).
//
// References (docs/methods.md [11-14, 46]): the lasso, Tibshirani 1996; the elastic net, Zou and
// Hastie 2005; the adaptive lasso, Zou 2006; the group lasso, Yuan and Lin 2006; the feature-sign
// search of the exact finish, Lee, Battle, Raina and Ng 2007.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "core/termination.h"

namespace mfdc {

enum class PenalizedMethod { kLasso, kAdaptiveLasso, kElasticNet, kGroupLasso };

template <>
struct EnumNames<PenalizedMethod> {
  static constexpr EnumName<PenalizedMethod> kTable[] = {{PenalizedMethod::kLasso, "lasso"},
                                                         {PenalizedMethod::kAdaptiveLasso, "adaptive-lasso"},
                                                         {PenalizedMethod::kElasticNet, "elastic-net"},
                                                         {PenalizedMethod::kGroupLasso, "group-lasso"}};
};

/// How the objective is minimized; both reach the same minimizer.
enum class PenalizedSolver {
  kCeres,              // smoothed problem with Ceres, then the exact active-set finish (above)
  kCoordinateDescent,  // cyclic (block) coordinate descent on the Gram form
};
template <>
struct EnumNames<PenalizedSolver> {
  static constexpr EnumName<PenalizedSolver> kTable[] = {{PenalizedSolver::kCeres, "ceres"},
                                                         {PenalizedSolver::kCoordinateDescent, "coordinate-descent"}};
};

struct PenalizedOptions {
  PenalizedMethod method = PenalizedMethod::kLasso;
  /// Penalty weight alpha >= 0 of the objectives above. Default 1e-3.
  double alpha = 1e-3;
  /// Share of the l1 penalty in the elastic net, in [0, 1] (kElasticNet only; the lasso is 1, the
  /// adaptive and group lasso are pure l1 / group penalties). Default 0.5.
  double l1_ratio = 0.5;
  /// Exponent gamma > 0 of the adaptive lasso's weights 1 / |b_jk|^gamma. Default 1.
  double adaptive_gamma = 1;
  /// Ridge weight r >= 0 of the adaptive lasso's initial fit, minimize ||Theta b - y||^2 + r ||b||^2
  /// (as StlsqOptions::ridge, on the scaled columns when normalize_columns). Default 0 (least
  /// squares).
  double adaptive_ridge = 0;
  /// Status kConverged when the KKT violation (relative to alpha) is at most this. Default 1e-9.
  double tolerance = 1e-9;
  /// Most active-set iterations (kCeres) or coordinate sweeps (kCoordinateDescent) per target
  /// (per fit for the group lasso). Default 100,000 (the active-set search takes a handful).
  int max_iterations = 100000;
  /// Fit on columns scaled to unit rms (theta_j / rms(theta_j)) and scale the coefficients back,
  /// so the penalty does not depend on the units of the terms; objective values and KKT
  /// violations are then those of the scaled problem. Default false.
  bool normalize_columns = false;
  /// Rank check of the library as StlsqOptions::rank_tolerance. Default 1e-10.
  double rank_tolerance = 1e-10;
  PenalizedSolver solver = PenalizedSolver::kCeres;

  /// Messages name the field: "PenalizedOptions::alpha = -1: expected >= 0".
  bool IsValid(std::string* error) const;
};

struct PenalizedSummary {
  enum class Status {
    kConverged,      // KKT conditions hold to `tolerance`
    kMaxIterations,  // max_iterations reached; the model is the last iterate
    kRankDeficient,  // the library's columns are dependent on this data and the objective is not
                     // strictly convex (all but the elastic net with l1_ratio < 1); no model
  };
  Status status = Status::kConverged;
  std::string message;
  Termination termination() const;
  bool ok() const { return termination() != Termination::kFailure; }
  /// Objective value of each target (n). Group lasso: the target's data term plus 1/n of the
  /// penalty, so the entries sum to the joint objective.
  Eigen::VectorXd objective;
  double total_objective = 0;  // sum of `objective`
  /// Active-set iterations (or coordinate sweeps), summed over targets.
  int iterations = 0;
  /// Ceres iterations of the smoothed stages, summed over stages and targets (kCeres only).
  int smoothing_iterations = 0;
  /// Largest KKT violation over all terms and targets, relative to alpha.
  double kkt_violation = 0;
  /// Indices of the non-zero coefficients of each target.
  std::vector<std::vector<int>> active_terms;
  /// Adaptive lasso: the weights w_jk (p x n); empty otherwise.
  Eigen::MatrixXd weights;
  Eigen::VectorXd residual_rms;  // per target, sqrt(||Theta g - y||^2 / m)
  Eigen::Index rows = 0;
  int rank = 0;
  double condition_number = 0;       // of the column-normalized library
  std::vector<int> dependent_terms;  // kRankDeficient: the columns involved
};
template <>
struct EnumNames<PenalizedSummary::Status> {
  static constexpr EnumName<PenalizedSummary::Status> kTable[] = {
      {PenalizedSummary::Status::kConverged, "converged"},
      {PenalizedSummary::Status::kMaxIterations, "max-iterations"},
      {PenalizedSummary::Status::kRankDeficient, "rank-deficient"}};
};
constexpr Termination TerminationOf(PenalizedSummary::Status status) {
  return status == PenalizedSummary::Status::kConverged       ? Termination::kSuccess
         : status == PenalizedSummary::Status::kMaxIterations ? Termination::kNoConvergence
                                                              : Termination::kFailure;
}
inline Termination PenalizedSummary::termination() const { return TerminationOf(status); }

/// Fits on the triangular factor R ((p + n) x (p + n), upper) of [Theta | Y], Theta m x p with
/// m = rows, Y m x n (from StreamingQr). Writes Gamma (p x n). Returns false (status
/// kRankDeficient, Gamma untouched) when the library is rank deficient and the objective is not
/// strictly convex. Throws InputError for invalid options. `names`: the p term names (optional,
/// for messages).
bool PenalizedRegressionReduced(const PenalizedOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& R, int p,
                                Eigen::Index rows, Eigen::MatrixXd* gamma, PenalizedSummary* summary,
                                const std::vector<std::string>& names = {});

/// The same on a dense Theta (m x p) and Y (m x n), reduced with StreamingQr first.
bool PenalizedRegression(const PenalizedOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& theta,
                         const Eigen::Ref<const Eigen::MatrixXd>& Y, Eigen::MatrixXd* gamma,
                         PenalizedSummary* summary, const std::vector<std::string>& names = {});

/// The smallest alpha for which every coefficient of every target is zero, computed exactly from
/// the KKT conditions at Gamma = 0 (c = Theta^T Y / m, in the scaled problem when
/// normalize_columns): lasso and elastic net max_jk |c_jk| / l1_ratio, adaptive lasso
/// max_jk |c_jk| / w_jk, group lasso max_j ||c_j,:|| / sqrt(n). Throws InputError for the elastic
/// net with l1_ratio = 0 (no finite value). Returns 0 when Y is orthogonal to every term.
double PenalizedAlphaMax(const PenalizedOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& R, int p,
                         Eigen::Index rows);

/// One point of a regularization path.
struct PenalizedPathPoint {
  double alpha = 0;
  Eigen::MatrixXd gamma;          // p x n
  Eigen::VectorXi active_terms;   // non-zero coefficients per target
  int total_active = 0;           // summed over targets
  Eigen::VectorXd residual_rms;   // per target
  /// Per target k: AIC_k = m ln(RSS_k / m) + 2 k_k, BIC_k = m ln(RSS_k / m) + k_k ln m, with k_k
  /// the number of non-zero coefficients of target k and RSS_k the residual of the penalized
  /// coefficients (RSS_k / m floored at the smallest normal double). Totals are sums over the
  /// targets (each target a Gaussian model with its own variance).
  /// Reference (docs/methods.md [16]): Schwarz 1978, the BIC.
  Eigen::VectorXd aic, bic;
  double total_aic = 0, total_bic = 0;
  PenalizedSummary::Status status = PenalizedSummary::Status::kConverged;
  double kkt_violation = 0;
  int iterations = 0;
};

struct PenalizedPathSummary {
  double alpha_max = 0;
  /// num_alphas points, alpha_max first, then alpha_max * 1e-4^(i / (num_alphas - 1)).
  std::vector<PenalizedPathPoint> points;
  /// Index of the point of minimal total BIC (the first one on ties), and its model.
  int best = -1;
  Eigen::MatrixXd best_gamma;
  /// The worst point's status (by termination(): a fit without a model outranks one that
  /// stopped at its iteration limit).
  PenalizedSummary::Status status = PenalizedSummary::Status::kConverged;
  std::string message;
  Termination termination() const { return TerminationOf(status); }
  bool ok() const { return termination() != Termination::kFailure; }
};

/// Regularization path of options.method (options.alpha is ignored): num_alphas >= 2 values of
/// alpha on a geometric grid from PenalizedAlphaMax down to 1e-4 of it, each fit warm-started from
/// the previous one; picks the alpha of minimal total BIC. Returns false (kRankDeficient, as
/// PenalizedRegressionReduced) with no points. Throws InputError for invalid options or
/// num_alphas < 2.
/// Reference (docs/methods.md [15]): Friedman, Hastie and Tibshirani 2010, the warm-started path
/// down from alpha_max.
bool PenalizedPath(const PenalizedOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& R, int p,
                   Eigen::Index rows, int num_alphas, PenalizedPathSummary* result,
                   const std::vector<std::string>& names = {});

}  // namespace mfdc
