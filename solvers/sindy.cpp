#include "solvers/sindy.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cassert>
#include <cctype>
#include <chrono>
#include <cmath>
#include <deque>
#include <exception>
#include <optional>

#include "core/candidate_library.h"
#include "core/echo.h"
#include "core/error.h"
#include "core/input_jumps.h"
#include "core/parallel_for.h"
#include "core/savitzky_golay.h"
#include "solvers/least_squares.h"
#include "solvers/model_record.h"

namespace mfdc {

namespace {

PenalizedMethod ToPenalizedMethod(SparseOptimizer optimizer) {
  switch (optimizer) {
    case SparseOptimizer::kAdaptiveLasso: return PenalizedMethod::kAdaptiveLasso;
    case SparseOptimizer::kElasticNet: return PenalizedMethod::kElasticNet;
    case SparseOptimizer::kGroupLasso: return PenalizedMethod::kGroupLasso;
    default: return PenalizedMethod::kLasso;
  }
}

}  // namespace

bool IdentifyOptions::IsValid(std::string* error) const {
  if (sg_window != 0 && sg_window != 1 && (sg_window < 3 || sg_window % 2 == 0)) {
    return Refuse(error, fmt::format("IdentifyOptions::sg_window = {}: expected auto, 1 (no smoothing) or an odd number >= 3", sg_window));
  }
  if (sg_window == 0 && !sg_selection.IsValid(error)) return false;
  if (sg_window > 1 && (sg_order < 0 || sg_order >= sg_window)) {
    return Refuse(error, fmt::format("IdentifyOptions::sg_order = {}: expected 0 <= order < window ({})", sg_order, sg_window));
  }
  if (derivative == DerivativeMethod::kSavitzkyGolay && sg_window != 0 && (sg_window < 3 || sg_order < 1)) {
    return Refuse(error, fmt::format("IdentifyOptions::derivative savgol needs IdentifyOptions::sg_window auto or >= 3 and IdentifyOptions::sg_order >= 1 (have {} and {})", sg_window, sg_order));
  }
  if (!(jump_ratio > 1)) return Refuse(error, fmt::format("IdentifyOptions::jump_ratio = {}: expected > 1", jump_ratio));
  if (block_rows < 1) return Refuse(error, fmt::format("IdentifyOptions::block_rows = {}: expected >= 1", block_rows));
  if (!stlsq.IsValid(error)) return false;
  const bool reduced = stlsq.backend == LeastSquaresBackend::kReduced;
  const bool dynamics = target == RegressionTarget::kStateDerivatives;
  if (formulation == Formulation::kWeak) {
    if (!weak.IsValid(error)) return false;
    if (!dynamics) return Refuse(error, "IdentifyOptions::formulation weak identifies dynamics only (IdentifyOptions::target dynamics)");
    if (!reduced) return Refuse(error, fmt::format("IdentifyOptions::formulation weak works on the reduced factor; got StlsqOptions::backend {}", NameOf(stlsq.backend)));
  }
  if (optimizer != SparseOptimizer::kStlsq) {
    PenalizedOptions p = penalized;
    p.method = ToPenalizedMethod(optimizer);
    if (!p.IsValid(error)) return false;
    if (!reduced) {
      return Refuse(error, fmt::format("IdentifyOptions::optimizer {} works on the reduced factor; got StlsqOptions::backend {}", NameOf(optimizer),
                              NameOf(stlsq.backend)));
    }
  }
  if (alpha_path != 0 && alpha_path < 2) return Refuse(error, fmt::format("IdentifyOptions::alpha_path = {}: expected 0 (off) or >= 2", alpha_path));
  if (alpha_path != 0 && optimizer == SparseOptimizer::kStlsq) {
    return Refuse(error, "IdentifyOptions::alpha_path needs a penalized IdentifyOptions::optimizer (lasso, adaptive-lasso, elastic-net, group-lasso)");
  }
  if (use_ensemble) {
    if (!ensemble.IsValid(error)) return false;
    if (!reduced) return Refuse(error, fmt::format("IdentifyOptions::use_ensemble works on the reduced factor; got StlsqOptions::backend {}", NameOf(stlsq.backend)));
    if (alpha_path != 0) return Refuse(error, "IdentifyOptions::alpha_path and IdentifyOptions::use_ensemble cannot be combined");
  }
  if (refine) {
    if (!refinement.IsValid(error)) return false;
    if (!dynamics) return Refuse(error, "IdentifyOptions::refine refines dynamics only (IdentifyOptions::target dynamics)");
  }
  return true;
}

bool LooksLikeInput(const std::string& name) {
  if (name.empty()) return false;
  if (name[0] == 'u') return true;
  std::string base;
  for (const char c : name) base += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const size_t cut = base.find('_');
  if (cut != std::string::npos) base.erase(cut);
  while (!base.empty() && std::isdigit(static_cast<unsigned char>(base.back()))) base.pop_back();
  static const char* const kInputNames[] = {"force", "tau", "torque", "input", "control", "ctrl", "cmd", "command", "action"};
  for (const char* known : kInputNames)
    if (base == known) return true;
  return false;
}

std::string IdentificationColumns::Describe() const {
  std::string guessed;
  if (states_guessed || inputs_guessed) {
    guessed = fmt::format(" (guessed: {}{}{}; LogSelection::states and LogSelection::inputs set them)", inputs_guessed ? "inputs by name" : "",
                          states_guessed && inputs_guessed ? ", " : "", states_guessed ? "states are the other columns" : "");
  }
  return fmt::format("time {}, states [{}], inputs [{}]{}", time.empty() ? std::string("(none)") : fmt::format("'{}'", Echo(time)),
                     Echo(fmt::format("{}", fmt::join(states, ", ")), 400),
                     Echo(fmt::format("{}", fmt::join(inputs, ", ")), 400), guessed);
}

std::vector<std::string> IdentificationColumns::Warnings() const {
  std::vector<std::string> w;
  if (!unused.empty()) {
    w.push_back(fmt::format("column{} [{}] left out: neither the time, a state nor an input{}", unused.size() > 1 ? "s" : "",
                            Echo(fmt::format("{}", fmt::join(unused, ", ")), 400),
                            !states_guessed && inputs_guessed ? " (LogSelection::states without LogSelection::inputs; name inputs with LogSelection::inputs)"
                                                              : ""));
  }
  return w;
}

IdentificationColumns SelectIdentificationColumns(const std::string& path, const std::vector<std::string>& names,
                                                  Eigen::Index time_index, std::vector<std::string> states,
                                                  std::vector<std::string> inputs, bool default_inputs) {
  const std::string time = time_index >= 0 ? names[static_cast<size_t>(time_index)] : "";
  auto listed = [](const std::vector<std::string>& list, const std::string& n) {
    return std::find(list.begin(), list.end(), n) != list.end();
  };
  IdentificationColumns c;
  c.inputs_guessed = inputs.empty() && default_inputs;
  c.states_guessed = states.empty();
  if (c.inputs_guessed) {
    for (const auto& n : names)
      if (n != time && LooksLikeInput(n) && !listed(states, n)) inputs.push_back(n);
  }
  if (states.empty()) {
    for (const auto& n : names)
      if (n != time && !listed(inputs, n)) states.push_back(n);
  }
  if (states.empty()) throw InputError(fmt::format("{}: no state columns (columns: {})", path, fmt::join(names, ", ")));
  for (const auto& s : states) {
    if (s == time) throw InputError(fmt::format("{}: the time column '{}' cannot be a state", path, s));
    if (listed(inputs, s)) throw InputError(fmt::format("{}: column '{}' is named both a state and an input", path, Echo(s)));
  }
  for (const auto& s : states) c.state_columns.push_back(FindColumn(path, names, s));
  for (const auto& u : inputs) c.input_columns.push_back(FindColumn(path, names, u));
  for (const auto& n : names)
    if (n != time && !listed(states, n) && !listed(inputs, n)) c.unused.push_back(n);
  c.time = time;
  c.states = std::move(states);
  c.inputs = std::move(inputs);
  return c;
}

IdentificationData SelectIdentificationData(const Log& log, std::vector<std::string> states,
                                            std::vector<std::string> inputs, bool default_inputs, double t_end) {
  IdentificationColumns c =
      SelectIdentificationColumns(log.path, log.names, log.time_index, std::move(states), std::move(inputs), default_inputs);
  IdentificationData d;
  d.source = log.path;
  d.h = log.step;
  Eigen::Index rows = log.rows();
  if (t_end > 0 && log.time_index >= 0) {
    const auto t = log.Time();
    rows = 0;
    while (rows < t.size() && WithinTimeEnd(t[rows], t_end)) ++rows;
  }
  // One copy of just the rows needed (a log can be hundreds of megabytes).
  auto gather = [&](const std::vector<Eigen::Index>& columns) {
    Eigen::MatrixXd m(rows, static_cast<Eigen::Index>(columns.size()));
    for (size_t k = 0; k < columns.size(); ++k) m.col(static_cast<Eigen::Index>(k)) = log.values.col(columns[k]).head(rows);
    return m;
  };
  d.X = gather(c.state_columns);
  d.U = gather(c.input_columns);
  d.states = std::move(c.states);
  d.inputs = std::move(c.inputs);
  return d;
}

void CheckIdentificationData(const IdentifyOptions& options, const std::string& source, Eigen::Index samples,
                             double h, Eigen::Index num_inputs) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  if (!(h > 0)) throw InputError(fmt::format("{}: sample time must be > 0 (got {})", source, h));
  const int needed = std::max(options.sg_window, 3);
  if (samples < needed) {
    throw InputError(fmt::format("{}: {} samples, fewer than the {} the filter needs (IdentifyOptions::sg_window = {})", source, samples,
                                 needed, options.sg_window));
  }
  if (options.target == RegressionTarget::kInputs && num_inputs == 0) {
    throw InputError(fmt::format("{}: IdentifyOptions::target inputs needs at least one input column", source));
  }
}

