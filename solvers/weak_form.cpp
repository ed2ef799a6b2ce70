#include "solvers/weak_form.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>

#include "core/error.h"
#include "core/parallel_for.h"

namespace mfdc {

namespace {

// Samples of data each task evaluates the library on at most (beyond one window): bounds the
// temporaries and gives parallel work on long logs.
constexpr Eigen::Index kTaskSamples = Eigen::Index{1} << 15;

int MinimumAutomaticWindow(int test_order) { return 8 * (test_order + 1) + 1; }

}  // namespace

int WeakFormOptions::ResolvedWindow(Eigen::Index m) const {
  if (window > 0) return window;
  const Eigen::Index automatic = std::max<Eigen::Index>(m / 50, MinimumAutomaticWindow(test_order));
  return static_cast<int>(std::min<Eigen::Index>(automatic, std::max<Eigen::Index>(m, 1)));
}

int WeakFormOptions::ResolvedStride(Eigen::Index m) const {
  if (stride > 0) return stride;
  return std::max(1, ResolvedWindow(m) / 4);
}

bool WeakFormOptions::IsValid(std::string* error) const {
  if (window != 0 && window < 5) {
    return Refuse(error, fmt::format("WeakFormOptions::window = {}: expected 0 (automatic) or at least 5 samples", window));
  }
  if (stride < 0) return Refuse(error, fmt::format("WeakFormOptions::stride = {}: expected 0 (automatic) or at least 1 sample", stride));
  if (test_order < 1 || test_order > 64) {
    return Refuse(error, fmt::format("WeakFormOptions::test_order = {}: expected 1 <= order <= 64 (phi = (1 - s^2)^order)", test_order));
  }
  return true;
}

void WeakFormTestWeights(int window, int test_order, double h, Eigen::VectorXd* phi_weights,
                         Eigen::VectorXd* dphi_weights) {
  const Eigen::Index w = window;
  phi_weights->resize(w);
  dphi_weights->resize(w);
  const double length = (window - 1) * h;
  const double q = test_order;
  for (Eigen::Index i = 0; i < w; ++i) {
    // s from the integer position, so the window is exactly symmetric.
    const double s = (2.0 * static_cast<double>(i) - (window - 1)) / (window - 1);
    const double base = std::max(0.0, 1.0 - s * s);
    const double phi = std::pow(base, q);
    const double dphi = q * std::pow(base, q - 1) * (-2.0 * s) * (2.0 / length);  // d phi / dt
    (*phi_weights)[i] = h * phi;
    (*dphi_weights)[i] = -h * dphi;
  }
  (*phi_weights)[0] = (*phi_weights)[w - 1] = 0;
  (*dphi_weights)[0] = (*dphi_weights)[w - 1] = 0;
  const double c = 1.0 / phi_weights->sum();
  *phi_weights *= c;
  *dphi_weights *= c;
}

namespace {

// Validates the inputs (throws InputError) and resolves the windows.
WeakFormSummary PrepareWeakForm(const WeakFormOptions& options, const CandidateLibrary& library,
                                const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& U,
                                double h) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  const Eigen::Index m = X.rows(), n = X.cols(), k = U.cols();
  if (U.rows() != m) throw InputError(fmt::format("weak form: {} state samples but {} input samples", m, U.rows()));
  if (static_cast<Eigen::Index>(library.states().size()) != n ||
      static_cast<Eigen::Index>(library.inputs().size()) != k) {
    throw InputError(fmt::format("weak form: data with {} states and {} inputs, the library is over {} and {}", n, k,
                                 library.states().size(), library.inputs().size()));
  }
  if (!(h > 0) || !std::isfinite(h)) throw InputError(fmt::format("weak form: sample time must be > 0 (got {})", h));
  const int window = options.ResolvedWindow(m), stride = options.ResolvedStride(m);
  if (window > m || window < 5) {
    throw InputError(fmt::format("WeakFormOptions::window = {}: the data has {} samples, fewer than one window (at least 5)",
                                 window, m));
  }

  WeakFormSummary summary;
  summary.window = window;
  summary.stride = stride;
  summary.test_order = options.test_order;
  summary.window_seconds = (window - 1) * h;
  summary.samples = m;
  summary.windows = (m - window) / stride + 1;
  summary.samples_used = (summary.windows - 1) * stride + window;
  for (Eigen::Index i = 1; i < m; ++i)
    if ((U.row(i).array() != U.row(i - 1).array()).any()) ++summary.input_switches;
  return summary;
}

}  // namespace

