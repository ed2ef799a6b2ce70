#include "core/savitzky_golay.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "core/error.h"
#include "core/parallel_for.h"

namespace mfdc {
namespace {

// p(t) = sum_j c[j] u^j with u = (t - t_mid) / width; returns its d-th derivative in t at t.
double PolynomialDerivative(const std::vector<double>& c, double t_mid, double width, int d, double t) {
  const double u = (t - t_mid) / width;
  double value = 0.0;
  for (int j = d; j < static_cast<int>(c.size()); ++j) {
    double falling = 1.0;  // j! / (j-d)!
    for (int i = 0; i < d; ++i) falling *= j - i;
    value += c[j] * falling * std::pow(u, j - d);
  }
  return value / std::pow(width, d);
}

std::vector<double> RandomCoefficients(int degree, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(0.5, 1.5);
  std::vector<double> c(degree + 1);
  // Alternating signs so no term is cancelled by accident; every coefficient is far from zero so
  // the top-degree term really is present.
  for (int j = 0; j <= degree; ++j) c[j] = (j % 2 == 0 ? 1.0 : -1.0) * uniform(rng);
  return c;
}

// Maximum |a - b| relative to max |b|.
double RelativeError(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / b.cwiseAbs().maxCoeff();
}

// Checks that the filter reproduces every derivative 0..order of a polynomial of degree `degree`
// (<= order) at all samples, interior and edges, with spacing h. The error is measured relative to
// max |true derivative| and, because a high derivative amplifies the rounding of the samples
// themselves, at least to the output size that rounding can reach, max|x| ||W||_inf / h^d (about
// max|true derivative| for d = 0, larger for high d; ||W||_inf from weights(), so only for
// windows whose full weight matrix is cheap).
void ExpectExactOnPolynomial(int window, int order, int degree, double h, double tolerance,
                             bool scale_by_weights = true) {
  const int n = 3 * window + 7;
  const double t0 = -1.3;
  const double t_mid = t0 + 0.45 * (n - 1) * h, width = 0.5 * (n - 1) * h;
  const std::vector<double> c = RandomCoefficients(degree, 1000u * window + 10u * order + degree);
  Eigen::VectorXd x(n);
  for (int i = 0; i < n; ++i) x[i] = PolynomialDerivative(c, t_mid, width, 0, t0 + i * h);
  for (int d = 0; d <= order; ++d) {
    SCOPED_TRACE(testing::Message() << "window " << window << ", order " << order << ", degree "
                                    << degree << ", derivative " << d << ", h " << h);
    const SavitzkyGolayFilter filter(window, order, d);
    const Eigen::VectorXd y = filter.Apply(x, h);
    Eigen::VectorXd truth(n);
    for (int i = 0; i < n; ++i) truth[i] = PolynomialDerivative(c, t_mid, width, d, t0 + i * h);
    double scale = truth.cwiseAbs().maxCoeff();
    if (scale_by_weights) {
      const double gain = filter.weights().cwiseAbs().rowwise().sum().maxCoeff();
      scale = std::max(scale, x.cwiseAbs().maxCoeff() * gain / std::pow(h, d));
    }
    const int M = window / 2;
    const double all = (y - truth).cwiseAbs().maxCoeff() / scale;
    // Edges separately: a wrong edge rule must not hide behind the interior's maximum.
    const double first = (y - truth).head(M).cwiseAbs().maxCoeff() / scale;
    const double last = (y - truth).tail(M).cwiseAbs().maxCoeff() / scale;
    EXPECT_LT(all, tolerance);
    EXPECT_LT(first, tolerance);
    EXPECT_LT(last, tolerance);
  }
}


TEST(SavitzkyGolayFilter, ExactOnPolynomialsUpToItsOrderAtEverySample) {
  const struct {
    int window, order;
  } cases[] = {{3, 0}, {3, 1}, {3, 2}, {5, 2}, {7, 3}, {7, 6}, {9, 4}, {11, 3}, {21, 5}, {31, 6}, {101, 4}};
  for (const auto& c : cases) {
    for (const double h : {1.0, 0.37, 2.5}) {
      ExpectExactOnPolynomial(c.window, c.order, c.order, h, 1e-13);
      if (c.order > 0) ExpectExactOnPolynomial(c.window, c.order, c.order - 1, h, 1e-13);
    }
  }
}

TEST(SavitzkyGolayFilter, NotExactBeyondItsOrder) {
  // Guards the exactness test: a degree N+2 term must leave a visible smoothing error (at the
  // centre an even-order fit is also exact on degree N+1 by symmetry, hence N+2).
  const SavitzkyGolayFilter filter(7, 2);
  Eigen::VectorXd x(21);
  for (int i = 0; i < 21; ++i) x[i] = std::pow(i - 10.0, 4);
  const Eigen::VectorXd y = filter.Apply(x);
  // Centre value of the quadratic fit to n^4 on n = -3..3: sum_k c_k k^4 with c = (-2,3,6,7,6,3,-2)/21.
  EXPECT_NEAR(y[10], (2.0 * (-2.0 * 81 + 3.0 * 16 + 6.0 * 1)) / 21.0, 1e-12);
}

// Classical centre weights (Savitzky and Golay 1964, data order), as integers over a normalizer.
struct ClassicalWeights {
  int window, order, derivative;
  std::vector<double> numerators;
  double normalizer;
};

TEST(SavitzkyGolayFilter, CenterWeightsMatchClassicalTables) {
  const std::vector<ClassicalWeights> tables = {
      {5, 2, 0, {-3, 12, 17, 12, -3}, 35},
      {5, 3, 0, {-3, 12, 17, 12, -3}, 35},
      {7, 2, 0, {-2, 3, 6, 7, 6, 3, -2}, 21},
      {7, 3, 0, {-2, 3, 6, 7, 6, 3, -2}, 21},
      {9, 2, 0, {-21, 14, 39, 54, 59, 54, 39, 14, -21}, 231},
      {9, 3, 0, {-21, 14, 39, 54, 59, 54, 39, 14, -21}, 231},
      {7, 4, 0, {5, -30, 75, 131, 75, -30, 5}, 231},
      {9, 4, 0, {15, -55, 30, 135, 179, 135, 30, -55, 15}, 429},
      {5, 2, 1, {-2, -1, 0, 1, 2}, 10},
      {7, 2, 1, {-3, -2, -1, 0, 1, 2, 3}, 28},
      {9, 2, 1, {-4, -3, -2, -1, 0, 1, 2, 3, 4}, 60},
      {5, 3, 1, {1, -8, 0, 8, -1}, 12},
      {7, 3, 1, {22, -67, -58, 0, 58, 67, -22}, 252},
      {9, 3, 1, {86, -142, -193, -126, 0, 126, 193, 142, -86}, 1188},
      {5, 2, 2, {2, -1, -2, -1, 2}, 7},
      {7, 2, 2, {5, 0, -3, -4, -3, 0, 5}, 42},
      {9, 2, 2, {28, 7, -8, -17, -20, -17, -8, 7, 28}, 462},
  };
  for (const ClassicalWeights& t : tables) {
    SCOPED_TRACE(testing::Message() << "window " << t.window << ", order " << t.order << ", derivative "
                                    << t.derivative);
    const SavitzkyGolayFilter filter(t.window, t.order, t.derivative);
    const Eigen::VectorXd expected = Eigen::Map<const Eigen::VectorXd>(t.numerators.data(), t.window) / t.normalizer;
    const Eigen::VectorXd actual = filter.CenterWeights();
    ASSERT_EQ(actual.size(), t.window);
    EXPECT_LT((actual - expected).cwiseAbs().maxCoeff(), 1e-14);
    EXPECT_EQ(filter.weights().rows(), t.window);
    EXPECT_EQ(filter.weights().cols(), t.window);
    EXPECT_EQ(Eigen::VectorXd(filter.weights().row(t.window / 2).transpose()), actual);
  }
}

TEST(SavitzkyGolayFilter, CenterWeightsMatchScipyReference) {
  const std::string path = std::string(MFDC_TEST_DATA_DIR) + "/savgol_reference.json";
  std::ifstream in(path);
  ASSERT_TRUE(in) << "cannot open " << path;
  const nlohmann::json reference = nlohmann::json::parse(in);
  const auto& cases = reference.at("cases");
  ASSERT_GE(cases.size(), 15u);
  for (const auto& c : cases) {
    const int window = c.at("window"), order = c.at("polyorder"), derivative = c.at("deriv");
    SCOPED_TRACE(testing::Message() << "window " << window << ", order " << order << ", derivative "
                                    << derivative);
    ASSERT_EQ(c.at("delta").get<double>(), 1.0);
    const std::vector<double> expected = c.at("center_coefficients");
    ASSERT_EQ(static_cast<int>(expected.size()), window);
    const Eigen::VectorXd actual = SavitzkyGolayFilter(window, order, derivative).CenterWeights();
    for (int k = 0; k < window; ++k) EXPECT_NEAR(actual[k], expected[k], 1e-12) << "k = " << k;
  }
}

// Apply's blocked (and, for large work, threaded) kernel against the definition
// y[i] = sum_k W(r(i), k) x[s(i) + k] / h^d, straight from weights().
void ExpectApplyMatchesWeights(int window, int order, int derivative, int n, double h) {
  SCOPED_TRACE(testing::Message() << "window " << window << ", order " << order << ", derivative "
                                  << derivative << ", n " << n);
  const SavitzkyGolayFilter filter(window, order, derivative);
  std::mt19937 rng(static_cast<unsigned>(n + window));
  std::normal_distribution<double> normal;
  Eigen::VectorXd x(n);
  for (double& v : x) v = normal(rng);
  const Eigen::VectorXd y = filter.Apply(x, h);
  const int M = window / 2;
  const Eigen::MatrixXd& W = filter.weights();
  Eigen::VectorXd expected(n);
  for (int i = 0; i < n; ++i) {
    int row = M, start = i - M;
    if (i < M) row = i, start = 0;
    if (i >= n - M) row = i - (n - window), start = n - window;
    expected[i] = W.row(row).dot(x.segment(start, window)) / std::pow(h, derivative);
  }
  EXPECT_LT(RelativeError(y, expected), 1e-13);
  Eigen::VectorXd out = Eigen::VectorXd::Constant(n, std::nan(""));
  filter.Apply(x, h, out);
  EXPECT_EQ(out, y);
}

TEST(SavitzkyGolayFilter, ApplyMatchesWeightsAtEveryLength) {
  for (const int extra : {0, 1, 2, 31, 32, 33, 64, 95, 1000}) {
    ExpectApplyMatchesWeights(5, 2, 0, 5 + extra, 1.0);
    ExpectApplyMatchesWeights(7, 3, 1, 7 + extra, 0.1);
    ExpectApplyMatchesWeights(11, 4, 2, 11 + extra, 0.5);
    ExpectApplyMatchesWeights(21, 5, 3, 21 + extra, 2.0);
  }
  // From half width 512 on the interior is convolved by FFT, in blocks of 15,360 outputs here:
  // lengths with one short block, one full one and several, against the same definition.
  for (const int extra : {0, 1, 2, 1000, 15360, 40000}) {
    ExpectApplyMatchesWeights(1025, 3, 0, 1025 + extra, 1.0);
    ExpectApplyMatchesWeights(1025, 4, 1, 1025 + extra, 0.1);
  }
}

TEST(SavitzkyGolayFilter, ThreadedApplyMatchesSerialAndCenterWeights) {
  // Enough work that the interior is split between two threads: (n - 2M) (M + 1) >= 2^23 for the
  // direct kernel (window 801), (n - 2M) 64 >= 2^23 by FFT (window 2001). Every output is computed
  // the same way whatever the split, so the results agree bit for bit.
  for (const auto& [window, n] : {std::pair{801, 50011}, std::pair{2001, 200011}}) {
    const int M = window / 2;
    std::mt19937 rng(7);
    std::normal_distribution<double> normal;
    Eigen::VectorXd x(n);
    for (double& v : x) v = normal(rng);
    for (const int derivative : {0, 1}) {
      SCOPED_TRACE(testing::Message() << "window " << window << ", derivative " << derivative);
      const SavitzkyGolayFilter filter(window, 3, derivative);
      SetThreadCount(1);
      const Eigen::VectorXd serial = filter.Apply(x, 0.5);
      SetThreadCount(2);
      const Eigen::VectorXd threaded = filter.Apply(x, 0.5);
      SetThreadCount(0);
      EXPECT_EQ(serial, threaded);
      const Eigen::VectorXd c = filter.CenterWeights() / std::pow(0.5, derivative);
      Eigen::VectorXd expected(n - 2 * M);
      for (int i = M; i < n - M; ++i) expected[i - M] = c.dot(x.segment(i - M, window));
      EXPECT_LT(RelativeError(threaded.segment(M, n - 2 * M), expected), 1e-13);
    }
  }
}

TEST(SavitzkyGolayFilter, LargeWindowsStayExactOnPolynomials) {
  // Plain relative error: weights() (window^2 doubles) is not built here.
  ExpectExactOnPolynomial(2001, 3, 3, 1e-3, 1e-10, false);
  ExpectExactOnPolynomial(4001, 5, 5, 1.0, 1e-10, false);
}

TEST(SavitzkyGolayFilter, LargeWindowCenterWeightsMatchClosedForms) {
  // Closed forms for half width M, m = -M..M: quadratic (= cubic) smoothing,
  //   c_m = (3 (3M^2 + 3M - 1) - 15 m^2) / ((2M - 1)(2M + 1)(2M + 3)),
  // and linear (= quadratic) first derivative, c_m = 3 m / (M (M + 1)(2M + 1)).
  for (const int M : {2, 5, 50, 1000, 2000}) {
    SCOPED_TRACE(testing::Message() << "M = " << M);
    const double m2 = static_cast<double>(M) * M;
    Eigen::VectorXd smooth(2 * M + 1), slope(2 * M + 1);
    for (int m = -M; m <= M; ++m) {
      smooth[m + M] = (3.0 * (3.0 * m2 + 3.0 * M - 1.0) - 15.0 * m * m) /
                      ((2.0 * M - 1.0) * (2.0 * M + 1.0) * (2.0 * M + 3.0));
      slope[m + M] = 3.0 * m / (M * (M + 1.0) * (2.0 * M + 1.0));
    }
    for (const int order : {2, 3}) {
      EXPECT_LT(RelativeError(SavitzkyGolayFilter(2 * M + 1, order, 0).CenterWeights(), smooth), 1e-12);
    }
    for (const int order : {1, 2}) {
      EXPECT_LT(RelativeError(SavitzkyGolayFilter(2 * M + 1, order, 1).CenterWeights(), slope), 1e-12);
    }
  }
}

template <typename F>
void ExpectInputError(F&& f, const std::string& message) {
  try {
    f();
    ADD_FAILURE() << "no InputError; expected: " << message;
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), message);
  }
}