// ---------------------------------------------------------------------------------------------
// IdentificationStream

namespace {

// The library of `spec` over a log's columns; a refusal (an unknown family, too many terms)
// names the log.
CandidateLibrary LogLibrary(const std::string& spec, const std::string& source, const std::vector<std::string>& states,
                            const std::vector<std::string>& inputs) {
  try {
    return CandidateLibrary::FromSpec(spec, states, inputs);
  } catch (const InputError& e) {
    throw InputError(fmt::format("{}: {}", source, e.what()));
  }
}

}  // namespace

namespace {

// Rows of one piece: regression rows [r0, r1) computed from samples [lo, hi] (hi inclusive),
// all global sample indices.
struct Piece {
  Eigen::Index r0, r1, lo, hi;
};

// Pieces are at most this long (bounded temporaries, parallel work in long segments), and are
// grouped into tasks of at least this many rows, each reduced to its own factor.
constexpr Eigen::Index kPieceRows = Eigen::Index{1} << 16;
constexpr Eigen::Index kTaskRows = Eigen::Index{1} << 15;

using ConstMatrixMap = Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>>;

}  // namespace

struct IdentificationStream::State {
  IdentifyOptions options;
  std::string source;
  double h = 0;
  std::vector<std::string> states, inputs;
  bool dynamics = true;
  Eigen::Index n = 0, k = 0;  // states and inputs of the data
  int p = 0, targets = 0;
  CandidateLibrary library;
  std::vector<std::string> names;
  std::optional<SavitzkyGolayFilter> sg, sg_derivative;
  Eigen::Index half = 0;    // M, 0 without smoothing
  Eigen::Index needed = 3;  // samples a segment needs
  std::optional<InputJumpDetector> detector;
  Eigen::VectorXd jump_floors;      // of the detector, for a new one at each stretch
  Eigen::Index detector_offset = 0; // sample of the detector's first sample
  std::deque<Eigen::Index> jumps;  // decided, not yet used to close a segment

  // Samples [held_begin, samples) not yet finished with.
  Eigen::MatrixXd held_x, held_u;
  Eigen::Index held_begin = 0;
  Eigen::Index samples = 0;
  Eigen::Index max_held = 0;
  Eigen::MatrixXd joined_x, joined_u;  // held samples followed by a new block

  Eigen::Index segment_begin = 0;  // B: first sample of the open segment
  Eigen::Index done = 0;           // regression rows of the open segment before this are planned
  std::vector<Piece> pieces;       // planned, not yet computed

  IdentifySummary summary;
  Eigen::Index segments_seen = 0, longest_segment = 0;
  StreamingQr qr{1};
  std::vector<Eigen::MatrixXd> gathered_x, gathered_u, gathered_y;  // dense and sparse backends
  // With jackknife_samples > 0, the rows' factors also per stretch of jackknife_samples samples
  // (chunk id = sample / jackknife_samples), in data order, for JackknifeStandardErrors.
  Eigen::Index jackknife_samples = 0;
  std::vector<std::pair<Eigen::Index, StreamingQr>> chunks;
  bool finished = false;

  // Rows are folded into one factor as they come; otherwise gathered (the dense and sparse
  // backends, and the ensemble, which cuts the rows into blocks once their number is known).
  bool reduced() const { return options.stlsq.backend == LeastSquaresBackend::kReduced && !options.use_ensemble; }

  // Ends the jump detector's data: its remaining switches join `jumps`, in the data's indices.
  void TakeDetectorJumps() {
    std::vector<Eigen::Index> found;
    detector->Finish(&found);
    for (Eigen::Index& j : found) j += detector_offset;
    summary.input_jumps += static_cast<Eigen::Index>(found.size());
    jumps.insert(jumps.end(), found.begin(), found.end());
  }

  // Processes the held samples (every row Plan(true) left) and lets them go.
  void ProcessHeld() {
    const Eigen::Index held = held_x.rows();
    const ConstMatrixMap x(held_x.data(), held, n, Eigen::OuterStride<>(std::max<Eigen::Index>(held, 1)));
    const ConstMatrixMap u(held_u.data(), held, k, Eigen::OuterStride<>(std::max<Eigen::Index>(held, 1)));
    Process(x, u, held_begin);
    held_x.resize(0, n);
    held_u.resize(0, k);
  }

