#include "solvers/sindy.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <chrono>
#include <optional>
#include <cmath>

#include "core/candidate_library.h"
#include "core/error.h"
#include "core/input_jumps.h"
#include "core/parallel_for.h"
#include "core/savitzky_golay.h"
#include "solvers/least_squares.h"

namespace mfdc {

namespace {
double Seconds(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}
}  // namespace

DerivativeMethod ParseDerivativeMethod(const std::string& name) {
  if (name == "central") return DerivativeMethod::kCentralDifference;
  if (name == "savgol") return DerivativeMethod::kSavitzkyGolay;
  throw InputError(fmt::format("--derivative {}: expected central or savgol", name));
}

bool IdentifyOptions::IsValid(std::string* error) const {
  auto fail = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (sg_window != 1 && (sg_window < 3 || sg_window % 2 == 0)) {
    return fail(fmt::format("sg-window = {}: expected 1 (no smoothing) or an odd number >= 3", sg_window));
  }
  if (sg_window > 1 && (sg_order < 0 || sg_order >= sg_window)) {
    return fail(fmt::format("sg-order = {}: expected 0 <= order < window ({})", sg_order, sg_window));
  }
  if (derivative == DerivativeMethod::kSavitzkyGolay && (sg_window < 3 || sg_order < 1)) {
    return fail(fmt::format("derivative = savgol needs sg-window >= 3 and sg-order >= 1 (have {} and {})", sg_window, sg_order));
  }
  if (!(jump_ratio > 1)) return fail(fmt::format("jump_ratio = {}: expected > 1", jump_ratio));
  if (block_rows < 1) return fail(fmt::format("block_rows = {}: expected >= 1", block_rows));
  return stlsq.IsValid(error);
}

IdentificationData SelectIdentificationData(const Log& log, std::vector<std::string> states,
                                            std::vector<std::string> inputs, bool default_inputs, double t_end) {
  IdentificationData d;
  d.source = log.path;
  d.h = log.step;
  const std::string time = log.time_index >= 0 ? log.names[static_cast<size_t>(log.time_index)] : "";
  if (inputs.empty() && default_inputs) {
    for (const auto& n : log.names)
      if (n != time && !n.empty() && n[0] == 'u') inputs.push_back(n);
  }
  if (states.empty()) {
    for (const auto& n : log.names)
      if (n != time && std::find(inputs.begin(), inputs.end(), n) == inputs.end()) states.push_back(n);
  }
  if (states.empty()) throw InputError(fmt::format("{}: no state columns (columns: {})", log.path, fmt::join(log.names, ", ")));
  for (const auto& s : states)
    if (s == time) throw InputError(fmt::format("{}: the time column '{}' cannot be a state", log.path, s));
  Eigen::Index rows = log.rows();
  if (t_end > 0 && log.time_index >= 0) {
    const auto t = log.Time();
    rows = 0;
    while (rows < t.size() && t[rows] <= t_end * (1 + 1e-12)) ++rows;
  }
  // One copy of just the rows needed (a log can be hundreds of megabytes).
  auto gather = [&](const std::vector<std::string>& names) {
    Eigen::MatrixXd m(rows, static_cast<Eigen::Index>(names.size()));
    for (size_t c = 0; c < names.size(); ++c) m.col(static_cast<Eigen::Index>(c)) = log.values.col(log.Column(names[c])).head(rows);
    return m;
  };
  d.X = gather(states);
  d.U = gather(inputs);
  d.states = std::move(states);
  d.inputs = std::move(inputs);
  return d;
}

bool Identify(const IdentifyOptions& options, const IdentificationData& data, SparseModel* model,
              IdentifySummary* summary) {
  using Clock = std::chrono::steady_clock;
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  *summary = IdentifySummary{};
  const bool dynamics = options.target == RegressionTarget::kStateDerivatives;
  const Eigen::Index m = data.X.rows();
  const int n = static_cast<int>(data.X.cols());
  if (data.U.rows() != m) {
    throw InputError(fmt::format("{}: {} state samples but {} input samples", data.source, m, data.U.rows()));
  }
  if (!(data.h > 0)) throw InputError(fmt::format("{}: sample time must be > 0 (got {})", data.source, data.h));
  summary->samples = m;
  const int needed = std::max(options.sg_window, 3);
  if (m < needed) {
    throw InputError(fmt::format("{}: {} samples, fewer than the {} the filter needs (sg-window {})", data.source, m,
                                 needed, options.sg_window));
  }
  if (!dynamics && data.U.cols() == 0) throw InputError(fmt::format("{}: --target inputs needs at least one input column", data.source));

  // Theta(X, U) for the dynamics, Theta(X) (eq. 12) for a feedback law.
  const CandidateLibrary library = CandidateLibrary::FromSpec(
      options.library, data.states, dynamics ? data.inputs : std::vector<std::string>{});
  const int p = library.size();
  const int targets = dynamics ? n : static_cast<int>(data.U.cols());
  const Eigen::MatrixXd no_inputs(m, 0);
  const Eigen::MatrixXd& U = dynamics ? data.U : no_inputs;

  // Segments [begin, end] (inclusive) that are smooth, and the rows each contributes.
  struct Segment {
    Eigen::Index begin, end, rows;
  };
  std::vector<Segment> segments;
  if (dynamics && options.split_at_input_jumps && data.U.cols() > 0) {
    const auto jumps = FindInputJumps(data.U, options.jump_ratio);
    summary->input_jumps = static_cast<Eigen::Index>(jumps.size());
    Eigen::Index begin = 0;
    for (Eigen::Index j : jumps) {
      segments.push_back({begin, j, j - begin});  // x smooth on [t_begin, t_j]; rows before the switch
      begin = j;
    }
    segments.push_back({begin, m - 1, m - begin});
  } else {
    segments.push_back({0, m - 1, m});
  }

  const bool smooth = options.sg_window > 1;
  std::optional<SavitzkyGolayFilter> sg, sg_derivative;
  if (smooth) sg.emplace(options.sg_window, options.sg_order, 0);
  if (dynamics && options.derivative == DerivativeMethod::kSavitzkyGolay) {
    sg_derivative.emplace(options.sg_window, options.sg_order, 1);
  }

  // Smoothing and derivatives, segment by segment (in parallel), into compact regression
  // arrays: the rows each segment contributes, one after the other.
  std::vector<Eigen::Index> offset(segments.size() + 1, 0);
  for (size_t s = 0; s < segments.size(); ++s) {
    const bool usable = segments[s].end - segments[s].begin + 1 >= needed;
    offset[s + 1] = offset[s] + (usable ? segments[s].rows : 0);
    if (usable) {
      ++summary->segments;
    } else {
      ++summary->segments_too_short;
    }
  }
  const Eigen::Index rows = offset.back();
  summary->rows_used = rows;
  if (summary->segments == 0) {
    Eigen::Index longest = 0;
    for (const auto& s : segments) longest = std::max(longest, s.end - s.begin + 1);
    throw InputError(fmt::format(
        "{}: no stretch between input jumps is as long as the filter needs ({} samples): {} segments, the longest "
        "{} samples; use a smaller --sg-window or a slower input",
        data.source, needed, segments.size(), longest));
  }
  auto t0 = Clock::now();
  Eigen::MatrixXd xs(rows, n), us(rows, U.cols()), ys(rows, targets);
  parallel_for(0, static_cast<std::int64_t>(segments.size()), [&](std::int64_t si) {
    const Segment& s = segments[static_cast<size_t>(si)];
    const Eigen::Index len = s.end - s.begin + 1, at = offset[static_cast<size_t>(si)];
    if (len < needed) return;
    Eigen::VectorXd xf(len), d(len);
    for (int c = 0; c < n; ++c) {
      const auto raw = data.X.col(c).segment(s.begin, len);
      if (smooth) {
        sg->Apply(raw, data.h, xf);
      } else {
        xf = raw;
      }
      xs.col(c).segment(at, s.rows) = xf.head(s.rows);
      if (!dynamics) continue;
      if (sg_derivative) {
        sg_derivative->Apply(raw, data.h, d);
      } else {
        CentralDifference(xf, data.h, d);
      }
      ys.col(c).segment(at, s.rows) = d.head(s.rows);
    }
    us.middleRows(at, s.rows) = U.middleRows(s.begin, s.rows);
    if (!dynamics) ys.middleRows(at, s.rows) = data.U.middleRows(s.begin, s.rows);
  });
  auto t1 = Clock::now();
  summary->seconds_smoothing = Seconds(t0, t1);

  Eigen::MatrixXd gamma;
  const auto names = library.Names();
  bool ok;
  if (options.stlsq.backend == LeastSquaresBackend::kReduced) {
    // [Theta | Y] streamed a block of rows at a time into triangular factors, one per thread over
    // contiguous row ranges, merged in order (so the result does not depend on scheduling).
    const int parts = rows >= 65536 ? std::max(1, ThreadCount()) : 1;
    std::vector<StreamingQr> qr(static_cast<size_t>(parts), StreamingQr(p + targets));
    parallel_for(0, parts, [&](std::int64_t part) {
      const Eigen::Index begin = rows * part / parts, end = rows * (part + 1) / parts;
      Eigen::MatrixXd block(options.block_rows, p + targets);
      for (Eigen::Index r = begin; r < end; r += options.block_rows) {
        const Eigen::Index nb = std::min<Eigen::Index>(options.block_rows, end - r);
        auto b = block.topRows(nb);
        library.EvaluateRows(xs, us, r, b.leftCols(p));
        b.rightCols(targets) = ys.middleRows(r, nb);
        qr[static_cast<size_t>(part)].AddRowsInPlace(b);
      }
    });
    for (int part = 1; part < parts; ++part) qr[0].Merge(qr[static_cast<size_t>(part)]);
    auto t2 = Clock::now();
    summary->seconds_library = Seconds(t1, t2);
    ok = StlsqReduced(options.stlsq, qr[0].R(), p, rows, &gamma, &summary->stlsq, names);
    summary->seconds_regression = Seconds(t2, Clock::now());
  } else if (options.stlsq.backend == LeastSquaresBackend::kDense) {
    const Eigen::MatrixXd theta = library.EvaluateDense(xs, us);
    auto t2 = Clock::now();
    summary->seconds_library = Seconds(t1, t2);
    ok = Stlsq(options.stlsq, theta, ys, &gamma, &summary->stlsq, names);
    summary->seconds_regression = Seconds(t2, Clock::now());
  } else {
    const Eigen::SparseMatrix<double> theta = library.EvaluateSparse(xs, us);
    auto t2 = Clock::now();
    summary->seconds_library = Seconds(t1, t2);
    ok = Stlsq(options.stlsq, theta, ys, &gamma, &summary->stlsq, names);
    summary->seconds_regression = Seconds(t2, Clock::now());
  }
  summary->ok = ok;
  if (!ok) {
    summary->message = fmt::format("{}: {}", data.source, summary->stlsq.message);
    return false;
  }
  summary->message = summary->stlsq.message;
  *model = SparseModel(dynamics ? SparseModel::Kind::kDynamics : SparseModel::Kind::kFeedbackLaw, library, data.inputs,
                       gamma);
  model->fit = {{"samples", m},
                {"rows", rows},
                {"sample_time", data.h},
                {"input_jumps", summary->input_jumps},
                {"segments", summary->segments},
                {"sweeps", summary->stlsq.sweeps},
                {"status", summary->stlsq.status == StlsqSummary::Status::kConverged ? "converged" : "max-sweeps"},
                {"condition_number", summary->stlsq.condition_number},
                {"residual_rms", std::vector<double>(summary->stlsq.residual_rms.data(),
                                                     summary->stlsq.residual_rms.data() + summary->stlsq.residual_rms.size())}};
  model->options = {{"library", options.library},
                    {"target", dynamics ? "dynamics" : "inputs"},
                    {"threshold", options.stlsq.threshold},
                    {"normalize_columns", options.stlsq.normalize_columns},
                    {"max_sweeps", options.stlsq.max_sweeps},
                    {"ridge", options.stlsq.ridge},
                    {"sg_window", options.sg_window},
                    {"sg_order", options.sg_order},
                    {"derivative", options.derivative == DerivativeMethod::kCentralDifference ? "central" : "savgol"},
                    {"split_at_input_jumps", options.split_at_input_jumps},
                    {"backend", ToString(options.stlsq.backend)}};
  return true;
}

Eigen::VectorXd SimulationRmse(const SparseModel& model, const IdentificationData& data, Eigen::MatrixXd* simulated) {
  if (model.states() != data.states) {
    throw InputError(fmt::format("{}: the model's states [{}] do not match the log's [{}]", data.source,
                                 fmt::join(model.states(), ", "), fmt::join(data.states, ", ")));
  }
  if (model.inputs() != data.inputs) {
    throw InputError(fmt::format("{}: the model's inputs [{}] do not match the log's [{}]", data.source,
                                 fmt::join(model.inputs(), ", "), fmt::join(data.inputs, ", ")));
  }
  Eigen::Index diverged = -1;
  Eigen::MatrixXd sim = model.Simulate(data.X.row(0).transpose(), data.U, data.h, 1, &diverged);
  Eigen::VectorXd rmse(data.X.cols());
  if (diverged >= 0) {
    rmse.setConstant(std::numeric_limits<double>::infinity());
  } else {
    rmse = ((sim - data.X).array().square().colwise().sum() / static_cast<double>(data.X.rows())).sqrt().transpose();
  }
  if (simulated) *simulated = std::move(sim);
  return rmse;
}

}  // namespace mfdc
