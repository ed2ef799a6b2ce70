// Weak (integral) formulation of the regression: exactness on clean simulated data, robustness to
// measurement noise against the strong form, the rows against an independent quadrature, and the
// refusal of bad options.
#include "solvers/weak_form.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "core/candidate_library.h"
#include "core/error.h"
#include "core/parallel_for.h"
#include "core/scenario.h"
#include "solvers/sindy.h"

namespace mfdc {
namespace {

Scenario PaperScenarioForWeakForm() { return Scenario::Load(std::string(MFDC_DATA_DIR) + "/paper/scenario.json"); }

struct AgentLog {
  Eigen::MatrixXd X, U;
  CandidateLibrary library;
  const ScenarioAgent* agent = nullptr;
};

AgentLog Simulated(const Scenario& sc, int a, double t_end) {
  const Eigen::Index m = std::llround(t_end / sc.sample_time) + 1;
  const Eigen::MatrixXd log = SimulateAgent(sc, a, m);
  const auto& agent = sc.agents[static_cast<size_t>(a)];
  return {log.block(0, 1, m, 2), log.block(0, 3, m, 1), CandidateLibrary::FromSpec("paper", agent.states, agent.inputs),
          &agent};
}

// Largest |learned - true| over the library and whether the sparsity patterns agree.
std::pair<double, bool> CompareToTruth(const Eigen::MatrixXd& gamma, const AgentLog& log) {
  const auto truth = log.agent->dynamics.TrueCoefficients(log.agent->states, log.agent->inputs);
  double worst = 0;
  bool pattern = true;
  for (int e = 0; e < 2; ++e)
    for (int j = 0; j < log.library.size(); ++j) {
      const double t = truth[log.agent->states[static_cast<size_t>(e)]].value(log.library.term(j).name, 0.0);
      worst = std::max(worst, std::abs(t - gamma(j, e)));
      pattern &= (t != 0.0) == (gamma(j, e) != 0.0);
    }
  return {worst, pattern};
}

std::pair<double, bool> StrongForm(const AgentLog& log, double h) {
  IdentificationData data{"osc", h, log.X, log.U, log.agent->states, log.agent->inputs};
  SparseModel model;
  IdentifySummary summary;
  EXPECT_TRUE(Identify(IdentifyOptions{}, data, &model, &summary)) << summary.message;
  Eigen::MatrixXd gamma(log.library.size(), 2);
  for (int e = 0; e < 2; ++e)
    for (int j = 0; j < log.library.size(); ++j)
      gamma(j, e) = model.Coefficient(log.agent->states[static_cast<size_t>(e)], log.library.term(j).name);
  return CompareToTruth(gamma, log);
}

TEST(WeakForm, CleanOscillatorRecoversCoefficients) {
  const Scenario sc = PaperScenarioForWeakForm();
  const AgentLog log = Simulated(sc, 0, 10.0);  // 20 switches of the held input
  Eigen::MatrixXd gamma;
  WeakFormSummary summary;
  StlsqSummary stlsq;
  ASSERT_TRUE(IdentifyWeakForm(WeakFormOptions{}, StlsqOptions{}, log.library, log.X, log.U, sc.sample_time, &gamma,
                               &summary, &stlsq))
      << summary.message << " " << stlsq.message;
  EXPECT_EQ(summary.window, 200001 / 50);
  EXPECT_EQ(summary.stride, summary.window / 4);
  EXPECT_EQ(summary.windows, (200001 - summary.window) / summary.stride + 1);
  EXPECT_EQ(summary.input_switches, 20);
  const auto [worst, pattern] = CompareToTruth(gamma, log);
  EXPECT_TRUE(pattern);
  EXPECT_LT(worst, 1e-6);

  // The same quadrature with the inputs taken as continuous misplaces each switch by half a
  // sample: a visible bias, which the held-input quadrature removes.
  WeakFormOptions continuous;
  continuous.zero_order_hold = false;
  Eigen::MatrixXd gamma_c;
  ASSERT_TRUE(IdentifyWeakForm(continuous, StlsqOptions{}, log.library, log.X, log.U, sc.sample_time, &gamma_c,
                               &summary, &stlsq));
  const double worst_c = CompareToTruth(gamma_c, log).first;
  EXPECT_GT(worst_c, 1e-6);
  EXPECT_GT(worst_c, 20 * worst);
}

TEST(WeakForm, NoisyOscillatorBeatsStrongForm) {
  Scenario sc = PaperScenarioForWeakForm();
  sc.noise_std = 1e-2;
  sc.noise_seed = 1;
  const AgentLog log = Simulated(sc, 1, 10.0);
  Eigen::MatrixXd gamma;
  WeakFormSummary summary;
  StlsqSummary stlsq;
  ASSERT_TRUE(IdentifyWeakForm(WeakFormOptions{}, StlsqOptions{}, log.library, log.X, log.U, sc.sample_time, &gamma,
                               &summary, &stlsq));
  const auto [weak_error, weak_pattern] = CompareToTruth(gamma, log);
  const auto [strong_error, strong_pattern] = StrongForm(log, sc.sample_time);
  // Measured: weak 4.0e-4 with the exact pattern; strong (SG window 11, order 3, eq. 7) 0.52
  // with spurious terms.
  EXPECT_TRUE(weak_pattern);
  EXPECT_LT(weak_error, 1e-3);
  EXPECT_FALSE(strong_pattern);
  EXPECT_GT(strong_error, 100 * weak_error);
}

// Independent quadrature: on every interval [t_i, t_{i+1}] the input is u_i, the trapezoid rule
// on phi theta(x, u_i) and on phi' x, then divided by the trapezoid of phi.
Eigen::MatrixXd DirectRows(const CandidateLibrary& library, const Eigen::MatrixXd& X, const Eigen::MatrixXd& U,
                           double h, int window, int stride, int order) {
  const Eigen::Index m = X.rows(), n = X.cols(), k = U.cols();
  const int p = library.size();
  const Eigen::Index windows = (m - window) / stride + 1;
  Eigen::MatrixXd rows = Eigen::MatrixXd::Zero(windows, p + n);
  const double a_len = (window - 1) * h;
  for (Eigen::Index q = 0; q < windows; ++q) {
    const double a = q * stride * h;
    auto phi = [&](double t) { return std::pow(1 - std::pow(2 * (t - a) / a_len - 1, 2), order); };
    auto dphi = [&](double t) {
      const double s = 2 * (t - a) / a_len - 1;
      return order * std::pow(1 - s * s, order - 1) * (-2 * s) * 2 / a_len;
    };
    double mass = 0;
    for (Eigen::Index i = 0; i + 1 < window; ++i) {
      const Eigen::Index g = q * stride + i;
      const double t0 = g * h, t1 = (g + 1) * h;
      mass += h / 2 * (phi(t0) + phi(t1));
      std::vector<double> v0(static_cast<size_t>(n + k)), v1(static_cast<size_t>(n + k));
      for (Eigen::Index c = 0; c < n; ++c) {
        v0[static_cast<size_t>(c)] = X(g, c);
        v1[static_cast<size_t>(c)] = X(g + 1, c);
      }
      for (Eigen::Index c = 0; c < k; ++c) v0[static_cast<size_t>(n + c)] = v1[static_cast<size_t>(n + c)] = U(g, c);
      for (int j = 0; j < p; ++j)
        rows(q, j) += h / 2 * (phi(t0) * library.term(j).Evaluate(v0.data()) + phi(t1) * library.term(j).Evaluate(v1.data()));
      for (Eigen::Index c = 0; c < n; ++c) rows(q, p + c) -= h / 2 * (dphi(t0) * X(g, c) + dphi(t1) * X(g + 1, c));
    }
    rows.row(q) /= mass;
  }
  return rows;
}

TEST(WeakForm, RowsEqualDirectQuadrature) {
  const Eigen::Index m = 200;
  const double h = 0.01;
  Eigen::MatrixXd X(m, 2), U(m, 1);
  for (Eigen::Index i = 0; i < m; ++i) {
    const double t = i * h;
    X(i, 0) = std::sin(3 * t) + 0.3 * t;
    X(i, 1) = std::cos(2 * t) * (1 + t);
    U(i, 0) = (i / 13) % 2 == 0 ? 0.7 : -1.1 + 0.01 * i;  // held, with jumps
  }
  const CandidateLibrary library = CandidateLibrary::FromSpec("paper", {"x1", "x2"}, {"u"});
  WeakFormOptions options;
  options.window = 21;
  options.stride = 7;
  options.test_order = 3;
  WeakFormSummary summary;
  const Eigen::MatrixXd rows = WeakFormRows(options, library, X, U, h, &summary);
  const Eigen::MatrixXd direct = DirectRows(library, X, U, h, 21, 7, 3);
  ASSERT_EQ(rows.rows(), (m - 21) / 7 + 1);
  ASSERT_EQ(rows.rows(), direct.rows());
  EXPECT_LT((rows - direct).cwiseAbs().maxCoeff(), 1e-12 * direct.cwiseAbs().maxCoeff());
  EXPECT_EQ(summary.status, WeakFormSummary::Status::kAssembled);
  EXPECT_EQ(summary.samples_used, (summary.windows - 1) * 7 + 21);

  // The streamed factor is a triangular factor of exactly these rows.
  StreamingQr qr(library.size() + 2);
  ReduceWeakForm(options, library, X, U, h, &qr);
  const Eigen::MatrixXd gram = direct.transpose() * direct;
  EXPECT_LT((qr.R().transpose() * qr.R() - gram).cwiseAbs().maxCoeff(), 1e-12 * gram.cwiseAbs().maxCoeff());
  EXPECT_EQ(qr.rows(), rows.rows());
}

TEST(WeakForm, FactorDoesNotDependOnThreadCount) {
  const Scenario sc = PaperScenarioForWeakForm();
  const AgentLog log = Simulated(sc, 2, 5.0);  // 100,001 samples: several tasks
  WeakFormOptions options;
  options.window = 1001;
  auto factor = [&](int threads) {
    SetThreadCount(threads);
    StreamingQr qr(log.library.size() + 2);
    ReduceWeakForm(options, log.library, log.X, log.U, sc.sample_time, &qr);
    SetThreadCount(0);
    return qr.R();
  };
  const Eigen::MatrixXd one = factor(1), two = factor(2);
  EXPECT_EQ((one - two).cwiseAbs().maxCoeff(), 0.0);
}

void ExpectRefused(const WeakFormOptions& options, const std::string& option) {
  std::string error;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find(option), std::string::npos) << error;
  const CandidateLibrary library = CandidateLibrary::FromSpec("poly:1", {"x1"}, {});
  StreamingQr qr(2);
  try {
    ReduceWeakForm(options, library, Eigen::MatrixXd::Zero(100, 1), Eigen::MatrixXd(100, 0), 0.1, &qr);
    ADD_FAILURE() << "accepted " << option;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(option), std::string::npos) << e.what();
  }
}