  // Plans the pieces now computable; at the end of the data every remaining row.
  void Plan(bool end) {
    for (;;) {
      if (!jumps.empty()) {
        const Eigen::Index j = jumps.front();
        jumps.pop_front();
        CloseSegment(j, false);
        segment_begin = done = j;  // the sample at a switch starts the new segment
        continue;
      }
      if (end) {
        CloseSegment(samples - 1, true);
        return;
      }
      // No jump before `known`: the open segment reaches at least that sample.
      const Eigen::Index known =
          detector ? std::min(detector_offset + detector->decided(), samples - 1) : samples - 1;
      if (known - segment_begin + 1 >= needed) {
        // Row i is final once its smoothed neighbour i+1 is an interior value: i + 1 + M <= known.
        const Eigen::Index e = known - half;
        if (e > done) {
          AddPieces(done, e, known);
          done = e;
        }
      }
      return;
    }
  }

  // Segment [segment_begin, last] is complete; its rows end before `last`, or at it for the last
  // segment of the data (whose last sample has no successor to belong to).
  void CloseSegment(Eigen::Index last, bool final_segment) {
    const Eigen::Index length = last - segment_begin + 1;
    if (length <= 0) return;  // a stretch just ended: nothing open
    ++segments_seen;
    longest_segment = std::max(longest_segment, length);
    if (length < needed) {
      ++summary.segments_too_short;
      return;
    }
    ++summary.segments;
    const Eigen::Index rows_end = final_segment ? last + 1 : last;
    if (rows_end > done) AddPieces(done, rows_end, last);
    done = rows_end;
  }

  // Pieces for rows [r0, r1) of the open segment, whose samples are known up to `limit` (its last
  // sample, or as far as it is known to reach).
  void AddPieces(Eigen::Index r0, Eigen::Index r1, Eigen::Index limit) {
    const Eigen::Index count = (r1 - r0 + kPieceRows - 1) / kPieceRows;
    for (Eigen::Index i = 0; i < count; ++i) {
      const Eigen::Index a = r0 + (r1 - r0) * i / count, b = r0 + (r1 - r0) * (i + 1) / count;
      // M + 1 samples on each side: the smoothed values at a-1 .. b are then interior values (or
      // the segment's own edge values), and so are the differences at a .. b-1.
      Eigen::Index lo = std::max(segment_begin, a - 1 - half);
      Eigen::Index hi = std::min(limit, b + half);
      if (hi - lo + 1 < needed) {  // a short piece at an end of the segment: widen to a full window
        hi = std::min(limit, lo + needed - 1);
        lo = std::max(segment_begin, hi - needed + 1);
      }
      pieces.push_back({a, b, lo, hi});
      summary.rows_used += b - a;
    }
  }

  // Computes the planned pieces from the samples in X, U (rows from sample `base`).
  void Process(const ConstMatrixMap& X, const ConstMatrixMap& U, Eigen::Index base) {
    if (pieces.empty()) return;
    using Clock = std::chrono::steady_clock;
    const auto start = Clock::now();
    // Tasks: runs of whole pieces of at least kTaskRows rows, each with its own factor, merged
    // in data order afterwards, so the result does not depend on the thread count.
    std::vector<size_t> task_begin{0};
    Eigen::Index rows = 0;
    for (size_t i = 0; i < pieces.size(); ++i) {
      rows += pieces[i].r1 - pieces[i].r0;
      if (rows >= kTaskRows && i + 1 < pieces.size()) {
        task_begin.push_back(i + 1);
        rows = 0;
      }
    }
    task_begin.push_back(pieces.size());
    const auto tasks = static_cast<std::int64_t>(task_begin.size() - 1);
    struct TaskResult {
      StreamingQr qr{1};
      std::vector<std::pair<Eigen::Index, StreamingQr>> chunks;  // jackknife_samples > 0
      Eigen::MatrixXd xs, us, ys;
      double seconds_smoothing = 0, seconds_library = 0;
      std::exception_ptr failure;
    };
    std::vector<TaskResult> results(static_cast<size_t>(tasks));
    const Eigen::Index ku = dynamics ? k : 0;
    parallel_for(0, tasks, [&](std::int64_t t) {
      TaskResult& result = results[static_cast<size_t>(t)];
      try {
        const size_t first = task_begin[static_cast<size_t>(t)], last = task_begin[static_cast<size_t>(t) + 1];
        Eigen::Index task_rows = 0;
        for (size_t i = first; i < last; ++i) task_rows += pieces[i].r1 - pieces[i].r0;
        const int c = p + targets;
        if (reduced()) {
          result.qr = StreamingQr(c);
        } else {
          result.xs.resize(task_rows, n);
          result.us.resize(task_rows, ku);
          result.ys.resize(task_rows, targets);
        }
        Eigen::MatrixXd block(options.block_rows, c);
        Eigen::Index filled = 0, at = 0;
        Eigen::Index block_chunk = -1;
        // The filled rows of `block` into the task's factor, or into their chunk's.
        auto fold_block = [&] {
          auto part = block.topRows(filled);
          if (jackknife_samples > 0) {
            if (result.chunks.empty() || result.chunks.back().first != block_chunk) result.chunks.emplace_back(block_chunk, StreamingQr(c));
            result.chunks.back().second.AddRowsInPlace(part);
          } else {
            result.qr.AddRowsInPlace(part);
          }
          filled = 0;
        };
        Eigen::MatrixXd xs, us, ys;
        Eigen::VectorXd xf, d;
        for (size_t i = first; i < last; ++i) {
          const Piece& piece = pieces[i];
          const auto t0 = Clock::now();
          const Eigen::Index len = piece.hi - piece.lo + 1, rows = piece.r1 - piece.r0, off = piece.r0 - piece.lo;
          xs.resize(rows, n);
          ys.resize(rows, targets);
          xf.resize(len);
          d.resize(len);
          for (Eigen::Index col = 0; col < n; ++col) {
            const auto raw = X.col(col).segment(piece.lo - base, len);
            if (sg) {
              sg->Apply(raw, h, xf);
            } else {
              xf = raw;
            }
            xs.col(col) = xf.segment(off, rows);
            if (!dynamics) continue;
            if (sg_derivative) {
              sg_derivative->Apply(raw, h, d);
            } else {
              CentralDifference(xf, h, d);
            }
            ys.col(col) = d.segment(off, rows);
          }
          const auto inputs_now = U.middleRows(piece.r0 - base, rows);
          us = dynamics ? Eigen::MatrixXd(inputs_now) : Eigen::MatrixXd(rows, 0);
          if (!dynamics) ys = inputs_now;
          const auto t1 = Clock::now();
          if (reduced()) {
            for (Eigen::Index r = 0; r < rows;) {
              Eigen::Index nb = std::min<Eigen::Index>(options.block_rows - filled, rows - r);
              if (jackknife_samples > 0) {  // a block of rows stays within one chunk
                const Eigen::Index sample = piece.r0 + r, id = sample / jackknife_samples;
                if (filled > 0 && id != block_chunk) fold_block();
                block_chunk = id;
                nb = std::min({options.block_rows - filled, rows - r, (id + 1) * jackknife_samples - sample});
              }
              auto b = block.middleRows(filled, nb);
              library.EvaluateRows(xs, us, r, b.leftCols(p));
              b.rightCols(targets) = ys.middleRows(r, nb);
              filled += nb;
              r += nb;
              if (filled == options.block_rows) fold_block();
            }
          } else {
            result.xs.middleRows(at, rows) = xs;
            result.us.middleRows(at, rows) = us;
            result.ys.middleRows(at, rows) = ys;
            at += rows;
          }
          result.seconds_smoothing += std::chrono::duration<double>(t1 - t0).count();
          result.seconds_library += std::chrono::duration<double>(Clock::now() - t1).count();
        }
        if (filled > 0) fold_block();
        for (auto& [id, factor] : result.chunks) result.qr.Merge(factor);
      } catch (...) {
        result.failure = std::current_exception();
      }
    }, /*dynamic=*/true);
    double smoothing = 0, library_seconds = 0;
    for (TaskResult& result : results) {
      if (result.failure) std::rethrow_exception(result.failure);
      if (reduced()) {
        qr.Merge(result.qr);
        for (auto& [id, factor] : result.chunks) {
          if (!chunks.empty() && chunks.back().first == id) {
            chunks.back().second.Merge(factor);
          } else {
            chunks.emplace_back(id, std::move(factor));
          }
        }
      } else {
        gathered_x.push_back(std::move(result.xs));
        gathered_u.push_back(std::move(result.us));
        gathered_y.push_back(std::move(result.ys));
      }
      smoothing += result.seconds_smoothing;
      library_seconds += result.seconds_library;
    }
    pieces.clear();
    // Wall time, shared between the two stages in proportion to the time the tasks spent in each.
    const double wall = std::chrono::duration<double>(Clock::now() - start).count();
    const double share = smoothing + library_seconds > 0 ? smoothing / (smoothing + library_seconds) : 0.5;
    summary.seconds_smoothing += wall * share;
    summary.seconds_library += wall * (1 - share);
  }

