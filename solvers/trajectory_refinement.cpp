#include "solvers/trajectory_refinement.h"

#include <ceres/ceres.h>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>

#include "core/candidate_library.h"
#include "core/error.h"
#include "core/parallel_for.h"
#include "core/progress.h"

namespace mfdc {

bool TrajectoryRefinementOptions::IsValid(std::string* error) const {
  if (segment_samples != 0 && segment_samples < 2) {
    return Refuse(error, fmt::format("TrajectoryRefinementOptions::segment_samples = {}: expected 0 (automatic) or >= 2", segment_samples));
  }
  if (stride < 1 || (segment_samples > 0 && stride >= segment_samples)) {
    return Refuse(error, fmt::format("TrajectoryRefinementOptions::stride = {}: expected 1 <= stride < segment_samples ({})", stride, segment_samples));
  }
  if (!(std::isfinite(continuity_weight) && continuity_weight >= 0)) {
    return Refuse(error, fmt::format("TrajectoryRefinementOptions::continuity_weight = {}: expected a finite number >= 0 (0: automatic)", continuity_weight));
  }
  if (max_iterations < 1) return Refuse(error, fmt::format("TrajectoryRefinementOptions::max_iterations = {}: expected >= 1", max_iterations));
  if (!(function_tolerance > 0 && function_tolerance < 1)) {
    return Refuse(error, fmt::format("TrajectoryRefinementOptions::function_tolerance = {}: expected a number in (0, 1)", function_tolerance));
  }
  if (!(std::isfinite(threshold) && threshold >= 0)) {
    return Refuse(error, fmt::format("TrajectoryRefinementOptions::threshold = {}: expected a finite number >= 0", threshold));
  }
  if (input_hold == InputHold::kAuto) {
    return Refuse(error, "TrajectoryRefinementOptions::input_hold = auto: expected zoh, linear or cubic (ResolveInputHold resolves auto)");
  }
  if (max_prune_rounds < 0) return Refuse(error, fmt::format("TrajectoryRefinementOptions::max_prune_rounds = {}: expected >= 0", max_prune_rounds));
  if (num_threads < 0) return Refuse(error, fmt::format("TrajectoryRefinementOptions::num_threads = {}: expected >= 0 (0: all)", num_threads));
  if (!(std::isfinite(divergence_factor) && divergence_factor > 1)) {
    return Refuse(error, fmt::format("TrajectoryRefinementOptions::divergence_factor = {}: expected a finite number > 1", divergence_factor));
  }
  return true;
}

namespace {

using Eigen::Index;
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Value of a term and its gradient with respect to the first n variables (the states).
double TermWithGradient(const Term& t, const double* v, int n, double* grad) {
  for (int i = 0; i < n; ++i) grad[i] = 0.0;
  switch (t.kind) {
    case Term::Kind::kConstant: return 1.0;
    case Term::Kind::kSin: {
      const double a = t.frequency * v[t.variable];
      if (t.variable < n) grad[t.variable] = t.frequency * std::cos(a);
      return std::sin(a);
    }
    case Term::Kind::kCos: {
      const double a = t.frequency * v[t.variable];
      if (t.variable < n) grad[t.variable] = -t.frequency * std::sin(a);
      return std::cos(a);
    }
    case Term::Kind::kMonomial: {
      const int nv = static_cast<int>(t.exponents.size());
      double value = 1.0;
      for (int j = 0; j < nv; ++j)
        for (int p = 0; p < t.exponents[static_cast<size_t>(j)]; ++p) value *= v[j];
      for (int i = 0; i < std::min(n, nv); ++i) {
        const int e = t.exponents[static_cast<size_t>(i)];
        if (e == 0) continue;
        double g = e;
        for (int j = 0; j < nv; ++j) {
          const int ej = t.exponents[static_cast<size_t>(j)] - (j == i ? 1 : 0);
          for (int p = 0; p < ej; ++p) g *= v[j];
        }
        grad[i] = g;
      }
      return value;
    }
  }
  return 0.0;
}

// The multiple-shooting problem of the header for one active set: parameters gamma (P active
// coefficients, entry e is term term_of[e] of target target_of[e]) and s_0..s_{S-1}.
class Shooting {
 public:
  Shooting(const IdentificationData& data, const SparseModel& model, const std::vector<std::pair<int, int>>& entries,
           const TrajectoryRefinementOptions& options)
      : X_(data.X), U_(data.U), h_(data.h), hold_(options.input_hold) {
    n_ = static_cast<int>(data.X.cols());
    k_ = static_cast<int>(data.U.cols());
    P_ = static_cast<int>(entries.size());
    std::vector<int> library_terms;
    for (const auto& [term, target] : entries) {
      auto it = std::find(library_terms.begin(), library_terms.end(), term);
      if (it == library_terms.end()) {
        library_terms.push_back(term);
        it = library_terms.end() - 1;
      }
      distinct_of_.push_back(static_cast<int>(it - library_terms.begin()));
      target_of_.push_back(target);
    }
    for (int j : library_terms) terms_.push_back(model.library().term(j));
    // Segments spread evenly over each stretch (several logs, or the parts of a gapped one): a
    // stretch's last segment compares its end sample and has no continuity residual, so no
    // simulation runs across a gap or from one experiment into the next. A stretch of one sample
    // has nothing to simulate.
    for (const auto& [first, stop] : data.Stretches()) {
      const Index steps = stop - 1 - first;
      if (steps < 1) continue;
      const Index segments = std::max<Index>(
          1, std::min<Index>(steps, std::llround(static_cast<double>(steps) / static_cast<double>(options.segment_samples))));
      for (Index s = 0; s < segments; ++s) {
        begin_.push_back(first + s * steps / segments);
        end_.push_back(first + (s + 1) * steps / segments);
        last_.push_back(s + 1 == segments);
        stretch_.push_back({first, stop - 1});
      }
    }
    if (begin_.empty()) throw InputError(fmt::format("{}: no stretch of the data has two samples to simulate between", data.source));
    stride_ = options.stride;
    w_ = options.continuity_weight > 0 ? options.continuity_weight : 10.0 * std::sqrt(static_cast<double>(Compared(0)));
    bound_ = options.divergence_factor * (1.0 + X_.cwiseAbs().maxCoeff());
  }

