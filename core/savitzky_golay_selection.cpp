#include "core/savitzky_golay_selection.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/parallel_for.h"
#include "core/savitzky_golay.h"

namespace mfdc {

namespace {

constexpr Eigen::Index kMinCentres = 1024;
constexpr int kLargestAutomaticWindow = 20001;

int OddAtMost(double v) {
  auto w = static_cast<long long>(std::floor(v));
  if (w % 2 == 0) --w;
  return static_cast<int>(std::max<long long>(w, 1));
}

struct Segment {
  Eigen::Index begin, end;  // inclusive
};

}  // namespace

bool SavitzkyGolaySelectionOptions::IsValid(std::string* error) const {
  auto fail = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (min_window < 3 || min_window % 2 == 0) {
    return fail(fmt::format("sg-select min_window = {}: expected an odd number >= 3", min_window));
  }
  if (max_window != 0 && (max_window < min_window || max_window % 2 == 0)) {
    return fail(fmt::format("sg-select max_window = {}: expected 0 (automatic) or an odd number >= min_window ({})",
                            max_window, min_window));
  }
  if (!(window_ratio > 1) || !std::isfinite(window_ratio)) {
    return fail(fmt::format("sg-select window_ratio = {}: expected a finite number > 1", window_ratio));
  }
  if (orders.empty()) return fail("sg-select orders: expected at least one order");
  for (int o : orders)
    if (o < 0 || o > 12) return fail(fmt::format("sg-select orders: {} is not in 0..12", o));
  if (!(work_per_candidate > 0)) {
    return fail(fmt::format("sg-select work_per_candidate = {}: expected > 0", work_per_candidate));
  }
  if (!(derivative_window_factor >= 1) || !std::isfinite(derivative_window_factor)) {
    return fail(fmt::format("sg-select derivative_window_factor = {}: expected a finite number >= 1",
                            derivative_window_factor));
  }
  for (size_t i = 0; i < segment_starts.size(); ++i) {
    if (segment_starts[i] < 1 || (i > 0 && segment_starts[i] <= segment_starts[i - 1])) {
      return fail(fmt::format("sg-select segment_starts: {} at position {} is not increasing and >= 1",
                              segment_starts[i], i));
    }
  }
  return true;
}

SavitzkyGolaySelection SelectSavitzkyGolay(const Eigen::Ref<const Eigen::MatrixXd>& X,
                                           const SavitzkyGolaySelectionOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  const Eigen::Index m = X.rows(), n = X.cols();
  if (n == 0) throw InputError("sg-select: no state columns");
  if (m < options.min_window) {
    throw InputError(fmt::format("sg-select: {} samples, fewer than the smallest window ({})", m, options.min_window));
  }

  // Smooth segments between the given starts.
  std::vector<Segment> segments;
  {
    Eigen::Index b = 0;
    for (Eigen::Index s : options.segment_starts) {
      if (s >= m) break;
      segments.push_back({b, s - 1});
      b = s;
    }
    segments.push_back({b, m - 1});
  }
  int max_window = options.max_window;
  if (max_window == 0) {
    std::vector<Eigen::Index> lengths;
    for (const Segment& s : segments) lengths.push_back(s.end - s.begin + 1);
    std::nth_element(lengths.begin(), lengths.begin() + static_cast<std::ptrdiff_t>(lengths.size() / 2), lengths.end());
    const double median = static_cast<double>(lengths[lengths.size() / 2]);
    max_window = OddAtMost(std::min({static_cast<double>(m) / 4, median, double{kLargestAutomaticWindow}}));
    max_window = std::max(max_window, options.min_window);
  }

  std::vector<int> grid;
  for (int w = options.min_window; w <= max_window;) {
    grid.push_back(w);
    int next = OddAtMost(w * options.window_ratio);
    if (next <= w) next = w + 2;
    w = next;
  }
  if (grid.back() != max_window) grid.push_back(max_window);

  std::vector<SavitzkyGolayCandidate> candidates;
  for (int w : grid)
    for (int o : options.orders)
      if (o < w) {
        SavitzkyGolayCandidate c;
        c.window = w;
        c.order = o;
        candidates.push_back(std::move(c));
      }
  if (candidates.empty()) throw InputError("sg-select: no order below any window of the grid");

  // Each candidate on its own centres; candidates in parallel (each writes only its own entry).
  parallel_for(0, static_cast<std::int64_t>(candidates.size()), [&](std::int64_t ci) {
    SavitzkyGolayCandidate& c = candidates[static_cast<size_t>(ci)];
    const Eigen::Index half = c.window / 2;
    // Valid centres: [begin + M, end - M] of every segment at least a window long.
    std::vector<Segment> ranges;
    std::vector<Eigen::Index> cumulative{0};
    for (const Segment& s : segments) {
      if (s.end - s.begin + 1 < c.window) continue;
      ranges.push_back({s.begin + half, s.end - half});
      cumulative.push_back(cumulative.back() + (s.end - s.begin + 1 - 2 * half));
    }
    const Eigen::Index valid = cumulative.back();
    c.residual = Eigen::VectorXd::Zero(n);
    c.gcv = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
    if (valid == 0) return;
    const auto budget = static_cast<Eigen::Index>(options.work_per_candidate / c.window);
    const Eigen::Index K = std::min(valid, std::max(kMinCentres, budget));
    const SavitzkyGolayFilter filter(c.window, c.order, 0);
    const Eigen::VectorXd w = filter.CenterWeights();
    c.central_weight = w[half];
    c.centres = K;
    size_t r = 0;
    for (Eigen::Index j = 0; j < K; ++j) {
      // The j-th of K evenly spaced picks among the valid centres.
      const Eigen::Index idx = static_cast<Eigen::Index>((static_cast<double>(j) + 0.5) * static_cast<double>(valid) /
                                                         static_cast<double>(K));
      while (cumulative[r + 1] <= idx) ++r;
      const Eigen::Index centre = ranges[r].begin + (idx - cumulative[r]);
      for (Eigen::Index s = 0; s < n; ++s) {
        const double fitted = w.dot(X.col(s).segment(centre - half, c.window));
        const double e = X(centre, s) - fitted;
        c.residual[s] += e * e;
      }
    }
    c.residual /= static_cast<double>(K);
    const double denom = (1 - c.central_weight) * (1 - c.central_weight);
    c.gcv = c.residual / denom;
  }, /*dynamic=*/true);

  // Per-state minima, the combined score and the choice.
  SavitzkyGolaySelection sel;
  Eigen::VectorXd minimum = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  sel.state_window.assign(static_cast<size_t>(n), 0);
  sel.state_order.assign(static_cast<size_t>(n), 0);
  bool any = false;
  for (const auto& c : candidates) {
    if (c.centres == 0) continue;
    any = true;
    for (Eigen::Index s = 0; s < n; ++s) {
      if (c.gcv[s] < minimum[s]) {
        minimum[s] = c.gcv[s];
        sel.state_window[static_cast<size_t>(s)] = c.window;
        sel.state_order[static_cast<size_t>(s)] = c.order;
      }
    }
  }
  if (!any) throw InputError(fmt::format("sg-select: no segment of the {} samples is as long as {}", m, grid.front()));
  const SavitzkyGolayCandidate* best = nullptr;
  for (auto& c : candidates) {
    if (c.centres == 0) {
      c.score = std::numeric_limits<double>::infinity();
      continue;
    }
    c.score = 0;
    for (Eigen::Index s = 0; s < n; ++s) c.score += minimum[s] > 0 ? c.gcv[s] / minimum[s] : (c.gcv[s] > 0 ? 1e300 : 1);
    if (!best || c.score < best->score * (1 - 1e-9)) {
      best = &c;
    } else if (c.window == best->window && std::abs(c.score - best->score) <= 1e-9 * best->score &&
               c.order % 2 == 1 && best->order % 2 == 0) {
      best = &c;  // the tie between orders 2k and 2k+1 goes to the odd one
    }
  }
  sel.smoothing_window = best->window;
  sel.order = best->order;
  sel.gcv = best->score;
  sel.state_gcv = best->gcv;
  sel.noise_variance = best->residual / (1 - best->central_weight);
  const int corrected = OddAtMost(best->window * options.derivative_window_factor);
  sel.window = std::clamp(corrected, best->window, std::max(best->window, max_window));
  if (sel.window <= sel.order) sel.window = best->window;
  std::string noise;
  for (Eigen::Index s = 0; s < n; ++s) noise += fmt::format("{}{:.3g}", s ? ", " : "", std::sqrt(sel.noise_variance[s]));
  sel.message = fmt::format("Savitzky-Golay by GCV: window {} (smoothing optimum {}), order {}; noise std {}",
                            sel.window, sel.smoothing_window, sel.order, noise);
  sel.candidates = std::move(candidates);
  return sel;
}

}  // namespace mfdc
