// End-to-end identification (Section II): simulated logs -> smoothing -> derivatives -> library
// -> Algorithm 1, checked against the true coefficients and against the paper's Table I.
#include "solvers/sindy.h"

#include <gtest/gtest.h>

#include "tests/test_support.h"

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "core/error.h"
#include "core/scenario.h"

namespace mfdc {
namespace {

using test::AgentDataUpTo;

Scenario PaperScenario() { return Scenario::Load(std::string(MFDC_DATA_DIR) + "/paper/scenario.json"); }


// Largest |learned - true| over every term of the library and whether the patterns agree.
std::pair<double, bool> CompareToTruth(const SparseModel& model, const AgentDynamics& truth) {
  const auto t = truth.TrueCoefficients(model.states(), model.inputs());
  double worst = 0;
  bool pattern = true;
  for (const auto& eq : model.states())
    for (const auto& term : model.library().Names()) {
      const double tv = t[eq].value(term, 0.0), mv = model.Coefficient(eq, term);
      worst = std::max(worst, std::abs(tv - mv));
      pattern &= (tv != 0.0) == (mv != 0.0);
    }
  return {worst, pattern};
}

std::map<std::string, double> PaperTable() {
  std::ifstream in(std::string(MFDC_DATA_DIR) + "/paper/table1.csv");
  std::map<std::string, double> table;
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string osc, eq, term, value;
    std::getline(ss, osc, ',');
    std::getline(ss, eq, ',');
    std::getline(ss, term, ',');
    std::getline(ss, value, ',');
    table[osc + "|" + eq + "|" + term] = std::stod(value);
  }
  return table;
}

TEST(Identify, PaperCaseReachesTruthTo1e6AndBeatsTableI) {
  const Scenario sc = PaperScenario();
  const auto paper = PaperTable();
  ASSERT_EQ(paper.size(), 15u);
  for (int a = 0; a < 3; ++a) {
    const auto data = AgentDataUpTo(sc, a, sc.identification_t_end);
    ASSERT_EQ(data.X.rows(), 500001);
    SparseModel model;
    IdentifySummary summary;
    ASSERT_TRUE(Identify(IdentifyOptions{}, data, &model, &summary)) << summary.message;
    EXPECT_EQ(summary.input_jumps, 50);  // a switch every 0.5 s, and the switch to the sinusoid at t = 25
    const auto [worst, pattern] = CompareToTruth(model, sc.agents[static_cast<size_t>(a)].dynamics);
    EXPECT_TRUE(pattern) << model.Equations();
    EXPECT_LT(worst, 1e-6) << model.Equations();
    // Regression against Table I: the same pattern, each coefficient closer to the truth.
    const auto truth = sc.agents[static_cast<size_t>(a)].dynamics.TrueCoefficients(model.states(), model.inputs());
    for (const auto& eq : model.states())
      for (const auto& term : model.library().Names()) {
        const auto it = paper.find(data.source + "|" + eq + "|" + term);
        const double p = it == paper.end() ? 0.0 : it->second;
        const double m = model.Coefficient(eq, term), t = truth[eq].value(term, 0.0);
        EXPECT_EQ(p != 0.0, m != 0.0) << data.source << " " << eq << " " << term;
        if (p != 0.0) {
          EXPECT_LT(std::abs(m - t), std::abs(p - t)) << data.source << " " << eq << " " << term;
        }
      }
  }
}

TEST(Identify, SplittingAtInputJumpsIsWhatMakesTheFitExact) {
  const Scenario sc = PaperScenario();
  const auto data = AgentDataUpTo(sc, 0, 5.0);
  IdentifyOptions split, straddle;
  straddle.split_at_input_jumps = false;
  SparseModel a, b;
  IdentifySummary sa, sb;
  ASSERT_TRUE(Identify(split, data, &a, &sa));
  ASSERT_TRUE(Identify(straddle, data, &b, &sb));
  const double ea = CompareToTruth(a, sc.agents[0].dynamics).first;
  const double eb = CompareToTruth(b, sc.agents[0].dynamics).first;
  EXPECT_LT(ea, 1e-7);
  EXPECT_GT(eb, 100 * ea);  // stencils across the kinks bias the fit by orders of magnitude
}

TEST(Identify, DenseSparseQrAndReducedBackendsAgree) {
  const Scenario sc = PaperScenario();
  const auto data = AgentDataUpTo(sc, 1, 4.0);
  std::vector<Eigen::MatrixXd> gammas;
  for (auto backend : {LeastSquaresBackend::kReduced, LeastSquaresBackend::kDense, LeastSquaresBackend::kSparseQr}) {
    IdentifyOptions o;
    o.stlsq.backend = backend;
    SparseModel model;
    IdentifySummary summary;
    ASSERT_TRUE(Identify(o, data, &model, &summary)) << summary.message;
    gammas.push_back(model.coefficients());
  }
  EXPECT_LT((gammas[0] - gammas[1]).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((gammas[1] - gammas[2]).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_TRUE(((gammas[1].array() != 0) == (gammas[2].array() != 0)).all());
}

Scenario NonlinearScenario(const std::string& agent_json, const std::string& states = R"(["x1", "x2"])") {
  const std::string text = R"({"format": "mfdc-scenario/1", "sample_time": 1e-3, "duration": 40,
    "states": )" + states + R"(, "inputs": ["u"],
    "inputs_schedule": [{"type": "random", "t_start": 0, "t_end": 40, "hold": 0.4, "amplitude": 2, "seed": 3}],
    "agents": [)" + agent_json + "]}";
  return Scenario::FromJson(nlohmann::json::parse(text), "test");
}

// Identifies the one agent of a nonlinear scenario and checks pattern and coefficients.
SparseModel ExpectRecovered(const std::string& agent_json, const std::string& library = "paper") {
  const Scenario sc = NonlinearScenario(agent_json);
  IdentifyOptions o;
  o.library = library;
  SparseModel model;
  IdentifySummary summary;
  EXPECT_TRUE(Identify(o, AgentDataUpTo(sc, 0, 40), &model, &summary)) << summary.message;
  const auto [worst, pattern] = CompareToTruth(model, sc.agents[0].dynamics);
  EXPECT_TRUE(pattern) << model.Equations();
  EXPECT_LT(worst, 1e-3) << model.Equations();
  return model;
}

TEST(Identify, DuffingCubicTermRecovered) {
  const SparseModel m = ExpectRecovered(R"({"name": "duffing", "model": "duffing", "x0": [0.5, 0]})");
  EXPECT_NEAR(m.Coefficient("x2", "x1^3"), -1.0, 1e-3);
}

TEST(Identify, PendulumSineTermRecovered) {
  const SparseModel m =
      ExpectRecovered(R"({"name": "pendulum", "model": "pendulum", "x0": [1.5, 0]})", "const,poly:1,input,trig:1");
  EXPECT_NEAR(m.Coefficient("x2", "sin(x1)"), -4.0, 1e-3);
}

TEST(Identify, VanDerPolRecovered) {
  const SparseModel m = ExpectRecovered(R"({"name": "vdp", "model": "van-der-pol", "x0": [1, 0]})");
  EXPECT_NEAR(m.Coefficient("x2", "x1^2*x2"), -1.0, 1e-3);
}

TEST(Identify, FeedbackLawOfEq11) {
  // u = -0.5 x1 + 0.25 x2^2 regressed on Theta(X) (eq. 12, no input terms).
  const int m = 20001;
  IdentificationData d;
  d.source = "feedback";
  d.h = 1e-3;
  d.X.resize(m, 2);
  d.U.resize(m, 1);
  for (int i = 0; i < m; ++i) {
    const double t = i * d.h;
    d.X(i, 0) = std::sin(t) + 0.3 * std::cos(3.1 * t);
    d.X(i, 1) = std::cos(0.7 * t);
    d.U(i, 0) = -0.5 * d.X(i, 0) + 0.25 * d.X(i, 1) * d.X(i, 1);
  }
  d.states = {"x1", "x2"};
  d.inputs = {"u"};
  IdentifyOptions o;
  o.target = RegressionTarget::kInputs;
  o.sg_window = 1;
  SparseModel model;
  IdentifySummary summary;
  ASSERT_TRUE(Identify(o, d, &model, &summary)) << summary.message;
  EXPECT_EQ(model.kind(), SparseModel::Kind::kFeedbackLaw);
  EXPECT_EQ(model.library().size(), 10);
  EXPECT_NEAR(model.Coefficient("u", "x1"), -0.5, 1e-12);
  EXPECT_NEAR(model.Coefficient("u", "x2^2"), 0.25, 1e-12);
  EXPECT_EQ(model.NumActiveTerms(), 2);
  EXPECT_NE(model.Equations().find("u = -0.5 x1 + 0.25 x2^2"), std::string::npos) << model.Equations();
}

TEST(Identify, ConstantInputIsReportedAsRankDeficient) {
  const std::string text = R"({"format": "mfdc-scenario/1", "sample_time": 1e-3, "duration": 10,
    "inputs_schedule": [{"type": "step", "t_start": 0, "t_end": 10, "value": 0.7}],
    "agents": [{"name": "osc", "model": "linear", "A": [[-0.1, 2], [-2, -0.1]], "B": [[1], [0]], "x0": [1, 0]}]})";
  const Scenario sc = Scenario::FromJson(nlohmann::json::parse(text), "test");
  const auto data = AgentDataUpTo(sc, 0, 10);
  SparseModel model;
  IdentifySummary summary;
  EXPECT_FALSE(Identify(IdentifyOptions{}, data, &model, &summary));
  EXPECT_EQ(summary.stlsq.status, StlsqSummary::Status::kRankDeficient);
  EXPECT_FALSE(summary.ok());
  EXPECT_EQ(summary.status, IdentifySummary::Status::kFailed);
  EXPECT_NE(summary.message.find("'1'"), std::string::npos) << summary.message;
  EXPECT_NE(summary.message.find("'u'"), std::string::npos) << summary.message;
}