  int n() const { return n_; }
  int P() const { return P_; }
  int S() const { return static_cast<int>(begin_.size()); }
  double w() const { return w_; }
  Index begin(int s) const { return begin_[static_cast<size_t>(s)]; }
  Index end(int s) const { return end_[static_cast<size_t>(s)]; }
  /// The last segment of its stretch: compared at its end sample, not continued by s + 1.
  bool last(int s) const { return last_[static_cast<size_t>(s)]; }
  int target_of(int e) const { return target_of_[static_cast<size_t>(e)]; }
  double h() const { return h_; }
  /// Samples of segment s that are compared with the data.
  Index Compared(int s) const {
    const Index len = end(s) - begin(s);
    return last(s) ? len / stride_ + 1 : (len + stride_ - 1) / stride_;
  }
  Index Residuals(int s) const { return n_ * Compared(s) + (last(s) ? 0 : n_); }
  const Eigen::MatrixXd& X() const { return X_; }

  // Scratch for one simulation (sized once; the simulation allocates nothing per step).
  struct Work {
    Work(int n, int k, int q, int P)
        : ua(k), um(k), ub(k), x(n), xs(n), f(n), k1(n), k2(n), k3(n), k4(n), vars(static_cast<size_t>(n + k)), theta(q), dtheta(q, n), fx(n, n),
          S(n, P + n), Ss(n, P + n), K1(n, P + n), K2(n, P + n), K3(n, P + n), K4(n, P + n) {}
    Eigen::VectorXd ua, um, ub;  // the input at the step's start, middle and end
    Eigen::VectorXd x, xs, f, k1, k2, k3, k4;
    std::vector<double> vars;
    Eigen::VectorXd theta;
    RowMatrix dtheta, fx;
    Eigen::MatrixXd S, Ss, K1, K2, K3, K4;
  };
  Work MakeWork() const { return Work(n_, k_, static_cast<int>(terms_.size()), P_); }

  /// Simulates segment s from s0 with coefficients gamma. Calls visit(row, i, x, S) for each
  /// compared sample i (row = its index among them), with S = dx/d(gamma, s0) (n x (P + n)) when
  /// `sens`. For a segment that is not the last, work.x / work.S hold the state (and
  /// sensitivity) at the segment's end on return. False when the simulation diverges.
  template <typename Visit>
  bool Run(int s, const double* gamma, const double* s0, bool sens, Work& w, Visit&& visit) const {
    const Index b = begin(s), e = end(s);
    const bool is_last = last(s);
    w.x = Eigen::Map<const Eigen::VectorXd>(s0, n_);
    if (sens) {
      w.S.setZero();
      w.S.rightCols(n_).setIdentity();
    }
    Index row = 0;
    for (Index i = b;; ++i) {
      if ((i - b) % stride_ == 0 && (i < e || is_last)) visit(row++, i, w.x, w.S);
      if (i == e) break;
      if (k_ > 0) {  // a row of an input-less U_ would offset its null data pointer
        w.ua = U_.row(i).transpose();
        if (hold_ == InputHold::kZeroOrderHold) {
          w.um = w.ub = w.ua;
        } else {
          w.ub = U_.row(i + 1).transpose();
          Midpoint(s, i, w);
        }
      }
      Step(gamma, sens, w);
      for (int t = 0; t < n_; ++t)
        if (!(std::abs(w.x[t]) <= bound_)) return false;  // also catches NaN
    }
    return true;
  }

