#include "solvers/stlsq.h"

#include <fmt/format.h>

#include <Eigen/QR>
#include <cmath>
#include <functional>

#include "core/error.h"
#include "solvers/least_squares.h"

namespace mfdc {

LeastSquaresBackend ParseLeastSquaresBackend(const std::string& name) {
  if (name == "reduced") return LeastSquaresBackend::kReduced;
  if (name == "dense") return LeastSquaresBackend::kDense;
  if (name == "spqr") return LeastSquaresBackend::kSparseQr;
  throw InputError(fmt::format("--backend {}: expected reduced, dense or spqr", name));
}

std::string ToString(LeastSquaresBackend backend) {
  switch (backend) {
    case LeastSquaresBackend::kReduced: return "reduced";
    case LeastSquaresBackend::kDense: return "dense";
    case LeastSquaresBackend::kSparseQr: return "spqr";
  }
  return "?";
}

bool StlsqOptions::IsValid(std::string* error) const {
  auto fail = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (!(std::isfinite(threshold) && threshold >= 0)) return fail(fmt::format("threshold = {}: expected a finite number >= 0", threshold));
  if (max_sweeps < 1) return fail(fmt::format("max_sweeps = {}: expected >= 1", max_sweeps));
  if (!(std::isfinite(ridge) && ridge >= 0)) return fail(fmt::format("ridge = {}: expected a finite number >= 0", ridge));
  if (!(rank_tolerance > 0 && rank_tolerance < 1)) return fail(fmt::format("rank_tolerance = {}: expected a number in (0, 1)", rank_tolerance));
  return true;
}

namespace {

// Fits target k on the active columns; returns the coefficients (size p, zeros off the active
// set) and the squared residual.
using SubsetFit = std::function<Eigen::VectorXd(int k, const std::vector<int>& active, double* rss)>;

bool RunStlsq(const StlsqOptions& options, int p, int n, Eigen::Index rows, const Eigen::VectorXd& column_rms,
              const Eigen::VectorXd& target_rms, const SubsetFit& fit, Eigen::MatrixXd* gamma,
              StlsqSummary* summary) {
  std::vector<std::vector<int>> active(static_cast<size_t>(n));
  Eigen::MatrixXd g(p, n);
  Eigen::VectorXd rss(n);
  std::vector<int> all(static_cast<size_t>(p));
  for (int j = 0; j < p; ++j) all[static_cast<size_t>(j)] = j;
  for (int k = 0; k < n; ++k) {  // line 2: Gamma = Theta \ Xdot
    active[static_cast<size_t>(k)] = all;
    g.col(k) = fit(k, all, &rss[k]);
  }
  auto small = [&](int j, int k) {
    double c = std::abs(g(j, k));
    if (options.normalize_columns) c *= column_rms[j] / (target_rms[k] > 0 ? target_rms[k] : 1.0);
    return c < options.threshold;
  };
  summary->status = StlsqSummary::Status::kMaxSweeps;
  summary->sweeps = 0;
  for (int sweep = 1; sweep <= options.max_sweeps; ++sweep) {  // lines 3-11
    summary->sweeps = sweep;
    bool changed = false;
    for (int k = 0; k < n; ++k) {
      std::vector<int> keep;
      for (int j : active[static_cast<size_t>(k)])
        if (!small(j, k)) keep.push_back(j);
      if (keep == active[static_cast<size_t>(k)] && sweep > 1) continue;
      changed |= keep != active[static_cast<size_t>(k)];
      active[static_cast<size_t>(k)] = keep;
      g.col(k) = fit(k, keep, &rss[k]);  // line 9: refit on the big coefficients
    }
    if (!changed) {
      summary->status = StlsqSummary::Status::kConverged;
      break;
    }
  }
  summary->message = summary->status == StlsqSummary::Status::kConverged
                         ? fmt::format("converged after {} sweeps", summary->sweeps)
                         : fmt::format("active sets still changing after {} sweeps", summary->sweeps);
  summary->rows = rows;
  summary->residual_rms = (rss.array().max(0.0) / static_cast<double>(std::max<Eigen::Index>(rows, 1))).sqrt();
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
                  Eigen::MatrixXd* gamma, StlsqSummary* summary, const std::vector<std::string>& names) {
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
    const Eigen::VectorXd x = A.colPivHouseholderQr().solve(b);
    *rss = (A.topRows(c) * x - y).squaredNorm();
    for (Eigen::Index i = 0; i < s; ++i) g[active[static_cast<size_t>(i)]] = x[i];
    return g;
  };
  return RunStlsq(options, p, n, rows, column_rms, target_rms, fit, gamma, summary);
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
  return RunStlsq(options, p, n, theta.rows(), column_rms, target_rms, fit, gamma, summary);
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
  return RunStlsq(options, p, n, theta.rows(), column_rms, target_rms, fit, gamma, summary);
}

}  // namespace mfdc