TEST(SavitzkyGolayFilter, RefusesBadArguments) {
  ExpectInputError([] { SavitzkyGolayFilter(10, 3); }, "SavitzkyGolayFilter: window = 10: expected an odd number >= 3");
  ExpectInputError([] { SavitzkyGolayFilter(1, 0); }, "SavitzkyGolayFilter: window = 1: expected an odd number >= 3");
  ExpectInputError([] { SavitzkyGolayFilter(-3, 0); }, "SavitzkyGolayFilter: window = -3: expected an odd number >= 3");
  ExpectInputError([] { SavitzkyGolayFilter(11, 11); }, "SavitzkyGolayFilter: order = 11: expected 0 <= order < window (11)");
  ExpectInputError([] { SavitzkyGolayFilter(11, -1); }, "SavitzkyGolayFilter: order = -1: expected 0 <= order < window (11)");
  ExpectInputError([] { SavitzkyGolayFilter(11, 3, 4); },
                   "SavitzkyGolayFilter: derivative = 4: expected 0 <= derivative <= order (3)");
  ExpectInputError([] { SavitzkyGolayFilter(11, 3, -1); },
                   "SavitzkyGolayFilter: derivative = -1: expected 0 <= derivative <= order (3)");
  const SavitzkyGolayFilter filter(11, 3);
  ExpectInputError([&] { filter.Apply(Eigen::VectorXd::Ones(7)); },
                   "signal has 7 samples, fewer than the Savitzky-Golay window (11) needs");
  ExpectInputError([&] { filter.Apply(Eigen::VectorXd::Ones(20), 0.0); },
                   "sample spacing h = 0: expected a positive finite number");
  ExpectInputError([&] { filter.Apply(Eigen::VectorXd::Ones(20), -0.5); },
                   "sample spacing h = -0.5: expected a positive finite number");
  ExpectInputError([] { CentralDifference(Eigen::VectorXd::Ones(2), 1.0); },
                   "signal has 2 samples, fewer than the 3 central differences need");
  ExpectInputError([] { CentralDifference(Eigen::VectorXd::Ones(5), std::nan("")); },
                   "sample spacing h = nan: expected a positive finite number");
  // The smallest valid inputs are accepted.
  EXPECT_NO_THROW(SavitzkyGolayFilter(3, 2, 2).Apply(Eigen::VectorXd::Ones(3)));
  EXPECT_NO_THROW(CentralDifference(Eigen::VectorXd::Ones(3), 1.0));
}