 private:
  // f(xs, u) into w.f, and with sens df/dx into w.fx and theta into w.theta.
  void Rhs(const double* gamma, const Eigen::VectorXd& xs, const Eigen::VectorXd& u, bool sens, Work& w) const {
    for (int i = 0; i < n_; ++i) w.vars[static_cast<size_t>(i)] = xs[i];
    for (int j = 0; j < k_; ++j) w.vars[static_cast<size_t>(n_ + j)] = u[j];
    const int q = static_cast<int>(terms_.size());
    for (int a = 0; a < q; ++a) {
      const Term& t = terms_[static_cast<size_t>(a)];
      w.theta[a] = sens ? TermWithGradient(t, w.vars.data(), n_, w.dtheta.row(a).data()) : t.Evaluate(w.vars.data());
    }
    w.f.setZero();
    if (sens) w.fx.setZero();
    for (int e = 0; e < P_; ++e) {
      const int t = target_of_[static_cast<size_t>(e)], a = distinct_of_[static_cast<size_t>(e)];
      w.f[t] += gamma[e] * w.theta[a];
      if (sens) w.fx.row(t) += gamma[e] * w.dtheta.row(a);
    }
  }
  // One stage: k = f(xs), K = df/dx Ss + df/dgamma (columns of the s0 block get no direct term).
  void Stage(const double* gamma, const Eigen::VectorXd& u, bool sens, Eigen::VectorXd& k, Eigen::MatrixXd& K,
             Work& w) const {
    Rhs(gamma, w.xs, u, sens, w);
    k = w.f;
    if (!sens) return;
    K.noalias() = w.fx.lazyProduct(w.Ss);
    for (int e = 0; e < P_; ++e) K(target_of_[static_cast<size_t>(e)], e) += w.theta[distinct_of_[static_cast<size_t>(e)]];
  }
  // The input at t_i + h/2 into w.um (header), the cubic's samples taken inside segment s's
  // stretch only; w.ua, w.ub hold samples i and i + 1.
  void Midpoint(int s, Index i, Work& w) const {
    const auto [lo, hi] = stretch_[static_cast<size_t>(s)];
    if (hold_ == InputHold::kLinear || hi - lo < 2) {
      w.um = 0.5 * (w.ua + w.ub);
    } else if (i > lo && i + 2 <= hi) {
      w.um = (9.0 / 16.0) * (w.ua + w.ub) - (1.0 / 16.0) * (U_.row(i - 1).transpose() + U_.row(i + 2).transpose());
    } else if (i == lo) {
      w.um = (3.0 / 8.0) * w.ua + (6.0 / 8.0) * w.ub - (1.0 / 8.0) * U_.row(i + 2).transpose();
    } else {
      w.um = (6.0 / 8.0) * w.ua + (3.0 / 8.0) * w.ub - (1.0 / 8.0) * U_.row(i - 1).transpose();
    }
  }
  // One RK4 step of length h (the arithmetic of core/integrators.h Rk4Step) and its sensitivity,
  // the stages seeing the inputs w.ua, w.um, w.um, w.ub.
  void Step(const double* gamma, bool sens, Work& w) const {
    const double h = h_;
    w.xs = w.x;
    if (sens) w.Ss = w.S;
    Stage(gamma, w.ua, sens, w.k1, w.K1, w);
    w.xs = w.x + 0.5 * h * w.k1;
    if (sens) w.Ss = w.S + 0.5 * h * w.K1;
    Stage(gamma, w.um, sens, w.k2, w.K2, w);
    w.xs = w.x + 0.5 * h * w.k2;
    if (sens) w.Ss = w.S + 0.5 * h * w.K2;
    Stage(gamma, w.um, sens, w.k3, w.K3, w);
    w.xs = w.x + h * w.k3;
    if (sens) w.Ss = w.S + h * w.K3;
    Stage(gamma, w.ub, sens, w.k4, w.K4, w);
    w.x += (h / 6.0) * (w.k1 + 2.0 * w.k2 + 2.0 * w.k3 + w.k4);
    if (sens) w.S += (h / 6.0) * (w.K1 + 2.0 * w.K2 + 2.0 * w.K3 + w.K4);
  }