WeakFormSummary ReduceWeakForm(const WeakFormOptions& options, const CandidateLibrary& library,
                               const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& U,
                               double h, StreamingQr* qr) {
  WeakFormSummary summary = PrepareWeakForm(options, library, X, U, h);
  const Eigen::Index n = X.cols(), k = U.cols();
  const int p = library.size();
  if (qr->cols() != p + n) {
    throw InputError(fmt::format("weak form: the factor has {} columns, expected {} terms + {} states", qr->cols(), p, n));
  }
  const int window = summary.window, stride = summary.stride;
  Eigen::VectorXd phi_w, dphi_w;
  WeakFormTestWeights(window, options.test_order, h, &phi_w, &dphi_w);

  // Tasks of consecutive windows, each evaluating the library on its own samples once.
  const Eigen::Index per_task = std::max<Eigen::Index>(1, (kTaskSamples - window) / stride + 1);
  const Eigen::Index tasks = (summary.windows + per_task - 1) / per_task;
  bool uses_inputs = false;
  for (const Term& t : library.terms()) uses_inputs |= t.UsesInputs(static_cast<int>(n));
  const bool hold = options.zero_order_hold && uses_inputs && k > 0;
  struct TaskResult {
    StreamingQr qr{1};
    std::exception_ptr failure;
  };
  std::vector<TaskResult> results(static_cast<size_t>(tasks));
  parallel_for(0, tasks, [&](std::int64_t t) {
    TaskResult& result = results[static_cast<size_t>(t)];
    try {
      const Eigen::Index q0 = t * per_task, q1 = std::min(summary.windows, q0 + per_task);
      const Eigen::Index lo = q0 * stride, len = (q1 - 1 - q0) * stride + window;
      Eigen::MatrixXd theta(len, p);
      library.EvaluateRows(X.middleRows(lo, len), U.middleRows(lo, len), 0, theta);
      if (hold) {
        // Samples whose input differs from the previous sample's: average with the library at the
        // previous input (the value held over the interval before the sample).
        std::vector<Eigen::Index> changed;
        for (Eigen::Index i = 1; i < len; ++i)
          if ((U.row(lo + i).array() != U.row(lo + i - 1).array()).any()) changed.push_back(i);
        if (!changed.empty()) {
          const auto c = static_cast<Eigen::Index>(changed.size());
          Eigen::MatrixXd xs(c, n), us(c, k), before(c, p);
          for (Eigen::Index r = 0; r < c; ++r) {
            xs.row(r) = X.row(lo + changed[static_cast<size_t>(r)]);
            us.row(r) = U.row(lo + changed[static_cast<size_t>(r)] - 1);
          }
          library.EvaluateRows(xs, us, 0, before);
          for (Eigen::Index r = 0; r < c; ++r) {
            auto row = theta.row(changed[static_cast<size_t>(r)]);
            row = 0.5 * (row + before.row(r));
          }
        }
      }
      const auto xs = X.middleRows(lo, len);
      Eigen::MatrixXd rows(q1 - q0, p + n);
      for (Eigen::Index q = q0; q < q1; ++q) {
        const Eigen::Index off = (q - q0) * stride;
        rows.row(q - q0).head(p).noalias() = phi_w.transpose() * theta.middleRows(off, window);
        rows.row(q - q0).tail(n).noalias() = dphi_w.transpose() * xs.middleRows(off, window);
      }
      result.qr = StreamingQr(p + static_cast<int>(n));
      result.qr.AddRowsInPlace(rows);
    } catch (...) {
      result.failure = std::current_exception();
    }
  }, /*dynamic=*/true);
  for (TaskResult& result : results) {
    if (result.failure) std::rethrow_exception(result.failure);
    qr->Merge(result.qr);
  }
  if (summary.windows < p) {
    summary.status = WeakFormSummary::Status::kTooFewWindows;
    summary.message = fmt::format(
        "weak form: {} windows of {} samples (stride {}) for {} library terms; use a shorter WeakFormOptions::window "
        "or WeakFormOptions::stride, or more data",
        summary.windows, window, stride, p);
  } else {
    summary.message = fmt::format("weak form: {} windows of {} samples ({:.4g} s), stride {}, test order {}",
                                  summary.windows, window, summary.window_seconds, stride, options.test_order);
  }
  return summary;
}

Eigen::MatrixXd WeakFormRows(const WeakFormOptions& options, const CandidateLibrary& library,
                             const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& U,
                             double h, WeakFormSummary* summary) {
  const Eigen::Index m = X.rows(), n = X.cols();
  const int p = library.size();
  WeakFormSummary s = PrepareWeakForm(options, library, X, U, h);
  if (s.windows < p) {
    s.status = WeakFormSummary::Status::kTooFewWindows;
    s.message = fmt::format("weak form: {} windows for {} library terms", s.windows, p);
  }
  Eigen::VectorXd phi_w, dphi_w;
  WeakFormTestWeights(s.window, options.test_order, h, &phi_w, &dphi_w);
  Eigen::MatrixXd theta = library.EvaluateDense(X, U);
  if (options.zero_order_hold && U.cols() > 0) {
    Eigen::MatrixXd before(1, p);
    for (Eigen::Index i = 1; i < m; ++i) {
      if ((U.row(i).array() == U.row(i - 1).array()).all()) continue;
      library.EvaluateRows(X.row(i), U.row(i - 1), 0, before);
      theta.row(i) = 0.5 * (theta.row(i) + before.row(0));
    }
  }
  Eigen::MatrixXd rows(s.windows, p + n);
  for (Eigen::Index q = 0; q < s.windows; ++q) {
    const Eigen::Index off = q * s.stride;
    rows.row(q).head(p).noalias() = phi_w.transpose() * theta.middleRows(off, s.window);
    rows.row(q).tail(n).noalias() = dphi_w.transpose() * X.middleRows(off, s.window);
  }
  if (summary) *summary = s;
  return rows;
}

bool IdentifyWeakForm(const WeakFormOptions& options, const StlsqOptions& stlsq, const CandidateLibrary& library,
                      const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& U, double h,
                      Eigen::MatrixXd* gamma, WeakFormSummary* summary, StlsqSummary* stlsq_summary) {
  const int p = library.size();
  StreamingQr qr(p + static_cast<int>(X.cols()));
  *summary = ReduceWeakForm(options, library, X, U, h, &qr);
  *stlsq_summary = StlsqSummary{};
  if (!summary->ok()) {
    stlsq_summary->message = summary->message;
    return false;
  }
  return StlsqReduced(stlsq, qr.R(), p, summary->windows, gamma, stlsq_summary, library.Names());
}

}  // namespace mfdc