TEST(Identify, TooFewSamplesForTheFilterIsRefused) {
  IdentificationData d{"short.csv", 0.1, Eigen::MatrixXd::Random(7, 2), Eigen::MatrixXd::Random(7, 1), {"x1", "x2"}, {"u"}};
  SparseModel model;
  IdentifySummary summary;
  try {
    Identify(IdentifyOptions{}, d, &model, &summary);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("short.csv: 7 samples, fewer than the 11"), std::string::npos) << e.what();
  }
}

TEST(Identify, ModelSimulatesItselfAndValidationErrorIsTiny) {
  const Scenario sc = PaperScenario();
  const auto train = AgentDataUpTo(sc, 2, 5.0);
  SparseModel model;
  IdentifySummary summary;
  ASSERT_TRUE(Identify(IdentifyOptions{}, train, &model, &summary));
  // Validate on a longer stretch than the training one.
  const auto all = AgentDataUpTo(sc, 2, 10.0);
  const Eigen::VectorXd rmse = SimulationRmse(model, all);
  EXPECT_LT(rmse.maxCoeff(), 1e-6);
  // A deliberately wrong model is visibly worse.
  Eigen::MatrixXd g = model.coefficients();
  g(model.library().IndexOf("u"), 0) *= 1.01;
  const SparseModel wrong(SparseModel::Kind::kDynamics, model.library(), model.inputs(), g);
  EXPECT_GT(SimulationRmse(wrong, all).maxCoeff(), 1e-4);
  // dx1/dt = 50 x1 leaves any bound within a second: the simulation stops there, short of the
  // log, and the errors are infinite; the trajectory's rows after the divergence are NaN, not
  // read from past its end (a finding of the sanitized mutation campaign).
  Eigen::MatrixXd runaway = Eigen::MatrixXd::Zero(model.library().size(), 2);
  runaway(model.library().IndexOf("x1"), 0) = 50;
  const SparseModel unstable(SparseModel::Kind::kDynamics, model.library(), model.inputs(), runaway);
  Eigen::MatrixXd sim;
  const Eigen::VectorXd infinite = SimulationRmse(unstable, all, &sim);
  EXPECT_TRUE(std::isinf(infinite[0]) && std::isinf(infinite[1])) << infinite.transpose();
  ASSERT_EQ(sim.rows(), all.X.rows());
  EXPECT_TRUE(std::isnan(sim(sim.rows() - 1, 0)));
  EXPECT_EQ(sim(0, 0), all.X(0, 0));
}

}  // namespace
}  // namespace mfdc

namespace mfdc {
namespace {

TEST(Identify, NoisyPaperCaseKeepsPatternWithin1e3) {
  // Measurement noise std 1e-3 on the states; a wider smoothing window (201 samples, 10 ms)
  // keeps the derivative's noise down while the oscillators (periods of seconds) stay exact.
  Scenario sc = PaperScenario();
  sc.noise_std = 1e-3;
  sc.noise_seed = 17;
  IdentifyOptions o;
  o.sg_window = 201;
  for (int a = 0; a < 3; ++a) {
    const auto data = AgentDataUpTo(sc, a, sc.identification_t_end);
    SparseModel model;
    IdentifySummary summary;
    ASSERT_TRUE(Identify(o, data, &model, &summary)) << summary.message;
    const auto [worst, pattern] = CompareToTruth(model, sc.agents[static_cast<size_t>(a)].dynamics);
    EXPECT_TRUE(pattern) << model.Equations();
    EXPECT_LT(worst, 1e-3) << model.Equations();
  }
}

}  // namespace
}  // namespace mfdc