  const Eigen::MatrixXd& X_;
  const Eigen::MatrixXd& U_;
  double h_;
  int n_ = 0, k_ = 0, P_ = 0;
  std::vector<Term> terms_;                   // the distinct active terms
  std::vector<int> distinct_of_, target_of_;  // per entry
  std::vector<Index> begin_, end_;  // segment s simulates samples begin_[s] .. end_[s]
  std::vector<bool> last_;
  std::vector<std::pair<Index, Index>> stretch_;  // segment s's stretch: its first and last sample
  Index stride_ = 1;
  double w_ = 1, bound_ = 1e12;
  InputHold hold_ = InputHold::kZeroOrderHold;
};

// Residual block of segment s over (gamma, s_s[, s_{s+1}]): the compared samples' errors
// x_s(i) - X(i), then w (x_s(a_{s+1}) - s_{s+1}) unless s is the last segment.
class SegmentCost final : public ceres::CostFunction {
 public:
  SegmentCost(const Shooting& problem, int s) : problem_(problem), s_(s) {
    set_num_residuals(static_cast<int>(problem.Residuals(s)));
    mutable_parameter_block_sizes()->push_back(problem.P());
    mutable_parameter_block_sizes()->push_back(problem.n());
    if (!problem.last(s)) mutable_parameter_block_sizes()->push_back(problem.n());
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const int n = problem_.n(), P = problem_.P();
    const bool is_last = problem_.last(s_);
    double* jg = jacobians ? jacobians[0] : nullptr;
    double* js = jacobians ? jacobians[1] : nullptr;
    double* jn = jacobians && !is_last ? jacobians[2] : nullptr;
    const bool sens = jg || js;
    const Eigen::MatrixXd& X = problem_.X();
    Shooting::Work w = problem_.MakeWork();
    const bool ok = problem_.Run(s_, parameters[0], parameters[1], sens, w,
                                 [&](Index row, Index i, const Eigen::VectorXd& x, const Eigen::MatrixXd& S) {
                                   for (int t = 0; t < n; ++t) {
                                     const Index r = row * n + t;
                                     residuals[r] = x[t] - X(i, t);
                                     if (jg)
                                       for (int e = 0; e < P; ++e) jg[r * P + e] = S(t, e);
                                     if (js)
                                       for (int j = 0; j < n; ++j) js[r * n + j] = S(t, P + j);
                                   }
                                 });
    if (!ok) return false;
    const Index data_rows = n * problem_.Compared(s_);
    if (jn) std::fill(jn, jn + data_rows * n, 0.0);
    if (is_last) return true;
    const double wt = problem_.w();
    const double* next = parameters[2];
    for (int t = 0; t < n; ++t) {
      const Index r = data_rows + t;
      residuals[r] = wt * (w.x[t] - next[t]);
      if (jg)
        for (int e = 0; e < P; ++e) jg[r * P + e] = wt * w.S(t, e);
      if (js)
        for (int j = 0; j < n; ++j) js[r * n + j] = wt * w.S(t, P + j);
      if (jn)
        for (int j = 0; j < n; ++j) jn[r * n + j] = j == t ? -wt : 0.0;
    }
    return true;
  }

