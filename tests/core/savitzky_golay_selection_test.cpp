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
  EXPECT_LE(sel.window, sel.smoothing_window);  // the balancing test only narrows
}

TEST(SavitzkyGolaySelection, WindowsStayInsideSegments) {
  const NoisySignal s = MakeSignal(30000, 1e-3, {0.05, 0.05}, 5);
  SavitzkyGolaySelectionOptions options;
  for (Eigen::Index j = 1000; j < 30000; j += 1000) options.segment_starts.push_back(j);
  const SavitzkyGolaySelection sel = SelectSavitzkyGolay(s.noisy, options);
  for (const auto& c : sel.candidates) EXPECT_LE(c.window, 1000);  // the median segment length
  EXPECT_LE(sel.window, 999);
  EXPECT_LE(sel.window, sel.smoothing_window);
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
  o = {};
  o.balance_z = 0;
  refused(o, "balance_z = 0");
  EXPECT_THROW(SelectSavitzkyGolay(Eigen::MatrixXd::Random(4, 1)), InputError);  // shorter than a window
}

}  // namespace
}  // namespace mfdc

namespace mfdc {
namespace {

// RMS over the interior of (first derivative of the clean signal by the filter - truth).
double DerivativeBias(const Eigen::VectorXd& clean, const Eigen::VectorXd& truth, int window, int order, double h,
                      Eigen::Index margin) {
  const Eigen::VectorXd d = SavitzkyGolayFilter(window, order, 1).Apply(clean, h);
  const Eigen::Index m = clean.size();
  return std::sqrt((d - truth).segment(margin, m - 2 * margin).squaredNorm() / static_cast<double>(m - 2 * margin));
}

TEST(SavitzkyGolayBalancing, KeepsTheGcvWindowWhenNoWindowIsBiased) {
  // A cubic is fitted exactly by every window of order >= 3: no derivative is biased, so any
  // narrowing would be a false alarm of the test (z = 3 over the whole grid).
  for (unsigned seed : {1u, 2u, 3u, 4u, 5u}) {
    const Eigen::Index m = 20001;
    Eigen::MatrixXd X(m, 1);
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> normal(0.0, 0.01);
    for (Eigen::Index i = 0; i < m; ++i) {
      const double t = -1 + 2.0 * static_cast<double>(i) / static_cast<double>(m - 1);
      X(i, 0) = t * t * t - 0.5 * t + normal(rng);
    }
    SavitzkyGolaySelectionOptions options;
    options.orders = {3};
    const SavitzkyGolaySelection sel = SelectSavitzkyGolay(X, options);
    EXPECT_GT(sel.balanced_windows, 10) << sel.message;
    EXPECT_EQ(sel.window, sel.smoothing_window) << "seed " << seed << ": " << sel.message;
  }
}

TEST(SavitzkyGolayBalancing, NarrowsWhereTheDerivativeIsBiased) {
  // A fast component the value's GCV smooths over, at a noise the derivative can see it through.
  const Eigen::Index m = 40001;
  const double h = 1e-3;
  Eigen::VectorXd clean(m), truth(m);
  for (Eigen::Index i = 0; i < m; ++i) {
    const double t = static_cast<double>(i) * h;
    clean[i] = std::sin(2 * t) + 0.05 * std::sin(40 * t);
    truth[i] = 2 * std::cos(2 * t) + 2 * std::cos(40 * t);
  }
  std::mt19937_64 rng(11);
  std::normal_distribution<double> normal(0.0, 0.01);
  Eigen::MatrixXd X(m, 1);
  for (Eigen::Index i = 0; i < m; ++i) X(i, 0) = clean[i] + normal(rng);
  const SavitzkyGolaySelection sel = SelectSavitzkyGolay(X);
  ASSERT_LT(sel.window, sel.smoothing_window) << sel.message;
  EXPECT_NE(sel.message.find("narrowed for the derivative"), std::string::npos) << sel.message;
  const Eigen::Index margin = sel.smoothing_window;
  // The narrower window's derivative is less biased, and its bias is small against the signal's
  // derivative (rms about 2).
  const double narrowed = DerivativeBias(clean, truth, sel.window, sel.order, h, margin);
  const double gcv = DerivativeBias(clean, truth, sel.smoothing_window, sel.order, h, margin);
  EXPECT_LT(narrowed, 0.5 * gcv) << sel.message;
  EXPECT_LT(narrowed, 0.1) << sel.message;
}

TEST(SavitzkyGolayDerivativeChoice, PolynomialOnCleanDataCentralOnNoisy) {
  const NoisySignal s = MakeSignal(20001, 1e-2, {1e-9, 1e-9}, 3);
  SavitzkyGolaySelectionOptions options;
  options.choose_derivative = true;
  const SavitzkyGolaySelection clean = SelectSavitzkyGolay(s.noisy, options);
  EXPECT_TRUE(clean.polynomial_derivative) << clean.message;
  EXPECT_GT(clean.central_truncation, 0);
  const NoisySignal noisy = MakeSignal(20001, 1e-2, {0.02, 0.1}, 3);
  const SavitzkyGolaySelection chosen = SelectSavitzkyGolay(noisy.noisy, options);
  EXPECT_FALSE(chosen.polynomial_derivative) << chosen.message;
  options.choose_derivative = false;
  EXPECT_FALSE(SelectSavitzkyGolay(s.noisy, options).polynomial_derivative);
}

}  // namespace
}  // namespace mfdc
