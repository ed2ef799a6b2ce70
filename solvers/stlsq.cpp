#include "solvers/stlsq.h"

#include <fmt/format.h>

#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

#include "core/error.h"
#include "solvers/least_squares.h"

namespace mfdc {

bool ResidualAccepted(const StlsqOptions& options, double rms, double full_rms, double target_rms) {
  return rms <= (1 + options.residual_tolerance) * full_rms + options.residual_floor * target_rms;
}

bool StlsqOptions::IsValid(std::string* error) const {
  if (!(std::isfinite(threshold) && threshold >= 0)) return Refuse(error, fmt::format("StlsqOptions::threshold = {}: expected a finite number >= 0", threshold));
  if (threshold_path != 0 && (threshold_path < 2 || threshold_path > 1000)) {
    return Refuse(error, fmt::format("StlsqOptions::threshold_path = {}: expected 0 (a fixed threshold) or 2 to 1000 thresholds", threshold_path));
  }
  if (!(std::isfinite(residual_tolerance) && residual_tolerance >= 0)) {
    return Refuse(error, fmt::format("StlsqOptions::residual_tolerance = {}: expected a finite number >= 0", residual_tolerance));
  }
  if (!(std::isfinite(residual_floor) && residual_floor >= 0)) {
    return Refuse(error, fmt::format("StlsqOptions::residual_floor = {}: expected a finite number >= 0", residual_floor));
  }
  if (!(std::isfinite(keep_significant_t) && keep_significant_t >= 0)) {
    return Refuse(error, fmt::format("StlsqOptions::keep_significant_t = {}: expected a finite number >= 0", keep_significant_t));
  }
  if (max_sweeps < 1) return Refuse(error, fmt::format("StlsqOptions::max_sweeps = {}: expected >= 1", max_sweeps));
  if (!(std::isfinite(ridge) && ridge >= 0)) return Refuse(error, fmt::format("StlsqOptions::ridge = {}: expected a finite number >= 0", ridge));
  if (!(rank_tolerance > 0 && rank_tolerance < 1)) return Refuse(error, fmt::format("StlsqOptions::rank_tolerance = {}: expected a number in (0, 1)", rank_tolerance));
  return true;
}

namespace {

// Fits target k on the active columns; returns the coefficients (size p, zeros off the active
// set) and the squared residual.
using SubsetFit = std::function<Eigen::VectorXd(int k, const std::vector<int>& active, double* rss)>;

// The terms keep_significant_t keeps on the path for target k: |g0_j| / se_jk of the whole
// library's fit g0 above the bar, share of the target above the floor.
std::vector<int> SignificantTerms(const StlsqOptions& options, const Eigen::VectorXd& g0, const Eigen::VectorXd& column_rms,
                                  double target_rms, const Eigen::MatrixXd& se, int k) {
  std::vector<int> required;
  const auto p = static_cast<int>(g0.size());
  if (!(options.keep_significant_t > 0) || se.rows() != p || se.cols() <= k || !(target_rms > 0)) return required;
  for (int j = 0; j < p; ++j) {
    const double share = std::abs(g0[j]) * column_rms[j] / target_rms;
    if (se(j, k) > 0 && std::abs(g0[j]) > options.keep_significant_t * se(j, k) && share > options.residual_floor) {
      required.push_back(j);
    }
  }
  return required;
}

// Algorithm 1 for one target from the least-squares fit (g0, rss0) at threshold `lambda` on the
// scaled coefficients `scale[j] * |g_j|`: threshold, refit on the survivors, repeat until the
// active set stops changing or max_sweeps. Each target's equation is its own regression, so the
// targets are independent.
struct TargetFit {
  Eigen::VectorXd g;
  double rss = 0;
  int sweeps = 0;
  int active = 0;
  bool converged = false;
};

TargetFit RunTarget(const StlsqOptions& options, int k, const std::vector<int>& all, const Eigen::VectorXd& g0,
                    double rss0, const Eigen::VectorXd& scale, double lambda, const SubsetFit& fit) {
  TargetFit t{g0, rss0, 0, static_cast<int>(all.size()), false};
  std::vector<int> active = all;
  for (int sweep = 1; sweep <= options.max_sweeps; ++sweep) {  // lines 3-11
    t.sweeps = sweep;
    std::vector<int> keep;
    for (int j : active)
      if (!(std::abs(t.g[j]) * scale[j] < lambda)) keep.push_back(j);
    if (keep == active && sweep > 1) {
      t.converged = true;
      break;
    }
    const bool changed = keep != active;
    active = std::move(keep);
    t.g = fit(k, active, &t.rss);  // line 9: refit on the big coefficients
    if (!changed) {
      t.converged = true;
      break;
    }
  }
  t.active = static_cast<int>(active.size());
  return t;
}

// `full_standard_errors` (p x n, or empty) are those of the whole library's fit, for
// keep_significant_t.
bool RunStlsq(const StlsqOptions& options, int p, int n, Eigen::Index rows, const Eigen::VectorXd& column_rms,
              const Eigen::VectorXd& target_rms, const Eigen::MatrixXd& full_standard_errors, const SubsetFit& fit,
              Eigen::MatrixXd* gamma, StlsqSummary* summary) {
  Eigen::MatrixXd g(p, n);
  Eigen::VectorXd rss(n);
  std::vector<int> all(static_cast<size_t>(p));
  for (int j = 0; j < p; ++j) all[static_cast<size_t>(j)] = j;
  const double m = static_cast<double>(std::max<Eigen::Index>(rows, 1));
  summary->full_residual_rms.resize(n);
  summary->target_rms = target_rms;
  summary->threshold.resize(n);
  summary->path_length = options.threshold_path >= 2 ? options.threshold_path : 0;
  summary->sweeps = 0;
  bool converged = true;
  for (int k = 0; k < n; ++k) {
    double rss0 = 0;
    const Eigen::VectorXd g0 = fit(k, all, &rss0);  // line 2: Gamma = Theta \ Xdot
    summary->full_residual_rms[k] = std::sqrt(std::max(rss0, 0.0) / m);
    // Scaled coefficient |g_j| * scale_j: rms(theta_j) / rms(y_k) makes it the share of y_k's
    // rms that term j carries, the same at any units of the columns.
    Eigen::VectorXd scale = Eigen::VectorXd::Ones(p);
    if (options.normalize_columns) scale = column_rms / (target_rms[k] > 0 ? target_rms[k] : 1.0);
    TargetFit best;
    double chosen = options.threshold;
    if (options.threshold_path < 2) {
      best = RunTarget(options, k, all, g0, rss0, scale, options.threshold, fit);
    } else {
      // Path: geometric from the smallest non-zero scaled coefficient (the whole library) to just
      // above the largest (the empty model), each a run of Algorithm 1 on the cheap refits.
      const Eigen::VectorXd c = g0.cwiseAbs().cwiseProduct(scale);
      double lo = std::numeric_limits<double>::infinity(), hi = 0;
      for (int j = 0; j < p; ++j) {
        if (c[j] > 0 && std::isfinite(c[j])) lo = std::min(lo, c[j]);
        if (std::isfinite(c[j])) hi = std::max(hi, c[j]);
      }
      if (!(hi > 0)) lo = hi = 1;
      hi *= 1 + 1e-9;
      lo = std::min(lo, hi);
      const std::vector<int> required = SignificantTerms(options, g0, column_rms, target_rms[k], full_standard_errors, k);
      bool have = false;
      double first = 0, last = 0;  // the thresholds on the path that give the chosen model
      for (int i = 0; i < options.threshold_path; ++i) {
        const double lambda = lo * std::pow(hi / lo, static_cast<double>(i) / (options.threshold_path - 1));
        TargetFit t = RunTarget(options, k, all, g0, rss0, scale, lambda, fit);
        if (!std::all_of(required.begin(), required.end(), [&](int j) { return t.g[j] != 0; })) {
          // The significant terms the threshold dropped, added back to the model and refitted.
          std::vector<int> active;
          for (int j = 0; j < p; ++j)
            if (t.g[j] != 0 || std::find(required.begin(), required.end(), j) != required.end()) active.push_back(j);
          t.g = fit(k, active, &t.rss);
          t.active = static_cast<int>(active.size());
        }
        const double rms = std::sqrt(std::max(t.rss, 0.0) / m);
        if (!ResidualAccepted(options, rms, summary->full_residual_rms[k], target_rms[k])) continue;
        if (have && ((t.g.array() != 0) == (best.g.array() != 0)).all()) {
          last = lambda;
        } else if (!have || t.active < best.active || (t.active == best.active && t.rss < best.rss)) {
          best = std::move(t);
          first = last = lambda;
          have = true;
        }
      }
      // Reported: the geometric middle of the thresholds that give the model.
      chosen = std::sqrt(first * last);
      if (!have) best = RunTarget(options, k, all, g0, rss0, scale, 0.0, fit);  // rounding: the full fit
      if (!have) chosen = 0;
    }
    g.col(k) = best.g;
    rss[k] = best.rss;
    summary->threshold[k] = chosen;
    summary->sweeps = std::max(summary->sweeps, best.sweeps);
    converged &= best.converged;
  }
  summary->status = converged ? StlsqSummary::Status::kConverged : StlsqSummary::Status::kMaxSweeps;
  summary->message = converged ? fmt::format("converged after {} sweeps", summary->sweeps)
                               : fmt::format("active sets still changing after {} sweeps", summary->sweeps);
  summary->rows = rows;
  summary->residual_rms = (rss.array().max(0.0) / m).sqrt();
  *gamma = g;
  return true;
}

bool Refuse(const RankCheck& check, StlsqSummary* summary) {
  summary->rank = check.rank;
  summary->condition_number = check.condition_number;
  if (check.full_rank) return false;
  summary->status = StlsqSummary::Status::kRankDeficient;
  summary->message = check.message;
  summary->dependent_terms = check.dependent;
  return true;
}

void CheckOptions(const StlsqOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
}

void CheckShapes(Eigen::Index theta_rows, Eigen::Index target_rows) {
  if (theta_rows != target_rows) {
    throw InputError(fmt::format("Stlsq: Theta has {} rows but the targets have {}", theta_rows, target_rows));
  }
}

// Fewer rows than terms: every fit would be underdetermined, so there is no model to report.
bool TooFewRows(Eigen::Index rows, int p, StlsqSummary* summary) {
  if (rows >= p) return false;
  summary->status = StlsqSummary::Status::kRankDeficient;
  summary->message = fmt::format("only {} usable samples for {} library terms", rows, p);
  return true;
}

}  // namespace

bool StlsqReduced(const StlsqOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& R, int p, Eigen::Index rows,
                  Eigen::MatrixXd* gamma, StlsqSummary* summary, const std::vector<std::string>& names,
                  const Eigen::MatrixXd& full_standard_errors) {
  CheckOptions(options);
  const int c = static_cast<int>(R.cols());
  const int n = c - p;
  assert(R.rows() == c && n >= 1);
  *summary = StlsqSummary{};
  if (TooFewRows(rows, p, summary)) return false;
  if (Refuse(CheckRank(R.topLeftCorner(p, p), options.rank_tolerance, names), summary)) return false;
  const double scale = 1.0 / std::sqrt(static_cast<double>(rows));
  const Eigen::VectorXd column_rms = R.leftCols(p).colwise().norm().transpose() * scale;
  const Eigen::VectorXd target_rms = R.rightCols(n).colwise().norm().transpose() * scale;
  const SubsetFit fit = [&](int k, const std::vector<int>& active, double* rss) {
    Eigen::VectorXd g = Eigen::VectorXd::Zero(p);
    const Eigen::VectorXd y = R.col(p + k);
    if (active.empty()) {
      *rss = y.squaredNorm();
      return g;
    }
    const Eigen::Index s = static_cast<Eigen::Index>(active.size());
    // Only the first max(active)+1 rows of R's active columns are non-zero, but the target column
    // reaches row p + k; keep all c rows so the residual is exact.
    Eigen::MatrixXd A(c + (options.ridge > 0 ? s : 0), s);
    Eigen::VectorXd b = Eigen::VectorXd::Zero(A.rows());
    for (Eigen::Index i = 0; i < s; ++i) A.col(i).head(c) = R.col(active[static_cast<size_t>(i)]);
    b.head(c) = y;
    if (options.ridge > 0) {
      A.bottomRows(s) = std::sqrt(options.ridge) * Eigen::MatrixXd::Identity(s, s);
    }
    // Unit-norm columns for the solve: the pivoting's rank decision is relative to the largest
    // column, so a cubic column in large units would otherwise hide the linear ones (a log in
    // units 1e8 lost its every linear term).
    Eigen::VectorXd norms = A.topRows(c).colwise().norm().transpose();
    for (Eigen::Index i = 0; i < s; ++i)
      if (!(norms[i] > 0)) norms[i] = 1;
    const Eigen::MatrixXd scaled = A * norms.cwiseInverse().asDiagonal();
    const Eigen::VectorXd x = scaled.colPivHouseholderQr().solve(b).cwiseQuotient(norms);
    *rss = (A.topRows(c) * x - y).squaredNorm();
    for (Eigen::Index i = 0; i < s; ++i) g[active[static_cast<size_t>(i)]] = x[i];
    return g;
  };
  return RunStlsq(options, p, n, rows, column_rms, target_rms, full_standard_errors, fit, gamma, summary);
}

bool Stlsq(const StlsqOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& theta,
           const Eigen::Ref<const Eigen::MatrixXd>& Y, Eigen::MatrixXd* gamma, StlsqSummary* summary,
           const std::vector<std::string>& names) {
  CheckOptions(options);
  CheckShapes(theta.rows(), Y.rows());
  const int p = static_cast<int>(theta.cols()), n = static_cast<int>(Y.cols());
  if (options.backend != LeastSquaresBackend::kDense) {
    StreamingQr qr(p + n);
    Eigen::MatrixXd block(theta.rows(), p + n);
    block << theta, Y;
    qr.AddRows(block);
    return StlsqReduced(options, qr.R(), p, theta.rows(), gamma, summary, names);
  }
  *summary = StlsqSummary{};
  if (TooFewRows(theta.rows(), p, summary)) return false;
  const Eigen::MatrixXd R = theta.householderQr().matrixQR().topRows(p).triangularView<Eigen::Upper>();
  if (Refuse(CheckRank(R, options.rank_tolerance, names), summary)) return false;
  const double scale = 1.0 / std::sqrt(static_cast<double>(theta.rows()));
  const Eigen::VectorXd column_rms = theta.colwise().norm().transpose() * scale;
  const Eigen::VectorXd target_rms = Y.colwise().norm().transpose() * scale;
  const SubsetFit fit = [&](int k, const std::vector<int>& active, double* rss) {
    Eigen::VectorXd g = Eigen::VectorXd::Zero(p);
    if (active.empty()) {
      *rss = Y.col(k).squaredNorm();
      return g;
    }
    Eigen::MatrixXd A(theta.rows(), static_cast<Eigen::Index>(active.size()));
    for (size_t i = 0; i < active.size(); ++i) A.col(static_cast<Eigen::Index>(i)) = theta.col(active[i]);
    const Eigen::VectorXd x = SolveLeastSquaresDense(A, Y.col(k), options.ridge);
    *rss = (A * x - Y.col(k)).squaredNorm();
    for (size_t i = 0; i < active.size(); ++i) g[active[i]] = x[static_cast<Eigen::Index>(i)];
    return g;
  };
  return RunStlsq(options, p, n, theta.rows(), column_rms, target_rms, Eigen::MatrixXd(), fit, gamma, summary);
}

bool Stlsq(const StlsqOptions& options, const Eigen::SparseMatrix<double>& theta,
           const Eigen::Ref<const Eigen::MatrixXd>& Y, Eigen::MatrixXd* gamma, StlsqSummary* summary,
           const std::vector<std::string>& names) {
  CheckOptions(options);
  CheckShapes(theta.rows(), Y.rows());
  const int p = static_cast<int>(theta.cols()), n = static_cast<int>(Y.cols());
  *summary = StlsqSummary{};
  if (TooFewRows(theta.rows(), p, summary)) return false;
  if (Refuse(CheckRank(SparseQrFactorR(theta), options.rank_tolerance, names), summary)) return false;
  const double scale = 1.0 / std::sqrt(static_cast<double>(theta.rows()));
  Eigen::VectorXd column_rms(p);
  for (int j = 0; j < p; ++j) column_rms[j] = theta.col(j).norm() * scale;
  const Eigen::VectorXd target_rms = Y.colwise().norm().transpose() * scale;
  const SubsetFit fit = [&](int k, const std::vector<int>& active, double* rss) {
    Eigen::VectorXd g = Eigen::VectorXd::Zero(p);
    if (active.empty()) {
      *rss = Y.col(k).squaredNorm();
      return g;
    }
    // Select the active columns: a permutation-free column gather of the compressed matrix.
    Eigen::SparseMatrix<double> A(theta.rows(), static_cast<Eigen::Index>(active.size()));
    Eigen::VectorXi nnz(static_cast<Eigen::Index>(active.size()));
    for (size_t i = 0; i < active.size(); ++i) nnz[static_cast<Eigen::Index>(i)] = static_cast<int>(theta.col(active[i]).nonZeros());
    A.reserve(nnz);
    for (size_t i = 0; i < active.size(); ++i)
      for (Eigen::SparseMatrix<double>::InnerIterator it(theta, active[i]); it; ++it)
        A.insert(it.row(), static_cast<Eigen::Index>(i)) = it.value();
    A.makeCompressed();
    const Eigen::VectorXd x = SolveLeastSquaresSparse(A, Y.col(k), options.ridge);
    *rss = (A * x - Y.col(k)).squaredNorm();
    for (size_t i = 0; i < active.size(); ++i) g[active[i]] = x[static_cast<Eigen::Index>(i)];
    return g;
  };
  return RunStlsq(options, p, n, theta.rows(), column_rms, target_rms, Eigen::MatrixXd(), fit, gamma, summary);
}

}  // namespace mfdc