 private:
  const Shooting& problem_;
  int s_;
};

// Per-segment statistics at a point: per-state sums of squared data errors, the continuity
// residual's squared norm, and with `normal` the segment's J^T J over its local columns
// [gamma | s_s | s_{s+1}].
struct SegmentStats {
  bool ok = false;
  Eigen::VectorXd data_ss;
  double continuity_ss = 0;
  Index compared = 0;
  Eigen::MatrixXd JtJ;
};

std::vector<SegmentStats> Evaluate(const Shooting& problem, const double* gamma, const Eigen::MatrixXd& s0, bool normal) {
  const int n = problem.n(), P = problem.P(), S = problem.S();
  std::vector<SegmentStats> out(static_cast<size_t>(S));
  parallel_for(0, S, [&](std::int64_t si) {
    const int s = static_cast<int>(si);
    SegmentStats& st = out[static_cast<size_t>(s)];
    st.data_ss = Eigen::VectorXd::Zero(n);
    const int local = P + 2 * n;
    if (normal) st.JtJ = Eigen::MatrixXd::Zero(local, local);
    Shooting::Work w = problem.MakeWork();
    const Eigen::VectorXd start = s0.row(s).transpose();
    const Eigen::MatrixXd& X = problem.X();
    st.ok = problem.Run(s, gamma, start.data(), normal, w, [&](Index, Index i, const Eigen::VectorXd& x, const Eigen::MatrixXd& Sm) {
      for (int t = 0; t < n; ++t) st.data_ss[t] += (x[t] - X(i, t)) * (x[t] - X(i, t));
      ++st.compared;
      if (normal) st.JtJ.topLeftCorner(P + n, P + n).noalias() += Sm.transpose() * Sm;
    });
    if (!st.ok || problem.last(s)) return;
    const Eigen::VectorXd next = s0.row(s + 1).transpose();
    st.continuity_ss = problem.w() * problem.w() * (w.x - next).squaredNorm();
    if (normal) {
      Eigen::MatrixXd C(n, local);
      C.leftCols(P + n) = w.S;
      C.rightCols(n) = -Eigen::MatrixXd::Identity(n, n);
      st.JtJ.noalias() += problem.w() * problem.w() * C.transpose() * C;
    }
  }, /*dynamic=*/true);
  return out;
}

// Standard errors of gamma: sqrt(diag of the gamma block of sigma^2 (J^T J)^-1), the full
// J^T J assembled sparse over [gamma | s_0 .. s_{S-1}] (block-arrow with a tridiagonal s part).
bool CoefficientStandardErrors(const Shooting& problem, const std::vector<SegmentStats>& stats, double sigma2,
                               Eigen::VectorXd* se) {
  const int n = problem.n(), P = problem.P(), S = problem.S();
  const Index q = P + static_cast<Index>(S) * n;
  std::vector<Eigen::Triplet<double>> trip;
  for (int s = 0; s < S; ++s) {
    const Eigen::MatrixXd& H = stats[static_cast<size_t>(s)].JtJ;
    const int local = problem.last(s) ? P + n : P + 2 * n;
    auto global = [&](int c) -> Index { return c < P ? c : P + static_cast<Index>(s) * n + (c - P); };
    for (int r = 0; r < local; ++r)
      for (int c = 0; c < local; ++c)
        if (H(r, c) != 0.0) trip.emplace_back(global(r), global(c), H(r, c));
  }
  Eigen::SparseMatrix<double> H(q, q);
  H.setFromTriplets(trip.begin(), trip.end());
  // Symmetric diagonal scaling for conditioning: the continuity rows weigh w^2.
  Eigen::VectorXd d = H.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  Eigen::SparseMatrix<double> Hs = d.asDiagonal() * H * d.asDiagonal();
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(Hs);
  if (ldlt.info() != Eigen::Success || (ldlt.vectorD().array() <= 1e-14 * ldlt.vectorD().cwiseAbs().maxCoeff()).any()) return false;
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(q, P);
  for (int e = 0; e < P; ++e) E(e, e) = 1.0;
  const Eigen::MatrixXd Z = ldlt.solve(E);
  se->resize(P);
  for (int e = 0; e < P; ++e) {
    const double v = sigma2 * Z(e, e) * d[e] * d[e];
    if (!(std::isfinite(v) && v >= 0)) return false;
    (*se)[e] = std::sqrt(v);
  }
  return true;
}

void CheckData(const IdentificationData& data, const SparseModel& model) {
  if (model.kind() != SparseModel::Kind::kDynamics) {
    throw InputError(fmt::format("{}: trajectory refinement needs a dynamics model, not a feedback law", data.source));
  }
  if (!data.states.empty() && model.states() != data.states) {
    throw InputError(fmt::format("{}: the model's states [{}] do not match the log's [{}]", data.source,
                                 fmt::join(model.states(), ", "), fmt::join(data.states, ", ")));
  }
  if (!data.inputs.empty() && model.inputs() != data.inputs) {
    throw InputError(fmt::format("{}: the model's inputs [{}] do not match the log's [{}]", data.source,
                                 fmt::join(model.inputs(), ", "), fmt::join(data.inputs, ", ")));
  }
  const Index n = static_cast<Index>(model.states().size()), k = static_cast<Index>(model.inputs().size());
  if (data.X.cols() != n || data.U.cols() != k) {
    throw InputError(fmt::format("{}: {} state and {} input columns, the model has {} states and {} inputs", data.source,
                                 data.X.cols(), data.U.cols(), n, k));
  }
  if (data.U.rows() != data.X.rows()) {
    throw InputError(fmt::format("{}: {} state rows but {} input rows", data.source, data.X.rows(), data.U.rows()));
  }
  if (data.X.rows() < 3) throw InputError(fmt::format("{}: {} samples, trajectory refinement needs at least 3", data.source, data.X.rows()));
  if (!(std::isfinite(data.h) && data.h > 0)) throw InputError(fmt::format("{}: sample time h = {}: expected > 0", data.source, data.h));
  if (!data.X.allFinite() || !data.U.allFinite()) throw InputError(fmt::format("{}: non-finite values in the data", data.source));
}

using Status = TrajectoryRefinementSummary::Status;

// Reports a fit's iterations against its budget to the progress line.
class IterationProgress : public ceres::IterationCallback {
 public:
  explicit IterationProgress(int max_iterations) : max_iterations_(max_iterations) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    ReportProgress(static_cast<double>(s.iteration) / max_iterations_);
    return ceres::SOLVER_CONTINUE;
  }

 private:
  int max_iterations_;
};

// One Levenberg-Marquardt fit over the active entries; gamma and s0 are updated in place.
Status Fit(const TrajectoryRefinementOptions& options, const Shooting& problem, std::vector<double>* gamma,
           Eigen::MatrixXd* s0, ceres::Solver::Summary* out) {
  const int S = problem.S(), n = problem.n();
  // Row-major copies of the segment states, one contiguous block each.
  std::vector<double> states(static_cast<size_t>(S) * static_cast<size_t>(n));
  for (int s = 0; s < S; ++s)
    for (int t = 0; t < n; ++t) states[static_cast<size_t>(s * n + t)] = (*s0)(s, t);
  ceres::Problem::Options po;
  po.enable_fast_removal = false;
  ceres::Problem cp(po);
  for (int s = 0; s < S; ++s) {
    std::vector<double*> blocks = {gamma->data(), states.data() + s * n};
    if (!problem.last(s)) blocks.push_back(states.data() + (s + 1) * n);
    cp.AddResidualBlock(new SegmentCost(problem, s), nullptr, blocks);
  }
  ceres::Solver::Options so;
  so.minimizer_type = ceres::TRUST_REGION;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)) {
    so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    so.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  } else {
    so.linear_solver_type = ceres::DENSE_SCHUR;  // the segment states eliminated
  }
  so.max_num_iterations = options.max_iterations;
  so.function_tolerance = options.function_tolerance;
  so.gradient_tolerance = 0;
  so.parameter_tolerance = 1e-14;
  so.num_threads = options.num_threads > 0 ? options.num_threads : ThreadCount();
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  IterationProgress progress(options.max_iterations);
  so.callbacks.push_back(&progress);
  ceres::Solve(so, &cp, out);
  if (!out->IsSolutionUsable()) return Status::kFailed;
  for (int s = 0; s < S; ++s)
    for (int t = 0; t < n; ++t) (*s0)(s, t) = states[static_cast<size_t>(s * n + t)];
  for (double g : *gamma)
    if (!std::isfinite(g)) return Status::kFailed;
  return out->termination_type == ceres::NO_CONVERGENCE ? Status::kNoConvergence : Status::kConverged;
}

}  // namespace