  // Keeps the samples the open segment's later pieces can need: from M + 1 before its first
  // unplanned row (less at the segment's start), widened for the short-piece case above.
  void Hold(const ConstMatrixMap& X, const ConstMatrixMap& U, Eigen::Index base) {
    const Eigen::Index keep_from = std::max(segment_begin, done - needed - half - 1);
    const Eigen::Index first = std::max(keep_from, base);
    const Eigen::Index count = samples - first;
    Eigen::MatrixXd x = X.bottomRows(count), u = U.bottomRows(count);
    held_x.swap(x);
    held_u.swap(u);
    held_begin = first;
  }
};

IdentificationStream::IdentificationStream(const IdentifyOptions& options, std::string source, double h,
                                           std::vector<std::string> states, std::vector<std::string> inputs,
                                           const Eigen::Ref<const Eigen::VectorXd>& input_max_abs)
    : s_(std::make_unique<State>()) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  if (!(h > 0)) throw InputError(fmt::format("{}: sample time must be > 0 (got {})", source, h));
  // Identify and IdentifyCsvLogStreaming resolve or refuse these before streaming.
  if (options.sg_window == 0) {
    throw InputError(fmt::format("{}: the automatic Savitzky-Golay window must be chosen before streaming "
                                 "(ResolveSavitzkyGolay)", source));
  }
  if (options.formulation != Formulation::kStrong || options.refine) {
    throw InputError(fmt::format("{}: the stream forms the strong regression only (no weak form, no refinement)", source));
  }
  State& s = *s_;
  s.options = options;
  s.source = std::move(source);
  s.h = h;
  s.dynamics = options.target == RegressionTarget::kStateDerivatives;
  s.n = static_cast<Eigen::Index>(states.size());
  s.k = static_cast<Eigen::Index>(inputs.size());
  if (!s.dynamics && s.k == 0) throw InputError(fmt::format("{}: IdentifyOptions::target inputs needs at least one input column", s.source));
  // Theta(X, U) for the dynamics, Theta(X) (eq. 12) for a feedback law.
  s.library = LogLibrary(options.library, s.source, states, s.dynamics ? inputs : std::vector<std::string>{});
  s.p = s.library.size();
  s.targets = static_cast<int>(s.dynamics ? s.n : s.k);
  s.names = s.library.Names();
  s.states = std::move(states);
  s.inputs = std::move(inputs);
  if (options.sg_window > 1) {
    s.sg.emplace(options.sg_window, options.sg_order, 0);
    s.half = options.sg_window / 2;
  }
  if (s.dynamics && options.derivative == DerivativeMethod::kSavitzkyGolay) {
    s.sg_derivative.emplace(options.sg_window, options.sg_order, 1);
  }
  s.needed = std::max(options.sg_window, 3);
  if (s.dynamics && options.split_at_input_jumps && s.k > 0) {
    assert(input_max_abs.size() == s.k);
    Eigen::VectorXd floors(s.k);
    for (Eigen::Index c = 0; c < s.k; ++c) floors[c] = InputJumpFloor(input_max_abs[c]);
    s.jump_floors = floors;
    s.detector.emplace(std::move(floors), options.jump_ratio);
  }
  if (s.reduced()) s.qr = StreamingQr(s.p + s.targets);
  s.held_x.resize(0, s.n);
  s.held_u.resize(0, s.k);
}

IdentificationStream::~IdentificationStream() = default;

namespace {

// Whether the regression's rows are to be factored in stretches for the block-jackknife errors:
// the STLSQ optimizer without an ensemble (whose bagging has blocks of its own), with the
// significance guard on, on a library small enough.
bool WantsJackknife(const IdentifyOptions& options, int p) {
  return options.optimizer == SparseOptimizer::kStlsq && !options.use_ensemble && options.stlsq.keep_significant_t > 0 &&
         p <= kMaxJackknifeTerms;
}

// The model's standard errors from the leave-one-stretch-out factors, when the jackknife has them.
void UseJackknifeErrors(const std::vector<StreamingQr>& without_each, int p, const Eigen::MatrixXd& gamma,
                        IdentifySummary* summary) {
  if (without_each.empty()) return;
  Eigen::MatrixXd jackknife = JackknifeStandardErrors(without_each, p, gamma);
  if (jackknife.size() == 0) return;
  summary->standard_errors = std::move(jackknife);
  summary->standard_errors_kind = "block-jackknife";
}

}  // namespace

void IdentificationStream::ExpectSamples(Eigen::Index total) {
  const State& s = *s_;
  const bool wanted = s.reduced() && WantsJackknife(s.options, s.p);
  if (wanted && total >= 3 * kJackknifeBlocks && s.samples == 0) s_->jackknife_samples = (total + kJackknifeBlocks - 1) / kJackknifeBlocks;
}

