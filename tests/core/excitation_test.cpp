// The multisine excitation: its RMS over a long window is the amplitude, its draws stay in the
// band, a signal is a pure function of (seed, agent, input) (the table and the direct evaluation
// agree, whatever the thread count), agents and seeds differ, and bad options are refused naming
// the option and its value.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/excitation.h"
#include "core/parallel_for.h"

namespace mfdc {
namespace {

TEST(MultisineExcitation, RmsIsTheAmplitude) {
  MultisineExcitation e;
  e.amplitude = 0.7;
  // 4000 s at 20 samples per second: cross terms between sines average out as 1 / (|w1 - w2| T).
  const double T = 4000, dt = 0.05;
  const MultisineTable table(e, 123457, 1);
  double mean_ms = 0;
  for (Eigen::Index agent : {0, 1, 17, 123456}) {
    double ms = 0, v = 0;
    long count = 0;
    for (double t = 0; t < T; t += dt, ++count) {
      table.Values(agent, t, &v);
      ms += v * v;
    }
    ms /= static_cast<double>(count);
    EXPECT_NEAR(std::sqrt(ms), e.amplitude, 0.1 * e.amplitude) << "agent " << agent;
    mean_ms += ms / 4;
  }
  EXPECT_NEAR(std::sqrt(mean_ms), e.amplitude, 0.05 * e.amplitude);
}

TEST(MultisineExcitation, DrawsStayInTheBand) {
  MultisineExcitation e;
  e.min_frequency = 0.5;
  e.max_frequency = 4;
  double lo = HUGE_VAL, hi = 0, log_mean = 0;
  const int draws = 2000;
  for (int i = 0; i < draws / 8; ++i)
    for (int c = 0; c < 8; ++c) {
      const double w = e.Frequency(i, 0, c), phi = e.Phase(i, 0, c);
      lo = std::min(lo, w);
      hi = std::max(hi, w);
      log_mean += std::log(w) / draws;
      EXPECT_GE(phi, 0);
      EXPECT_LT(phi, 2 * std::numbers::pi);
    }
  EXPECT_GE(lo, 0.5);
  EXPECT_LE(hi, 4);
  EXPECT_LT(lo, 0.52);
  EXPECT_GT(hi, 3.9);
  // Log-uniform: the mean of log w is the middle of the log band.
  EXPECT_NEAR(log_mean, 0.5 * (std::log(0.5) + std::log(4.0)), 0.05);
}

TEST(MultisineExcitation, TableEqualsDirectEvaluationOnAnyThreadCount) {
  MultisineExcitation e;
  e.amplitude = 1.3;
  e.components = 5;
  e.seed = 42;
  const Eigen::Index N = 9000;  // above the table's serial threshold
  SetThreadCount(1);
  const MultisineTable one(e, N, 2);
  SetThreadCount(0);
  const MultisineTable many(e, N, 2);
  for (Eigen::Index i : {Eigen::Index{0}, Eigen::Index{1}, Eigen::Index{4095}, Eigen::Index{4096}, N - 1}) {
    for (double t : {0.0, 0.37, 12.5, 999.0}) {
      double a[2], b[2];
      one.Values(i, t, a);
      many.Values(i, t, b);
      for (int r = 0; r < 2; ++r) {
        EXPECT_EQ(a[r], b[r]);
        EXPECT_NEAR(a[r], e.Value(i, r, t), 1e-14);
      }
    }
  }
}

TEST(MultisineExcitation, AgentsInputsAndSeedsDiffer) {
  MultisineExcitation e;
  e.amplitude = 1;
  MultisineExcitation other = e;
  other.seed = 2;
  // Correlation over a window between signals that should be independent.
  auto correlation = [](auto&& f, auto&& g) {
    double fg = 0, ff = 0, gg = 0;
    for (double t = 0; t < 500; t += 0.05) {
      fg += f(t) * g(t);
      ff += f(t) * f(t);
      gg += g(t) * g(t);
    }
    return fg / std::sqrt(ff * gg);
  };
  auto signal = [](const MultisineExcitation& x, Eigen::Index i, int r) { return [&x, i, r](double t) { return x.Value(i, r, t); }; };
  EXPECT_NEAR(correlation(signal(e, 0, 0), signal(e, 0, 0)), 1.0, 1e-12);
  EXPECT_LT(std::abs(correlation(signal(e, 0, 0), signal(e, 1, 0))), 0.3);
  EXPECT_LT(std::abs(correlation(signal(e, 0, 0), signal(e, 0, 1))), 0.3);
  EXPECT_LT(std::abs(correlation(signal(e, 3, 0), signal(other, 3, 0))), 0.3);
  EXPECT_NE(e.Value(5, 0, 1.0), e.Value(6, 0, 1.0));
  // Reproducible: a fresh copy gives the same values.
  const MultisineExcitation copy = e;
  EXPECT_EQ(copy.Value(77, 0, 3.25), e.Value(77, 0, 3.25));
  // Zero amplitude is off and gives zero.
  MultisineExcitation off;
  EXPECT_FALSE(off.enabled());
  EXPECT_EQ(off.Value(3, 0, 1.0), 0.0);
}

TEST(MultisineExcitation, IsValidNamesTheOption) {
  std::string error;
  MultisineExcitation e;
  EXPECT_TRUE(e.IsValid(&error));
  e.amplitude = -1;
  EXPECT_FALSE(e.IsValid(&error));
  EXPECT_NE(error.find("MultisineExcitation::amplitude = -1"), std::string::npos) << error;
  e.amplitude = std::nan("");
  EXPECT_FALSE(e.IsValid(&error));
  EXPECT_NE(error.find("MultisineExcitation::amplitude = nan"), std::string::npos) << error;
  e.amplitude = 1;
  e.components = 0;
  EXPECT_FALSE(e.IsValid(&error));
  EXPECT_NE(error.find("MultisineExcitation::components = 0"), std::string::npos) << error;
  e.components = 8;
  e.min_frequency = 3;
  e.max_frequency = 1;
  EXPECT_FALSE(e.IsValid(&error));
  EXPECT_NE(error.find("MultisineExcitation::min_frequency, max_frequency = 3,1"), std::string::npos) << error;
  e.min_frequency = 0;
  EXPECT_FALSE(e.IsValid(&error));
}

}  // namespace
}  // namespace mfdc