Eigen::Index AutomaticSegmentSamples(const Eigen::Ref<const Eigen::MatrixXd>& X) {
  constexpr Index kMaxSamples = 4096;
  const Index m = X.rows();
  if (m < 3) return std::max<Index>(1, m - 1);
  const Index step = std::max<Index>(1, (m + kMaxSamples - 1) / kMaxSamples);
  const Index count = (m - 1) / step + 1;
  Index best = m - 1;
  Eigen::VectorXd v(count);
  for (Index c = 0; c < X.cols(); ++c) {
    for (Index r = 0; r < count; ++r) v[r] = X(r * step, c);
    v.array() -= v.mean();
    const double variance = v.squaredNorm() / static_cast<double>(count);
    if (!(variance > 1e-24 * (1.0 + v.cwiseAbs().maxCoeff()))) continue;  // a constant state has no time scale
    // The first lag (in subsampled steps) at which the autocorrelation falls below 1/e; the
    // biased estimator (sum over the overlap / count) keeps it a positive-definite sequence.
    for (Index lag = 1; lag < count && lag * step < best; ++lag) {
      const double r = v.head(count - lag).dot(v.tail(count - lag)) / static_cast<double>(count) / variance;
      if (r < std::exp(-1.0)) {
        best = std::min(best, lag * step);
        break;
      }
    }
  }
  if (best >= m - 1) return m - 1;
  return std::clamp<Index>(2 * best, 10, m - 1);
}

namespace {

// The score cannot tell apart two models whose sums of squares differ by less than what fitting
// their P coefficients can explain: a chi^2 with P degrees of freedom times sigma^2, whose mean
// plus two standard deviations, P + 2 sqrt(2 P), is at most 3 P for P >= 2, against sigma^2 N for
// N residuals: the result is kept while E(result)^2 <= E(start)^2 (1 + 3 P / N).
double OutputErrorMargin(Index coefficients, Index residuals) {
  return std::sqrt(1.0 + 3.0 * static_cast<double>(coefficients) / static_cast<double>(std::max<Index>(residuals, 1)));
}
// Gauss-Newton steps on each scoring segment's initial state (from the measured one, which carries
// the full measurement noise; the map is close to linear in it over a segment).
constexpr int kInitialStateSteps = 2;

// The output error E of the header for the active entries at gamma, on segments of
// `segment_samples`, each from its best initial state (kInitialStateSteps Gauss-Newton steps from
// the measured one; the best pass counts); infinite when a segment diverges.
double OutputError(const IdentificationData& data, const SparseModel& model, const std::vector<std::pair<int, int>>& entries,
                   const std::vector<double>& gamma, const TrajectoryRefinementOptions& options, Index segment_samples) {
  if (entries.empty()) return std::numeric_limits<double>::infinity();
  TrajectoryRefinementOptions o = options;
  o.segment_samples = segment_samples;
  o.stride = 1;
  const Shooting problem(data, model, entries, o);
  const int n = problem.n(), S = problem.S();
  std::vector<double> ss(static_cast<size_t>(S), 0.0);
  std::vector<Index> counts(static_cast<size_t>(S), 0);
  std::vector<char> ok(static_cast<size_t>(S), 1);
  parallel_for(0, S, [&](std::int64_t si) {
    const int s = static_cast<int>(si);
    Shooting::Work w = problem.MakeWork();
    Eigen::VectorXd s0 = data.X.row(problem.begin(s)).transpose();
    double best = std::numeric_limits<double>::infinity();
    Index compared = 0;
    // Gauss-Newton on the segment's initial state; every pass scores the current one.
    for (int pass = 0; pass <= kInitialStateSteps; ++pass) {
      const bool step = pass < kInitialStateSteps;
      Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
      Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
      double e2 = 0;
      compared = 0;
      const bool fine = problem.Run(s, gamma.data(), s0.data(), step, w,
                                    [&](Index, Index i, const Eigen::VectorXd& x, const Eigen::MatrixXd& Sm) {
                                      const Eigen::VectorXd r = x - data.X.row(i).transpose();
                                      e2 += r.squaredNorm();
                                      ++compared;
                                      if (!step) return;
                                      const auto J = Sm.rightCols(n);
                                      A.noalias() += J.transpose() * J;
                                      b.noalias() += J.transpose() * r;
                                    });
      if (!fine) break;
      best = std::min(best, e2);
      if (!step) break;
      const Eigen::VectorXd delta = A.ldlt().solve(b);
      if (!delta.allFinite()) break;
      s0 -= delta;
    }
    ok[static_cast<size_t>(s)] = std::isfinite(best) ? 1 : 0;
    ss[static_cast<size_t>(s)] = best;
    counts[static_cast<size_t>(s)] = compared;
  }, /*dynamic=*/true);
  double total = 0;
  Index count = 0;
  for (int s = 0; s < S; ++s) {
    if (!ok[static_cast<size_t>(s)]) return std::numeric_limits<double>::infinity();
    total += ss[static_cast<size_t>(s)];
    count += counts[static_cast<size_t>(s)] * n;
  }
  return std::sqrt(total / static_cast<double>(std::max<Index>(count, 1)));
}

}  // namespace