Eigen::Index IdentificationStream::samples() const { return s_->samples; }
Eigen::Index IdentificationStream::max_held_samples() const { return s_->max_held; }

void IdentificationStream::Append(const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& U) {
  State& s = *s_;
  assert(!s.finished);
  if (X.cols() != s.n || U.cols() != s.k || X.rows() != U.rows()) {
    throw InputError(fmt::format("{}: a block of {} x {} states and {} x {} inputs, expected {} states and {} inputs",
                                 s.source, X.rows(), X.cols(), U.rows(), U.cols(), s.n, s.k));
  }
  if (X.rows() == 0) return;
  // The samples to work on: the held ones followed by the block, or the block alone (no copy).
  const double* xd = X.data();
  const double* ud = U.data();
  Eigen::Index xs = X.outerStride(), us = U.outerStride(), base = s.samples, rows = X.rows();
  if (s.held_x.rows() > 0) {
    const Eigen::Index held = s.held_x.rows();
    s.joined_x.resize(held + rows, s.n);
    s.joined_u.resize(held + rows, s.k);
    s.joined_x.topRows(held) = s.held_x;
    s.joined_x.bottomRows(rows) = X;
    s.joined_u.topRows(held) = s.held_u;
    s.joined_u.bottomRows(rows) = U;
    xd = s.joined_x.data();
    ud = s.joined_u.data();
    xs = us = held + rows;
    base = s.held_begin;
    rows += held;
  }
  const ConstMatrixMap x(xd, rows, s.n, Eigen::OuterStride<>(std::max<Eigen::Index>(xs, 1)));
  const ConstMatrixMap u(ud, rows, s.k, Eigen::OuterStride<>(std::max<Eigen::Index>(us, 1)));
  s.samples += X.rows();
  s.max_held = std::max(s.max_held, rows);
  if (s.detector) {
    std::vector<Eigen::Index> found;
    s.detector->Append(U, &found);
    for (Eigen::Index& j : found) j += s.detector_offset;
    s.summary.input_jumps += static_cast<Eigen::Index>(found.size());
    s.jumps.insert(s.jumps.end(), found.begin(), found.end());
  }
  s.Plan(false);
  s.Process(x, u, base);
  s.Hold(x, u, base);
}

void IdentificationStream::EndStretch() {
  State& s = *s_;
  assert(!s.finished);
  if (s.samples == s.segment_begin) return;
  if (s.detector) {
    s.TakeDetectorJumps();
    s.detector.emplace(s.jump_floors, s.options.jump_ratio);
    s.detector_offset = s.samples;
  }
  s.Plan(true);
  s.ProcessHeld();
  s.held_begin = s.samples;
  s.segment_begin = s.done = s.samples;
}

namespace {

// The chosen optimizer (with its path or ensemble) on the factor R of [Theta | Y] over `rows`
// rows; `blocks` holds the row-block factors when the ensemble is on. Writes Gamma and the
// optimizer's part of the summary (message, residual rms); false with the reason otherwise.
bool Regress(const IdentifyOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& R, int p, Eigen::Index rows,
             const RowBlockFactors* blocks, const std::vector<std::string>& names, Eigen::MatrixXd* gamma,
             IdentifySummary* summary) {
  PenalizedOptions penalized = options.penalized;
  penalized.method = ToPenalizedMethod(options.optimizer);
  const bool stlsq = options.optimizer == SparseOptimizer::kStlsq;
  if (options.use_ensemble) {
    ReducedOptimizer fit = stlsq ? MakeStlsqOptimizer(options.stlsq)
                                 : ReducedOptimizer([penalized](const Eigen::Ref<const Eigen::MatrixXd>& r, int pp,
                                                                Eigen::Index m, Eigen::MatrixXd* g, std::string* message) {
                                     PenalizedSummary ps;
                                     const bool ok = PenalizedRegressionReduced(penalized, r, pp, m, g, &ps);
                                     if (!ok && message) *message = ps.message;
                                     return ok;
                                   });
    const bool ok = FitEnsemble(options.ensemble, *blocks, p, fit, gamma, &summary->ensemble);
    summary->message = summary->ensemble.message;
    return ok;
  }
  if (stlsq) {
    const bool ok = StlsqReduced(options.stlsq, R, p, rows, gamma, &summary->stlsq, names, summary->full_standard_errors);
    summary->message = summary->stlsq.message;
    return ok;
  }
  if (options.alpha_path >= 2) {
    const bool ok = PenalizedPath(penalized, R, p, rows, options.alpha_path, &summary->path, names);
    summary->message = summary->path.message;
    if (ok) *gamma = summary->path.best_gamma;
    return ok;
  }
  const bool ok = PenalizedRegressionReduced(penalized, R, p, rows, gamma, &summary->penalized, names);
  summary->message = summary->penalized.message;
  return ok;
}

// The whole library's least-squares residual per target, read off the factor R of [Theta | Y]:
// rows p .. p+k of column p+k are what no combination of Theta's columns reaches; and, where its
// block-jackknife errors were found, that fit's coefficients.
void FullFitResiduals(const Eigen::Ref<const Eigen::MatrixXd>& R, int p, Eigen::Index rows, IdentifySummary* summary) {
  const auto n = static_cast<int>(R.cols()) - p;
  const double scale = 1.0 / std::sqrt(static_cast<double>(std::max<Eigen::Index>(rows, 1)));
  if (summary->full_standard_errors.rows() == p) {  // the errors came from the row blocks
    LeastSquaresStandardErrors(R, p, rows, Eigen::MatrixXd::Ones(p, n), &summary->full_coefficients);
    summary->term_rms = R.leftCols(p).colwise().norm().transpose() * scale;
  }
  summary->full_residual_rms.resize(n);
  summary->target_rms.resize(n);
  for (int k = 0; k < n; ++k) {
    summary->full_residual_rms[k] = R.col(p + k).segment(p, k + 1).norm() * scale;
    summary->target_rms[k] = R.col(p + k).head(p + k + 1).norm() * scale;
  }
}

// The model from Gamma, its warnings, and its record.
void BuildModel(const IdentifyOptions& options, bool dynamics, const CandidateLibrary& library,
                const std::vector<std::string>& inputs, const Eigen::MatrixXd& gamma, IdentifySummary* summary,
                SparseModel* model) {
  *model = SparseModel(dynamics ? SparseModel::Kind::kDynamics : SparseModel::Kind::kFeedbackLaw, library, inputs,
                       gamma);
  summary->warnings = IdentifyWarnings(options, *model, *summary);
  RecordIdentification(options, *summary, model);
}

}  // namespace

