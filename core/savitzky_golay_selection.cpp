#include "core/savitzky_golay_selection.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/parallel_for.h"
#include "core/savitzky_golay.h"
#include "core/simd.h"

namespace mfdc {

namespace {

constexpr Eigen::Index kMinCentres = 1024;
constexpr int kMaxOrder = 12;  // SavitzkyGolaySelectionOptions::orders
constexpr int kLargestAutomaticWindow = 20001;

int OddAtMost(double v) {
  auto w = static_cast<long long>(std::floor(v));
  if (w % 2 == 0) --w;
  return static_cast<int>(std::max<long long>(w, 1));
}

struct Segment {
  Eigen::Index begin, end;  // inclusive
};

// Up to max(kMinCentres, budget) centres evenly spaced among those whose whole window of `window`
// samples lies inside one segment; empty when no segment is that long.
std::vector<Eigen::Index> EvenCentres(const std::vector<Segment>& segments, int window, Eigen::Index budget) {
  const Eigen::Index half = window / 2;
  std::vector<Segment> ranges;
  std::vector<Eigen::Index> cumulative{0};
  for (const Segment& s : segments) {
    if (s.end - s.begin + 1 < window) continue;
    ranges.push_back({s.begin + half, s.end - half});
    cumulative.push_back(cumulative.back() + (s.end - s.begin + 1 - 2 * half));
  }
  const Eigen::Index valid = cumulative.back();
  const Eigen::Index K = std::min(valid, std::max(kMinCentres, budget));
  std::vector<Eigen::Index> centres(static_cast<size_t>(K));
  size_t r = 0;
  for (Eigen::Index j = 0; j < K; ++j) {
    // The j-th of K evenly spaced picks among the valid centres.
    const auto idx = static_cast<Eigen::Index>((static_cast<double>(j) + 0.5) * static_cast<double>(valid) /
                                               static_cast<double>(K));
    while (cumulative[r + 1] <= idx) ++r;
    centres[static_cast<size_t>(j)] = ranges[r].begin + (idx - cumulative[r]);
  }
  return centres;
}

// s_r = a_r[0] x[c] + sum_{m=1..M} a_r[m] (x[c+m] + x[c-m]) for the R folded centre rows a_r
// (a_r[m] = w_r[M + m] = w_r[M - m]: smoothing rows are symmetric), xc = &x[c], in one pass over
// the window: each pair of samples is loaded and added once for all R rows, which halves the
// loads and the multiply-adds of R plain dot products. Two accumulators per row hide the
// multiply-add latency.
template <int R>
void FoldedCentreDots(const double* xc, const double* const* a, Eigen::Index M, double* s) {
  using V = simd::Double8;
  V acc[R][2];
  for (auto& row : acc) row[0] = row[1] = V{};
  Eigen::Index m = 1;
  for (; m + 16 <= M + 1; m += 16) {
    for (int u = 0; u < 2; ++u) {
      const Eigen::Index k = m + 8 * u;
      const V right = simd::LoadWindow<V>(xc + k);       // x[c+k] .. x[c+k+7]
      const V left = simd::LoadWindow<V>(xc - k - 7);    // x[c-k-7] .. x[c-k]
      const V pair = right + simd::Shuffle<7, 6, 5, 4, 3, 2, 1, 0>(left, left);
      for (int r = 0; r < R; ++r) acc[r][u] += simd::LoadWindow<V>(a[r] + k) * pair;
    }
  }
  for (int r = 0; r < R; ++r) {
    double sum = a[r][0] * xc[0];
    for (Eigen::Index k = m; k <= M; ++k) sum += a[r][k] * (xc[k] + xc[-k]);
    const V both = acc[r][0] + acc[r][1];
    for (int l = 0; l < 8; ++l) sum += both[l];
    s[r] = sum;
  }
}

// Adds to residual[r], r < R, the sum over the consecutive centres c in [begin, end) of
// (x[c] - s_r(c))^2, s_r as in FoldedCentreDots: eight centres per vector (the taps' weights
// broadcast), the last few one by one. Small windows are evaluated at every centre, where this
// does the work of FoldedCentreDots without its per-centre reduction.
template <int R>
void FoldedRunResiduals(const double* x, const double* const* a, Eigen::Index M, Eigen::Index begin,
                        Eigen::Index end, double* residual) {
  using V = simd::Double8;
  V squares[R];
  for (auto& v : squares) v = V{};
  Eigen::Index c = begin;
  for (; c + 8 <= end; c += 8) {
    const V centre = simd::LoadWindow<V>(x + c);
    V smoothed[R];
    for (int r = 0; r < R; ++r) smoothed[r] = a[r][0] * centre;
    for (Eigen::Index m = 1; m <= M; ++m) {
      const V pair = simd::LoadWindow<V>(x + c + m) + simd::LoadWindow<V>(x + c - m);
      for (int r = 0; r < R; ++r) smoothed[r] += a[r][m] * pair;
    }
    for (int r = 0; r < R; ++r) {
      const V e = centre - smoothed[r];
      squares[r] += e * e;
    }
  }
  for (int r = 0; r < R; ++r)
    for (int l = 0; l < 8; ++l) residual[r] += squares[r][l];
  for (; c < end; ++c) {
    double smoothed[R];
    FoldedCentreDots<R>(x + c, a, M, smoothed);
    for (int r = 0; r < R; ++r) residual[r] += (x[c] - smoothed[r]) * (x[c] - smoothed[r]);
  }
}

// Lepskii's balancing test (header): the largest window of `windows` (increasing, all with valid
// centres for the last) whose first derivative agrees with every smaller window's within the
// noise, given each state's noise variance. Returns an index into `windows`.
size_t BalancedWindow(const Eigen::Ref<const Eigen::MatrixXd>& X, const std::vector<Segment>& segments,
                      const std::vector<int>& windows, int order, const Eigen::VectorXd& noise_variance,
                      double noise_variance_sd, const SavitzkyGolaySelectionOptions& options) {
  const Eigen::Index n = X.cols();
  const int widest = windows.back();
  const std::vector<Eigen::Index> centres =
      EvenCentres(segments, widest, static_cast<Eigen::Index>(options.work_per_candidate / widest));
  const auto K = static_cast<Eigen::Index>(centres.size());
  // The closest two centres: their windows overlap most (conservative for the variance below).
  Eigen::Index spacing = std::numeric_limits<Eigen::Index>::max();
  for (size_t k = 1; k < centres.size(); ++k) spacing = std::min(spacing, centres[k] - centres[k - 1]);
  spacing = std::clamp<Eigen::Index>(spacing, 1, widest);
  // Centre weights of each window's derivative, zero-padded to the widest window, and the
  // derivatives at the common centres (K x n per window).
  std::vector<Eigen::VectorXd> weights(windows.size());
  std::vector<Eigen::MatrixXd> derivative(windows.size());
  parallel_for(0, static_cast<std::int64_t>(windows.size()), [&](std::int64_t wi) {
    const int w = windows[static_cast<size_t>(wi)];
    Eigen::VectorXd& g = weights[static_cast<size_t>(wi)];
    g = Eigen::VectorXd::Zero(widest);
    g.segment((widest - w) / 2, w) = SavitzkyGolayFilter(w, order, 1).CenterWeights();
    Eigen::MatrixXd& d = derivative[static_cast<size_t>(wi)];
    d.resize(K, n);
    const Eigen::VectorXd core = g.segment((widest - w) / 2, w);
    for (Eigen::Index k = 0; k < K; ++k)
      for (Eigen::Index s = 0; s < n; ++s) d(k, s) = core.dot(X.col(s).segment(centres[static_cast<size_t>(k)] - w / 2, w));
  }, /*dynamic=*/true);

  // c of the header, per state, measured on the two smallest windows, whose derivatives have no
  // bias to speak of (a bias that varies along the log would also spread the squares).
  Eigen::VectorXd spread = Eigen::VectorXd::Constant(n, 2.0);
  for (Eigen::Index s = 0; s < n; ++s) {
    const Eigen::ArrayXd d2 = (derivative[1].col(s) - derivative[0].col(s)).array().square();
    const double mean = d2.mean();
    if (mean > 0) spread[s] = std::max(2.0, d2.square().mean() / (mean * mean) - 1);
  }
  auto agrees = [&](size_t smaller, size_t larger) {
    const Eigen::VectorXd f = weights[larger] - weights[smaller];
    const double norm2 = f.squaredNorm();
    if (!(norm2 > 0)) return true;
    Eigen::VectorXd mean_square(n);
    for (Eigen::Index s = 0; s < n; ++s)
      mean_square[s] = (derivative[larger].col(s) - derivative[smaller].col(s)).squaredNorm() / static_cast<double>(K);
    // At or below the noise alone every state passes; the variance below costs O(W^2 / delta).
    if ((mean_square.array() <= noise_variance.array() * norm2).all()) return true;
    // sum over lags l delta (l in Z) of rho^2, rho the autocorrelation of f.
    double rho2 = 1;
    for (Eigen::Index lag = spacing; lag < widest; lag += spacing) {
      const double r = f.head(widest - lag).dot(f.tail(widest - lag)) / norm2;
      rho2 += 2 * r * r;
    }
    for (Eigen::Index s = 0; s < n; ++s) {
      // The test's own sampling and the noise estimate's relative error, independent.
      const double sd = std::sqrt(spread[s] * rho2 / static_cast<double>(K) + noise_variance_sd * noise_variance_sd);
      if (mean_square[s] > noise_variance[s] * norm2 * (1 + options.balance_z * sd)) return false;
    }
    return true;
  };
  size_t chosen = 0;
  for (size_t j = 1; j < windows.size(); ++j) {
    bool all = true;
    for (size_t i = 0; i < j && all; ++i) all = agrees(i, j);
    if (all) chosen = j;
  }
  return chosen;
}

// The derivative choice of the header: the fitted polynomial's derivative when central
// differences' truncation error outweighs the extra noise the regression keeps of it.
void ChooseDerivative(const Eigen::Ref<const Eigen::MatrixXd>& X, const std::vector<Segment>& segments,
                      const SavitzkyGolaySelectionOptions& options, SavitzkyGolaySelection* sel) {
  if (sel->order < 1) return;
  const Eigen::Index n = X.cols();
  const int order3 = std::max(sel->order, 3);
  const int window3 = std::max(sel->window, 2 * order3 + 1);
  const std::vector<Eigen::Index> centres =
      EvenCentres(segments, window3 + 2, static_cast<Eigen::Index>(options.work_per_candidate / window3));
  if (centres.empty()) return;
  const Eigen::VectorXd g3 = SavitzkyGolayFilter(window3, order3, 3).CenterWeights();
  // Central differences (x[k+1] - x[k-1]) / 2 of the smoothed signal: weights (w[k+1] - w[k-1]) / 2
  // over window + 2 samples.
  const Eigen::VectorXd w = SavitzkyGolayFilter(sel->window, sel->order, 0).CenterWeights();
  Eigen::VectorXd gc = Eigen::VectorXd::Zero(sel->window + 2);
  gc.head(sel->window) -= 0.5 * w;
  gc.tail(sel->window) += 0.5 * w;
  const double rows = static_cast<double>(options.regression_rows > 0 ? options.regression_rows : X.rows());
  const double averaging = std::sqrt(std::min(1.0, sel->window / rows));
  double log_ratio = 0;  // sum over states of log(noise / truncation) of eq. 7
  for (Eigen::Index s = 0; s < n; ++s) {
    double mean_square = 0;
    for (Eigen::Index c : centres) {
      const double d3 = g3.dot(X.col(s).segment(c - window3 / 2, window3));
      mean_square += d3 * d3;
    }
    mean_square /= static_cast<double>(centres.size());
    const double sigma2 = sel->noise_variance[s];
    const double truncation = std::sqrt(std::max(0.0, mean_square - sigma2 * g3.squaredNorm())) / 6;
    sel->central_truncation = std::max(sel->central_truncation, truncation);
    // Central differences' error in the regression: their truncation against their noise, of which
    // the regression keeps about sqrt(W / m).
    const double noise = std::sqrt(sigma2) * gc.norm() * averaging;
    if (truncation > 0 && noise > 0) log_ratio += std::log(noise / truncation);
    else log_ratio += truncation > 0 ? -1 : 1;  // no noise at all, or no truncation error
  }
  sel->polynomial_derivative = log_ratio < 0;
}

}  // namespace

bool SavitzkyGolaySelectionOptions::IsValid(std::string* error) const {
  if (min_window < 3 || min_window % 2 == 0) {
    return Refuse(error, fmt::format("SavitzkyGolaySelectionOptions::min_window = {}: expected an odd number >= 3", min_window));
  }
  if (max_window != 0 && (max_window < min_window || max_window % 2 == 0)) {
    return Refuse(error, fmt::format("SavitzkyGolaySelectionOptions::max_window = {}: expected 0 (automatic) or an odd number >= min_window ({})",
                            max_window, min_window));
  }
  if (!(window_ratio > 1) || !std::isfinite(window_ratio)) {
    return Refuse(error, fmt::format("SavitzkyGolaySelectionOptions::window_ratio = {}: expected a finite number > 1", window_ratio));
  }
  if (orders.empty()) return Refuse(error, "SavitzkyGolaySelectionOptions::orders: expected at least one order");
  for (int o : orders)
    if (o < 0 || o > kMaxOrder) return Refuse(error, fmt::format("SavitzkyGolaySelectionOptions::orders: {} is not in 0..{}", o, kMaxOrder));
  if (!(work_per_candidate > 0)) {
    return Refuse(error, fmt::format("SavitzkyGolaySelectionOptions::work_per_candidate = {}: expected > 0", work_per_candidate));
  }
  if (!(balance_z > 0) || !std::isfinite(balance_z)) {
    return Refuse(error, fmt::format("SavitzkyGolaySelectionOptions::balance_z = {}: expected a finite number > 0", balance_z));
  }
  for (size_t i = 0; i < segment_starts.size(); ++i) {
    if (segment_starts[i] < 1 || (i > 0 && segment_starts[i] <= segment_starts[i - 1])) {
      return Refuse(error, fmt::format("SavitzkyGolaySelectionOptions::segment_starts: {} at position {} is not increasing and >= 1",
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

  // Each window on its own centres, windows in parallel (each writes only its candidates). The
  // orders of one window share its centres and one pass over each centre's samples; orders whose
  // centre rows coincide (2k and 2k+1, header) share the row and hence their residuals exactly.
  std::vector<std::vector<size_t>> by_window(grid.size());
  for (size_t ci = 0, g = 0; ci < candidates.size(); ++ci) {
    while (grid[g] != candidates[ci].window) ++g;
    by_window[g].push_back(ci);
  }
  parallel_for(0, static_cast<std::int64_t>(grid.size()), [&](std::int64_t gi) {
    const std::vector<size_t>& members = by_window[static_cast<size_t>(gi)];
    if (members.empty()) return;
    const int window = grid[static_cast<size_t>(gi)];
    const Eigen::Index half = window / 2;
    const std::vector<Eigen::Index> centres =
        EvenCentres(segments, window, static_cast<Eigen::Index>(options.work_per_candidate / window));
    for (size_t ci : members) {
      candidates[ci].residual = Eigen::VectorXd::Zero(n);
      candidates[ci].gcv = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
    }
    if (centres.empty()) return;
    // The distinct centre rows (columns of rows), one per pair of orders 2k, 2k+1, and the row of
    // each member.
    Eigen::MatrixXd rows(window, static_cast<Eigen::Index>(members.size()));
    std::vector<Eigen::Index> row_of_pair(static_cast<size_t>(kMaxOrder / 2 + 1), -1), row_of(members.size());
    Eigen::Index distinct = 0;
    for (size_t k = 0; k < members.size(); ++k) {
      const int order = candidates[members[k]].order;
      Eigen::Index& row = row_of_pair[static_cast<size_t>(order / 2)];
      if (row < 0) {
        rows.col(distinct) = SavitzkyGolayFilter(window, order, 0).CenterWeights();
        row = distinct++;
      }
      row_of[k] = row;
    }
    // Each row folded about its centre is its own second half (the smoothing rows are symmetric).
    std::vector<const double*> folded_rows;
    for (Eigen::Index r = 0; r < distinct; ++r) folded_rows.push_back(rows.col(r).data() + half);
    Eigen::MatrixXd residual = Eigen::MatrixXd::Zero(distinct, n);
    // Runs of consecutive centres (all of them for the small windows, single ones for the large).
    for (size_t i = 0; i < centres.size();) {
      size_t j = i + 1;
      while (j < centres.size() && centres[j] == centres[j - 1] + 1) ++j;
      for (Eigen::Index s = 0; s < n; ++s) {
        const double* x = X.col(s).data();
        double* sums = residual.col(s).data();
        const Eigen::Index b = centres[i], e = centres[j - 1] + 1;
        switch (distinct) {
          case 1: FoldedRunResiduals<1>(x, folded_rows.data(), half, b, e, sums); break;
          case 2: FoldedRunResiduals<2>(x, folded_rows.data(), half, b, e, sums); break;
          case 3: FoldedRunResiduals<3>(x, folded_rows.data(), half, b, e, sums); break;
          default:
            for (Eigen::Index r = 0; r < distinct; ++r) {
              FoldedRunResiduals<1>(x, &folded_rows[static_cast<size_t>(r)], half, b, e, sums + r);
            }
        }
      }
      i = j;
    }
    residual /= static_cast<double>(centres.size());
    for (size_t k = 0; k < members.size(); ++k) {
      SavitzkyGolayCandidate& c = candidates[members[k]];
      c.central_weight = rows(half, row_of[k]);
      c.centres = static_cast<Eigen::Index>(centres.size());
      c.residual = residual.row(row_of[k]).transpose();
      const double denom = (1 - c.central_weight) * (1 - c.central_weight);
      c.gcv = c.residual / denom;
    }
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
  sel.window = best->window;
  if (options.balance_derivative && sel.order >= 1) {
    std::vector<int> windows;
    for (int w : grid)
      if (w > sel.order && w <= best->window) windows.push_back(w);
    if (windows.size() > 1) {
      sel.window = windows[BalancedWindow(X, segments, windows, sel.order, sel.noise_variance,
                                             std::sqrt(2.0 / static_cast<double>(best->centres)), options)];
      sel.balanced_windows = static_cast<int>(windows.size());
    }
  }
  if (options.choose_derivative) ChooseDerivative(X, segments, options, &sel);
  std::string noise;
  for (Eigen::Index s = 0; s < n; ++s) noise += fmt::format("{}{:.3g}", s ? ", " : "", std::sqrt(sel.noise_variance[s]));
  sel.message = fmt::format("Savitzky-Golay by GCV: window {} (smoothing optimum {}{}), order {}; noise std {}", sel.window,
                            sel.smoothing_window, sel.window < sel.smoothing_window ? ", narrowed for the derivative" : "",
                            sel.order, noise);
  if (options.choose_derivative) {
    sel.message += sel.polynomial_derivative ? "; derivative of the fitted polynomial (clean enough)"
                                             : "; central differences of the smoothed signal";
  }
  sel.candidates = std::move(candidates);
  return sel;
}

}  // namespace mfdc