bool RefineTrajectory(const TrajectoryRefinementOptions& given, const IdentificationData& data, SparseModel* model,
                      TrajectoryRefinementSummary* summary) {
  const auto t0 = std::chrono::steady_clock::now();
  std::string error;
  if (!given.IsValid(&error)) throw InputError(error);
  CheckData(data, *model);
  *summary = TrajectoryRefinementSummary{};
  auto seconds = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  auto finish = [&](Status status, std::string message) {
    summary->status = status;
    summary->message = std::move(message);
    summary->seconds = seconds();
    return summary->ok();
  };

  // The data's time scale: the automatic segment, and always the segments the start and the
  // result are scored on.
  const Index time_scale = std::max<Index>(AutomaticSegmentSamples(data.X), std::min<Index>(2 * given.stride, data.X.rows() - 1));
  TrajectoryRefinementOptions options = given;
  if (options.segment_samples == 0) options.segment_samples = time_scale;
  summary->segment_samples = options.segment_samples;
  summary->evaluation_segment_samples = time_scale;

  const Eigen::MatrixXd& G0 = model->coefficients();
  const int p = static_cast<int>(G0.rows()), n = static_cast<int>(G0.cols());
  const auto& names = model->library().Names();
  std::vector<std::pair<int, int>> entries;  // (term, target), target-major like the equations
  std::vector<double> gamma;
  for (int t = 0; t < n; ++t)
    for (int j = 0; j < p; ++j)
      if (G0(j, t) != 0.0) {
        entries.emplace_back(j, t);
        gamma.push_back(G0(j, t));
      }
  if (entries.empty()) return finish(Status::kFailed, "the model has no active term to refine");
  const std::vector<std::pair<int, int>> start_entries = entries;
  const std::vector<double> start_gamma = gamma;

  auto rms = [&](const std::vector<SegmentStats>& stats) {
    Eigen::VectorXd ss = Eigen::VectorXd::Zero(n);
    Index count = 0;
    for (const auto& st : stats) {
      ss += st.data_ss;
      count += st.compared;
    }
    return Eigen::VectorXd((ss / static_cast<double>(std::max<Index>(count, 1))).cwiseSqrt());
  };

  auto problem = std::make_unique<Shooting>(data, *model, entries, options);
  const int S = problem->S();
  Eigen::MatrixXd s0(S, n);
  for (int s = 0; s < S; ++s) s0.row(s) = data.X.row(problem->begin(s));
  summary->segments = S;
  summary->continuity_weight = problem->w();
  {
    const auto stats = Evaluate(*problem, gamma.data(), s0, false);
    for (int s = 0; s < S; ++s) {
      if (!stats[static_cast<size_t>(s)].ok) {
        return finish(Status::kDiverged,
                      fmt::format("{}: the starting model's simulation diverges on segment {} of {} (samples {}..{}, t = {:g}..{:g} s); "
                                  "shorter segments (segment_samples = {}) may keep it bounded",
                                  data.source, s + 1, S, problem->begin(s), problem->end(s), problem->begin(s) * data.h,
                                  problem->end(s) * data.h, options.segment_samples));
      }
    }
    summary->rms_before = rms(stats);
  }
  summary->output_error_start = OutputError(data, *model, start_entries, start_gamma, options, time_scale);

  // Keeps the start: the model untouched, the reason and both errors in the warning.
  auto keep_start = [&](Status status, const std::string& why) {
    summary->kept_start = true;
    summary->rms_after = summary->rms_before;
    summary->pruned_terms.clear();
    summary->standard_errors.resize(0, 0);
    summary->warning = fmt::format(
        "{}: trajectory refinement {} (output error on {}-sample segments: start {:.4g}, refined {:.4g}); the start "
        "is kept{}",
        data.source, why, time_scale, summary->output_error_start, summary->output_error_refined,
        options.segment_samples > 2 * time_scale
            ? fmt::format("; segments of {} samples are long against the data's time scale ({}): try fewer",
                          options.segment_samples, time_scale)
            : "");
    finish(status, summary->warning);
    return true;
  };

  BeginProgressStage("trajectory refinement");
  Status status = Status::kConverged;
  std::string note;
  for (int round = 0;; ++round) {
    ceres::Solver::Summary cs;
    status = Fit(options, *problem, &gamma, &s0, &cs);
    ++summary->fits;
    summary->iterations += static_cast<int>(cs.iterations.size()) - 1;
    if (round == 0) summary->initial_cost = cs.initial_cost;
    summary->final_cost = cs.final_cost;
    if (status == Status::kFailed) {
      summary->output_error_refined = std::numeric_limits<double>::infinity();
      return keep_start(Status::kFailed, fmt::format("failed in fit {}: {}", round + 1, cs.message));
    }
    if (!options.prune) break;
    std::vector<std::pair<int, int>> kept;
    std::vector<double> kept_gamma;
    std::vector<std::string> removed;
    for (size_t e = 0; e < entries.size(); ++e) {
      if (std::abs(gamma[e]) < options.threshold) {
        removed.push_back(fmt::format("d{}/dt: {}", model->states()[static_cast<size_t>(entries[e].second)],
                                      names[static_cast<size_t>(entries[e].first)]));
      } else {
        kept.push_back(entries[e]);
        kept_gamma.push_back(gamma[e]);
      }
    }
    if (removed.empty()) break;
    if (kept.empty()) {
      note = fmt::format("; every coefficient is below threshold {}, none pruned", options.threshold);
      break;
    }
    if (round >= options.max_prune_rounds) {
      note = fmt::format("; {} coefficient(s) still below threshold after max_prune_rounds = {} ({})", removed.size(),
                         options.max_prune_rounds, fmt::join(removed, ", "));
      break;
    }
    summary->pruned_terms.insert(summary->pruned_terms.end(), removed.begin(), removed.end());
    entries = std::move(kept);
    gamma = std::move(kept_gamma);
    problem = std::make_unique<Shooting>(data, *model, entries, options);
  }

  summary->output_error_refined = OutputError(data, *model, entries, gamma, options, time_scale);
  if (status == Status::kNoConvergence) {
    return keep_start(status, fmt::format("did not converge in {} iterations", options.max_iterations));
  }
  if (!(summary->output_error_refined <= summary->output_error_start * OutputErrorMargin(static_cast<Index>(start_gamma.size()), data.X.size()))) {
    return keep_start(status, "made the output error worse");
  }

  // Statistics at the optimum.
  const auto stats = Evaluate(*problem, gamma.data(), s0, true);
  for (const auto& st : stats) {
    if (!st.ok) {
      summary->output_error_refined = std::numeric_limits<double>::infinity();
      return keep_start(Status::kFailed, "diverges on a segment at its optimum");
    }
  }
  summary->rms_after = rms(stats);
  double rss = 0;
  Index data_residuals = 0;
  for (const auto& st : stats) {
    rss += st.data_ss.sum() + st.continuity_ss;
    data_residuals += n * st.compared;
  }
  const Index P = problem->P();
  summary->residuals = data_residuals + static_cast<Index>(S - 1) * n;
  summary->parameters = P + static_cast<Index>(S) * n;
  const Index dof = summary->residuals - summary->parameters;
  const double sigma2 = dof > 0 ? rss / static_cast<double>(dof) : 0.0;
  summary->noise_std = std::sqrt(sigma2);
  Eigen::VectorXd se;
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(p, n);
  for (size_t e = 0; e < entries.size(); ++e) G(entries[e].first, entries[e].second) = gamma[e];
  if (dof > 0 && CoefficientStandardErrors(*problem, stats, sigma2, &se)) {
    summary->standard_errors = Eigen::MatrixXd::Zero(p, n);
    for (size_t e = 0; e < entries.size(); ++e) summary->standard_errors(entries[e].first, entries[e].second) = se[static_cast<Index>(e)];
  } else {
    note += "; J^T J is singular at the optimum: no standard errors";
  }

  SparseModel refined(model->kind(), model->library(), model->inputs(), G);
  refined.fit = model->fit;
  refined.options = model->options;
  *model = std::move(refined);
  const std::string pruned =
      summary->pruned_terms.empty() ? "none pruned" : fmt::format("pruned {}", fmt::join(summary->pruned_terms, ", "));
  return finish(status, fmt::format("{} after {} fit(s), {} iterations over {} segments of {} samples; {}; output error "
                                    "{:.4g} -> {:.4g}; noise std {:.3g}{}",
                                    NameOf(status), summary->fits, summary->iterations, S, options.segment_samples,
                                    pruned, summary->output_error_start, summary->output_error_refined,
                                    summary->noise_std, note));
}

}  // namespace mfdc