bool IdentificationStream::Finish(SparseModel* model, IdentifySummary* summary) {
  State& s = *s_;
  assert(!s.finished);
  s.finished = true;
  const Eigen::Index m = s.samples;
  CheckIdentificationData(s.options, s.source, m, s.h, s.k);
  if (s.detector) s.TakeDetectorJumps();
  s.Plan(true);
  if (s.summary.segments == 0) {
    throw InputError(fmt::format(
        "{}: no stretch between input jumps is as long as the filter needs ({} samples): {} segments, the longest "
        "{} samples; use a smaller IdentifyOptions::sg_window or a slower input",
        s.source, s.needed, s.segments_seen, s.longest_segment));
  }
  s.ProcessHeld();

  *summary = s.summary;
  summary->samples = m;
  const Eigen::Index rows = summary->rows_used;
  const bool dynamics = s.dynamics;
  using Clock = std::chrono::steady_clock;
  auto t0 = Clock::now();
  Eigen::MatrixXd gamma;
  bool ok;
  Eigen::MatrixXd R;  // factor of [Theta | Y], for the errors and residuals of any backend
  std::vector<StreamingQr> without_each;  // the rows' factors without each stretch of samples, or none
  if (s.reduced()) {
    if (s.jackknife_samples > 0) {
      std::vector<StreamingQr> stretches;
      for (auto& [id, factor] : s.chunks) stretches.push_back(std::move(factor));
      s.chunks.clear();
      without_each = LeaveOneOutFactors(stretches);
      summary->full_standard_errors = JackknifeStandardErrors(without_each, s.p, Eigen::MatrixXd::Ones(s.p, s.targets));
    }
    ok = Regress(s.options, s.qr.R(), s.p, rows, nullptr, s.names, &gamma, summary);
    R = s.qr.R();
  } else {
    auto concat = [&](std::vector<Eigen::MatrixXd>& parts, Eigen::Index cols) {
      Eigen::MatrixXd all(rows, cols);
      Eigen::Index at = 0;
      for (auto& part : parts) {
        all.middleRows(at, part.rows()) = part;
        at += part.rows();
        part.resize(0, 0);
      }
      return all;
    };
    const Eigen::MatrixXd xs = concat(s.gathered_x, s.n);
    const Eigen::MatrixXd us = concat(s.gathered_u, dynamics ? s.k : 0);
    const Eigen::MatrixXd ys = concat(s.gathered_y, s.targets);
    // Folds the library rows [Theta | Y] into `sink` (StreamingQr or RowBlockFactors) a block at a time.
    auto fold = [&](auto& sink) {
      Eigen::MatrixXd block(s.options.block_rows, s.p + s.targets);
      for (Eigen::Index r = 0; r < rows; r += s.options.block_rows) {
        const Eigen::Index nb = std::min<Eigen::Index>(s.options.block_rows, rows - r);
        auto b = block.topRows(nb);
        s.library.EvaluateRows(xs, us, r, b.leftCols(s.p));
        b.rightCols(s.targets) = ys.middleRows(r, nb);
        sink.AddRows(b);
      }
    };
    const auto t1 = Clock::now();
    if (s.options.use_ensemble) {
      RowBlockFactors blocks(s.p + s.targets, std::max(1, s.options.ensemble.blocks), rows);
      fold(blocks);
      R = blocks.Full().R();
      t0 = Clock::now();
      summary->seconds_library += std::chrono::duration<double>(t0 - t1).count();
      ok = Regress(s.options, R, s.p, rows, &blocks, s.names, &gamma, summary);
    } else {
      StreamingQr qr(s.p + s.targets);
      fold(qr);
      R = qr.R();
      if (s.options.stlsq.backend == LeastSquaresBackend::kDense) {
        const Eigen::MatrixXd theta = s.library.EvaluateDense(xs, us);
        t0 = Clock::now();
        summary->seconds_library += std::chrono::duration<double>(t0 - t1).count();
        ok = Stlsq(s.options.stlsq, theta, ys, &gamma, &summary->stlsq, s.names);
      } else {
        const Eigen::SparseMatrix<double> theta = s.library.EvaluateSparse(xs, us);
        t0 = Clock::now();
        summary->seconds_library += std::chrono::duration<double>(t0 - t1).count();
        ok = Stlsq(s.options.stlsq, theta, ys, &gamma, &summary->stlsq, s.names);
      }
      summary->message = summary->stlsq.message;
    }
  }
  summary->seconds_regression = std::chrono::duration<double>(Clock::now() - t0).count();
  summary->status = ok ? IdentifySummary::Status::kIdentified : IdentifySummary::Status::kFailed;
  if (!ok) {
    summary->message = fmt::format("{}: {}", s.source, summary->message);
    return false;
  }
  summary->sg_window = s.options.sg_window;
  summary->sg_order = s.options.sg_order;
  summary->residual_rms = ResidualRms(R, s.p, rows, gamma);
  summary->standard_errors = LeastSquaresStandardErrors(R, s.p, rows, gamma);
  UseJackknifeErrors(without_each, s.p, gamma, summary);
  FullFitResiduals(R, s.p, rows, summary);
  summary->sample_time = s.h;
  BuildModel(s.options, dynamics, s.library, s.inputs, gamma, summary, model);
  return true;
}

void ResolveSavitzkyGolay(IdentifyOptions* options, const Eigen::Ref<const Eigen::MatrixXd>& X,
                          const Eigen::Ref<const Eigen::MatrixXd>& U, SavitzkyGolaySelection* selection,
                          const std::vector<Eigen::Index>& stretch_starts) {
  if (options->sg_window != 0) return;
  SavitzkyGolaySelectionOptions o = options->sg_selection;
  if (options->split_at_input_jumps && U.cols() > 0 && o.segment_starts.empty()) {
    o.segment_starts = FindInputJumps(U.topRows(std::min<Eigen::Index>(U.rows(), kSavitzkyGolaySelectionRows)),
                                      options->jump_ratio);
  }
  if (!stretch_starts.empty()) {
    o.segment_starts.insert(o.segment_starts.end(), stretch_starts.begin(), stretch_starts.end());
    std::sort(o.segment_starts.begin(), o.segment_starts.end());
    o.segment_starts.erase(std::unique(o.segment_starts.begin(), o.segment_starts.end()), o.segment_starts.end());
  }
  const Eigen::Index rows = std::min<Eigen::Index>(X.rows(), kSavitzkyGolaySelectionRows);
  if (!o.segment_starts.empty()) {
    std::erase_if(o.segment_starts, [&](Eigen::Index j) { return j >= rows; });
  }
  o.choose_derivative = options->derivative == DerivativeMethod::kAuto;
  o.regression_rows = X.rows();
  *selection = SelectSavitzkyGolay(X.topRows(rows), o);
  options->sg_window = selection->window;
  options->sg_order = selection->order;
  if (options->derivative == DerivativeMethod::kAuto) {
    options->derivative = selection->polynomial_derivative ? DerivativeMethod::kSavitzkyGolay : DerivativeMethod::kCentralDifference;
  }
  // The derivative of the fitted polynomial needs order >= 1.
  if (options->derivative == DerivativeMethod::kSavitzkyGolay) options->sg_order = std::max(options->sg_order, 1);
}