TEST(WeakForm, BadOptionsAreRefusedByName) {
  WeakFormOptions o;
  o.window = 3;
  ExpectRefused(o, "WeakFormOptions::window = 3");
  o = {};
  o.stride = -2;
  ExpectRefused(o, "WeakFormOptions::stride = -2");
  o = {};
  o.test_order = 0;
  ExpectRefused(o, "WeakFormOptions::test_order = 0");
  o = {};
  o.window = 101;  // longer than the 100 samples
  const CandidateLibrary library = CandidateLibrary::FromSpec("poly:1", {"x1"}, {});
  StreamingQr qr(2);
  EXPECT_THROW(ReduceWeakForm(o, library, Eigen::MatrixXd::Zero(100, 1), Eigen::MatrixXd(100, 0), 0.1, &qr), InputError);
  try {
    ReduceWeakForm(o, library, Eigen::MatrixXd::Zero(100, 1), Eigen::MatrixXd(100, 0), 0.1, &qr);
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("WeakFormOptions::window = 101"), std::string::npos) << e.what();
  }
  // Fewer windows than terms: reported, not solved.
  o.window = 91;
  o.stride = 5;
  const CandidateLibrary paper = CandidateLibrary::FromSpec("paper", {"x1", "x2"}, {"u"});
  Eigen::MatrixXd gamma;
  WeakFormSummary summary;
  StlsqSummary stlsq;
  Eigen::MatrixXd X = Eigen::MatrixXd::Random(100, 2), U = Eigen::MatrixXd::Random(100, 1);
  EXPECT_FALSE(IdentifyWeakForm(o, StlsqOptions{}, paper, X, U, 0.1, &gamma, &summary, &stlsq));
  EXPECT_EQ(summary.status, WeakFormSummary::Status::kTooFewWindows);
  EXPECT_NE(summary.message.find("2 windows"), std::string::npos) << summary.message;
}

}  // namespace
}  // namespace mfdc
