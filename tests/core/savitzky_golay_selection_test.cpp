// Savitzky-Golay window and order by generalized cross-validation: the chosen window smooths a
// noisy signal better than much smaller and much larger ones, and its residual estimates the noise.
#include "core/savitzky_golay_selection.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "core/error.h"
#include "core/savitzky_golay.h"

namespace mfdc {
namespace {

// Two smooth states of different scales sampled every h, and the same plus white noise.
struct NoisySignal {
  Eigen::MatrixXd clean, noisy;
  Eigen::Vector2d noise_std;
};

NoisySignal MakeSignal(Eigen::Index m, double h, Eigen::Vector2d noise_std, unsigned seed) {
  NoisySignal s;
  s.clean.resize(m, 2);
  s.noise_std = noise_std;
  for (Eigen::Index i = 0; i < m; ++i) {
    const double t = i * h;
    s.clean(i, 0) = std::sin(2 * t) + 0.4 * std::cos(5.3 * t + 0.2);
    s.clean(i, 1) = 20 * std::exp(-0.1 * t) * std::sin(1.3 * t);
  }
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  s.noisy = s.clean;
  for (Eigen::Index c = 0; c < 2; ++c)
    for (Eigen::Index i = 0; i < m; ++i) s.noisy(i, c) += noise_std[c] * normal(rng);
  return s;
}

// RMS of (smoothed - clean) of state c, interior samples only (the same for every window compared).
double SmoothingError(const NoisySignal& s, int c, int window, int order, Eigen::Index margin) {
  const SavitzkyGolayFilter filter(window, order, 0);
  const Eigen::VectorXd smoothed = filter.Apply(s.noisy.col(c));
  const Eigen::Index m = s.clean.rows();
  return std::sqrt((smoothed - s.clean.col(c)).segment(margin, m - 2 * margin).squaredNorm() /
                   static_cast<double>(m - 2 * margin));
}

TEST(SavitzkyGolaySelection, ChosenWindowBeatsMuchSmallerAndLargerOnes) {
  const Eigen::Index m = 40001;
  const NoisySignal s = MakeSignal(m, 1e-3, {0.02, 0.1}, 7);
  const SavitzkyGolaySelection sel = SelectSavitzkyGolay(s.noisy);
  ASSERT_GT(sel.window, 5);
  ASSERT_LT(sel.window, 4001);
  const Eigen::Index margin = 5000;  // beyond half of the largest window compared
  for (int c = 0; c < 2; ++c) {
    const double chosen = SmoothingError(s, c, sel.window, sel.order, margin);
    const int smaller = std::max(5, (sel.window / 8) | 1), larger = 8 * sel.window + 1;
    EXPECT_LT(chosen, SmoothingError(s, c, smaller, sel.order, margin)) << "state " << c << " window " << sel.window;
    EXPECT_LT(chosen, SmoothingError(s, c, larger, sel.order, margin)) << "state " << c << " window " << sel.window;
    // Well below the noise: the filter removes most of it.
    EXPECT_LT(chosen, 0.3 * s.noise_std[c]);
    // The residual at the minimum estimates the noise variance.
    EXPECT_NEAR(sel.noise_variance[c] / (s.noise_std[c] * s.noise_std[c]), 1.0, 0.1) << sel.message;
  }
  EXPECT_TRUE(sel.order == 3 || sel.order == 4) << sel.message;  // ties between 2 and 3 go to 3
  EXPECT_NE(sel.message.find(std::to_string(sel.window)), std::string::npos);
}

TEST(SavitzkyGolaySelection, GcvMinimumIsTheGridMinimum) {
  const NoisySignal s = MakeSignal(20001, 1e-3, {0.05, 0.05}, 3);
  SavitzkyGolaySelectionOptions options;
  options.orders = {2, 3};
  const SavitzkyGolaySelection sel = SelectSavitzkyGolay(s.noisy.col(0), options);
  ASSERT_FALSE(sel.candidates.empty());
  double lowest = std::numeric_limits<double>::infinity();
  for (const auto& c : sel.candidates) {
    lowest = std::min(lowest, c.gcv[0]);
    // GCV = residual / (1 - c0)^2, with c0 the filter's central weight.
    const SavitzkyGolayFilter filter(c.window, c.order, 0);
    EXPECT_DOUBLE_EQ(c.central_weight, filter.CenterWeights()[c.window / 2]);
    EXPECT_DOUBLE_EQ(c.gcv[0], c.residual[0] / std::pow(1 - c.central_weight, 2));
  }
  EXPECT_NEAR(sel.state_gcv[0], lowest, 1e-9 * lowest);
  EXPECT_EQ(sel.order, 3);  // orders 2 and 3 tie at the centre; the odd one is preferred
  EXPECT_EQ(sel.window, sel.smoothing_window);  // no derivative correction by default
}

TEST(SavitzkyGolaySelection, WindowsStayInsideSegments) {
  const NoisySignal s = MakeSignal(30000, 1e-3, {0.05, 0.05}, 5);
  SavitzkyGolaySelectionOptions options;
  for (Eigen::Index j = 1000; j < 30000; j += 1000) options.segment_starts.push_back(j);
  const SavitzkyGolaySelection sel = SelectSavitzkyGolay(s.noisy, options);
  for (const auto& c : sel.candidates) EXPECT_LE(c.window, 1000);  // the median segment length
  EXPECT_LE(sel.window, 999);
  options.derivative_window_factor = 1.5;
  const SavitzkyGolaySelection wider = SelectSavitzkyGolay(s.noisy, options);
  EXPECT_EQ(wider.smoothing_window, sel.smoothing_window);
  EXPECT_GE(wider.window, sel.window);
  EXPECT_LE(wider.window, 999);
}

TEST(SavitzkyGolaySelection, BadOptionsAreRefused) {
  const Eigen::MatrixXd X = Eigen::MatrixXd::Random(100, 1);
  auto refused = [&](const SavitzkyGolaySelectionOptions& o, const std::string& what) {
    try {
      SelectSavitzkyGolay(X, o);
      ADD_FAILURE() << "accepted " << what;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  SavitzkyGolaySelectionOptions o;
  o.min_window = 4;
  refused(o, "min_window = 4");
  o = {};
  o.window_ratio = 1;
  refused(o, "window_ratio = 1");
  o = {};
  o.orders = {2, -1};
  refused(o, "-1");
  o = {};
  o.segment_starts = {50, 20};
  refused(o, "segment_starts");
  EXPECT_THROW(SelectSavitzkyGolay(Eigen::MatrixXd::Random(4, 1)), InputError);  // shorter than a window
}

}  // namespace
}  // namespace mfdc