bool Identify(const IdentifyOptions& given, const IdentificationData& data, SparseModel* model,
              IdentifySummary* summary) {
  using Clock = std::chrono::steady_clock;
  *summary = IdentifySummary{};
  std::string error;
  if (!given.IsValid(&error)) throw InputError(error);
  const Eigen::Index m = data.X.rows();
  if (data.U.rows() != m) {
    throw InputError(fmt::format("{}: {} state samples but {} input samples", data.source, m, data.U.rows()));
  }
  IdentifyOptions options = given;
  SavitzkyGolaySelection selection;
  const InputHold input_hold = ResolveInputHold(options.input_hold, data.U);
  options.weak.zero_order_hold = input_hold == InputHold::kZeroOrderHold;
  options.refinement.input_hold = input_hold;
  if (options.formulation == Formulation::kStrong) {
    if (m < 3) throw InputError(fmt::format("{}: {} samples, too few to choose a Savitzky-Golay window", data.source, m));
    CheckIdentificationData(options, data.source, m, data.h, data.U.cols());
  }
  // The library against the samples before any smoothing or factoring: a log with more library
  // terms than samples (a wide one) has no model, and the work to find that out grows with p^2 m.
  const bool dynamics = options.target == RegressionTarget::kStateDerivatives;
  const int p = LogLibrary(options.library, data.source, data.states, dynamics ? data.inputs : std::vector<std::string>{}).size();
  if (m < p) {
    summary->message = fmt::format("{}: only {} usable samples for {} library terms", data.source, m, p);
    return false;
  }
  if (options.formulation == Formulation::kStrong && options.sg_window == 0) {
    const auto t0 = Clock::now();
    ResolveSavitzkyGolay(&options, data.X, data.U, &selection, data.stretch_starts);
    summary->seconds_smoothing += std::chrono::duration<double>(Clock::now() - t0).count();
  }
  if (options.formulation == Formulation::kStrong) {
    CheckIdentificationData(options, data.source, m, data.h, data.U.cols());
    Eigen::VectorXd max_abs(data.U.cols());
    for (Eigen::Index c = 0; c < data.U.cols(); ++c) max_abs[c] = data.U.col(c).cwiseAbs().maxCoeff();
    IdentifyOptions streamed = options;
    streamed.refine = false;  // done below, on the data the stream does not keep
    IdentificationStream stream(streamed, data.source, data.h, data.states, data.inputs, max_abs);
    stream.ExpectSamples(data.X.rows());
    // Each stretch (a log, or the samples between gaps) its own segments.
    bool first = true;
    for (const auto& [begin, end] : data.Stretches()) {
      if (!first) stream.EndStretch();
      first = false;
      stream.Append(data.X.middleRows(begin, end - begin), data.U.middleRows(begin, end - begin));
    }
    const double selecting = summary->seconds_smoothing;
    if (!stream.Finish(model, summary)) return false;
    summary->seconds_smoothing += selecting;
    summary->sg_selection = std::move(selection);
    summary->sg_automatic = given.sg_window == 0;
  } else {
    // Weak form: the rows are windows of the whole data (solvers/weak_form.h); no smoothing and no
    // cut at input jumps (the integrals do not differentiate the data).
    if (!(data.h > 0)) throw InputError(fmt::format("{}: sample time must be > 0 (got {})", data.source, data.h));
    const CandidateLibrary library = LogLibrary(options.library, data.source, data.states, data.inputs);
    const int p = library.size();
    const auto n = static_cast<int>(data.X.cols());
    summary->samples = m;
    const auto t0 = Clock::now();
    Eigen::MatrixXd rows;
    if (data.stretch_starts.empty()) {
      rows = WeakFormRows(options.weak, library, data.X, data.U, data.h, &summary->weak);
      summary->segments = 1;
    } else {
      // Windows inside each stretch, all of the size resolved for the whole data; a stretch
      // shorter than one window gives none.
      WeakFormOptions weak = options.weak;
      weak.window = weak.ResolvedWindow(m);
      weak.stride = weak.ResolvedStride(m);
      std::vector<Eigen::MatrixXd> parts;
      Eigen::Index total = 0;
      for (const auto& [at, end] : data.Stretches()) {
        if (end - at >= weak.window) {
          WeakFormSummary part;
          parts.push_back(WeakFormRows(weak, library, data.X.middleRows(at, end - at), data.U.middleRows(at, end - at),
                                       data.h, &part));
          total += parts.back().rows();
          summary->weak.windows += part.windows;
          summary->weak.samples_used += part.samples_used;
          summary->weak.input_switches += part.input_switches;
          summary->weak.window = part.window;
          summary->weak.stride = part.stride;
          summary->weak.test_order = part.test_order;
          summary->weak.window_seconds = part.window_seconds;
          ++summary->segments;
        } else {
          ++summary->segments_too_short;
        }
      }
      summary->weak.samples = m;
      rows.resize(total, p + n);
      Eigen::Index r = 0;
      for (const auto& part : parts) {
        rows.middleRows(r, part.rows()) = part;
        r += part.rows();
      }
      if (total < p) {
        summary->weak.status = WeakFormSummary::Status::kTooFewWindows;
        summary->weak.message = fmt::format("{} weak-form windows inside the {} stretches, fewer than the {} library terms",
                                            total, data.stretch_starts.size() + 1, p);
      }
    }
    summary->rows_used = rows.rows();
    const auto t1 = Clock::now();
    summary->seconds_library = std::chrono::duration<double>(t1 - t0).count();
    if (!summary->weak.ok()) {
      summary->message = fmt::format("{}: {}", data.source, summary->weak.message);
      return false;
    }
    Eigen::MatrixXd gamma;
    Eigen::MatrixXd R;
    bool ok;
    std::vector<StreamingQr> without_each;  // the windows' factors without each stretch, or none
    if (options.use_ensemble) {
      RowBlockFactors blocks(p + n, std::max(1, options.ensemble.blocks), rows.rows());
      blocks.AddRows(rows);
      R = blocks.Full().R();
      ok = Regress(options, R, p, rows.rows(), &blocks, library.Names(), &gamma, summary);
    } else if (WantsJackknife(options, p) && rows.rows() >= 3 * kJackknifeBlocks) {
      // The windows in 20 contiguous stretches, for the significance guard and the errors.
      const RowBlockFactors blocks = MakeRowBlockFactors(rows, kJackknifeBlocks);
      std::vector<StreamingQr> stretches;
      for (int b = 0; b < blocks.blocks(); ++b) stretches.push_back(blocks.block(b));
      without_each = LeaveOneOutFactors(stretches);
      R = blocks.Full().R();
      summary->full_standard_errors = JackknifeStandardErrors(without_each, p, Eigen::MatrixXd::Ones(p, n));
      ok = Regress(options, R, p, rows.rows(), nullptr, library.Names(), &gamma, summary);
    } else {
      StreamingQr qr(p + n);
      qr.AddRows(rows);
      R = qr.R();
      ok = Regress(options, R, p, rows.rows(), nullptr, library.Names(), &gamma, summary);
    }
    summary->seconds_regression = std::chrono::duration<double>(Clock::now() - t1).count();
    summary->status = ok ? IdentifySummary::Status::kIdentified : IdentifySummary::Status::kFailed;
    if (!ok) {
      summary->message = fmt::format("{}: {}", data.source, summary->message);
      return false;
    }
    summary->residual_rms = ResidualRms(R, p, rows.rows(), gamma);
    summary->standard_errors = LeastSquaresStandardErrors(R, p, rows.rows(), gamma);
    UseJackknifeErrors(without_each, p, gamma, summary);
    FullFitResiduals(R, p, rows.rows(), summary);
    summary->sample_time = data.h;
    BuildModel(options, true, library, data.inputs, gamma, summary, model);
  }
  if (options.refine) {
    const bool ok = RefineTrajectory(options.refinement, data, model, &summary->refinement);
    summary->seconds_refinement = summary->refinement.seconds;
    if (!ok) {
      summary->status = IdentifySummary::Status::kFailed;
      summary->message = fmt::format("{}: trajectory refinement: {}", data.source, summary->refinement.message);
      return false;
    }
    const auto& r = summary->refinement;
    if (r.kept_start) {
      summary->warnings.push_back(r.warning);  // the start's coefficients, and their errors, stand
    } else {
      summary->standard_errors = r.standard_errors;  // the regression's no longer describe these coefficients
      summary->standard_errors_kind = r.standard_errors.size() > 0 ? "output-error" : "unavailable";
    }
  }
  summary->input_hold = input_hold;
  RecordIdentification(options, *summary, model);
  return true;
}