TEST(CentralDifference, ExactOnQuadratics) {
  const int n = 17;
  const double h = 0.3, t0 = -2.0;
  Eigen::VectorXd x(n), truth(n);
  for (int i = 0; i < n; ++i) {
    const double t = t0 + i * h;
    x[i] = 2.0 - 3.0 * t + 0.7 * t * t;
    truth[i] = -3.0 + 1.4 * t;
  }
  EXPECT_LT(RelativeError(CentralDifference(x, h), truth), 1e-13);
}

TEST(CentralDifference, SecondOrderConvergentIncludingTheEdges) {
  const auto f = [](double t) { return std::sin(2.0 * t + 0.3); };
  const auto df = [](double t) { return 2.0 * std::cos(2.0 * t + 0.3); };
  double previous_interior = 0.0, previous_first = 0.0, previous_last = 0.0;
  for (int level = 0; level < 5; ++level) {
    const int n = 40 * (1 << level) + 1;  // h = 1 / (n - 1) halves at each level
    const double h = 1.0 / (n - 1);
    Eigen::VectorXd x(n), truth(n);
    for (int i = 0; i < n; ++i) x[i] = f(i * h), truth[i] = df(i * h);
    const Eigen::VectorXd error = (CentralDifference(x, h) - truth).cwiseAbs();
    const double interior = error.segment(1, n - 2).maxCoeff(), first = error[0], last = error[n - 1];
    if (level > 0) {
      SCOPED_TRACE(testing::Message() << "n = " << n);
      EXPECT_NEAR(previous_interior / interior, 4.0, 0.3);
      EXPECT_NEAR(previous_first / first, 4.0, 0.3);
      EXPECT_NEAR(previous_last / last, 4.0, 0.3);
    }
    previous_interior = interior, previous_first = first, previous_last = last;
  }
}

}  // namespace
}  // namespace mfdc