std::vector<std::string> IdentifyWarnings(const IdentifyOptions& options, const SparseModel& model,
                                          const IdentifySummary& summary) {
  std::vector<std::string> warnings;
  const CandidateLibrary& library = model.library();
  const auto& targets = model.targets();
  const bool dynamics = model.kind() == SparseModel::Kind::kDynamics;
  const int n = static_cast<int>(library.states().size());
  if (model.NumActiveTerms() == 0) {
    warnings.push_back("the model has no active term: every coefficient is zero (the data show no structure the "
                       "library can express, or the threshold is too high)");
  }
  if (dynamics && !model.inputs().empty()) {
    bool any = false;
    for (const auto& term : library.terms()) any |= term.UsesInputs(n);
    if (!any) {
      warnings.push_back(fmt::format("library '{}' has no term in the inputs [{}], so they cannot enter the model "
                                     "(add the family input, state*input or polyxu:D)",
                                     Echo(options.library), fmt::join(model.inputs(), ", ")));
    } else {
      for (size_t i = 0; i < model.inputs().size(); ++i) {
        const int v = n + static_cast<int>(i);
        bool used = false;
        for (int j = 0; j < library.size() && !used; ++j) {
          used = library.term(j).UsesVariable(v) && model.coefficients().row(j).cwiseAbs().maxCoeff() > 0;
        }
        if (!used) {
          warnings.push_back(fmt::format("input '{}' enters no equation: no active term uses it (not an input, or "
                                         "its effect is below the threshold)",
                                         model.inputs()[i]));
        }
      }
    }
  }
  // Least-squares refits only: a penalized fit shrinks its coefficients, so its residual is above
  // the least-squares one by design.
  const Eigen::Index count = options.optimizer != SparseOptimizer::kStlsq
                                 ? 0
                                 : std::min(summary.residual_rms.size(), summary.full_residual_rms.size());
  for (Eigen::Index k = 0; k < count && k < static_cast<Eigen::Index>(targets.size()); ++k) {
    const double rms = summary.residual_rms[k], full = summary.full_residual_rms[k];
    const double target = k < summary.target_rms.size() ? summary.target_rms[k] : 0.0;
    if (!std::isfinite(rms) || ResidualAccepted(options.stlsq, rms, full, target)) continue;
    const std::string lhs = dynamics ? fmt::format("d{}/dt", targets[static_cast<size_t>(k)]) : targets[static_cast<size_t>(k)];
    warnings.push_back(fmt::format("{}: residual rms {:.4g} is {:.3g} times the whole library's least-squares fit "
                                   "({:.4g}); a term is likely missing (threshold too high?)",
                                   lhs, rms, full > 0 ? rms / full : std::numeric_limits<double>::infinity(), full));
  }
  // Dropped terms the whole library's fit holds significant (keep_significant_t), strongest first,
  // at most three per target.
  const auto& full = summary.full_coefficients;
  const auto& full_se = summary.full_standard_errors;
  if (options.optimizer == SparseOptimizer::kStlsq && options.stlsq.keep_significant_t > 0 && full.rows() == library.size() && full_se.rows() == library.size() &&
      summary.term_rms.size() == library.size() && summary.target_rms.size() >= full.cols()) {
    for (Eigen::Index k = 0; k < full.cols() && k < static_cast<Eigen::Index>(targets.size()); ++k) {
      std::vector<std::pair<double, int>> dropped;  // (|t|, term)
      for (int j = 0; j < library.size(); ++j) {
        if (model.coefficients()(j, k) != 0 || !(full_se(j, k) > 0)) continue;
        // Below the residual rule's floor a term is rounding or the derivative's bias, not structure.
        const double share = std::abs(full(j, k)) * summary.term_rms[j] / summary.target_rms[k];
        if (!(share > options.stlsq.residual_floor)) continue;
        const double t = std::abs(full(j, k)) / full_se(j, k);
        if (t > options.stlsq.keep_significant_t && std::isfinite(t)) dropped.emplace_back(t, j);
      }
      if (dropped.empty()) continue;
      std::sort(dropped.rbegin(), dropped.rend());
      std::vector<std::string> terms;
      for (size_t i = 0; i < dropped.size() && i < 3; ++i) {
        const int j = dropped[i].second;
        terms.push_back(fmt::format("{} ({:.4g} +- {:.2g}, |t| = {:.1f})", library.term(j).name, full(j, k), full_se(j, k), dropped[i].first));
      }
      const std::string lhs = dynamics ? fmt::format("d{}/dt", targets[static_cast<size_t>(k)]) : targets[static_cast<size_t>(k)];
      warnings.push_back(fmt::format("{}: dropped {}{}, which the whole library's least-squares fit holds significant "
                                     "(|t| in block-jackknife standard errors): likely a true term below the threshold "
                                     "(a lower threshold, or the threshold chosen from the data, keeps it)",
                                     lhs, fmt::join(terms, ", "), dropped.size() > 3 ? fmt::format(" and {} more", dropped.size() - 3) : ""));
    }
  }
  return warnings;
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
  // Each stretch from its own first state.
  Eigen::Index diverged = -1;
  const Eigen::Index m = data.X.rows();
  // A diverging stretch's trajectory stops at the divergence: the rows after it stay NaN.
  Eigen::MatrixXd sim = Eigen::MatrixXd::Constant(m, data.X.cols(), std::numeric_limits<double>::quiet_NaN());
  for (const auto& [at, end] : data.Stretches()) {
    if (diverged >= 0) break;
    if (end > at) {
      const Eigen::MatrixXd part =
          model.Simulate(data.X.row(at).transpose(), data.U.middleRows(at, end - at), data.h, 1, &diverged);
      sim.middleRows(at, part.rows()) = part;
    }
  }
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
