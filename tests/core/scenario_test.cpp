#include "core/scenario.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "core/error.h"
#include "core/json_input.h"
#include "tests/test_support.h"

namespace mfdc {
namespace {

std::string ScenarioRefusal(const std::string& extra, const std::string& name = "\"a\"") {
  const std::string text = R"({"format": "mfdc-scenario/1", "sample_time": 0.01, "duration": 1)" + extra +
                           R"(, "agents": [{"name": )" + name + R"(, "A": [[-1, 0], [0, -1]], "B": [[1], [0]]}]})";
  return test::InputRefusal([&] { Scenario::FromJson(ParseJson(text, "s.json"), "s.json"); });
}

TEST(ScenarioRules, GarbageNumbersAreRefusedByPath) {
  EXPECT_EQ(ScenarioRefusal(""), "");
  EXPECT_EQ(ScenarioRefusal(R"(, "substeps": 4)"), "");
  EXPECT_EQ(ScenarioRefusal(R"(, "substeps": 1.5)"), "s.json: substeps: expected an integer in 1..1000, found 1.5");
  EXPECT_EQ(ScenarioRefusal(R"(, "substeps": 1e7)"), "s.json: substeps: expected an integer in 1..1000, found 10000000.0");
  EXPECT_EQ(ScenarioRefusal(R"(, "noise": {"seed": -1})"),
            "s.json: noise.seed: expected an integer in 0..9223372036854775807, found -1");
  EXPECT_EQ(ScenarioRefusal(R"(, "noise": {"seed": 2.5})"),
            "s.json: noise.seed: expected an integer in 0..9223372036854775807, found 2.5");
  EXPECT_EQ(ScenarioRefusal(R"(, "inputs_schedule": [{"type": "random", "seed": -4}])"),
            "s.json: inputs_schedule[0].seed: expected an integer in 0..9223372036854775807, found -4");
  EXPECT_EQ(ScenarioRefusal(R"(, "identification": {"t_end": -3})"),
            "s.json: identification.t_end: expected a time in (0, duration = 1], found -3");
  EXPECT_EQ(ScenarioRefusal(R"(, "noise": 3)"), "s.json: noise: expected an object, found 3");
  EXPECT_EQ(ScenarioRefusal(R"(, "inputs_schedule": [{"type": 5}])"),
            "s.json: inputs_schedule[0].type: expected a string, found 5");
}

TEST(ScenarioRules, AgentNamesAreSafeFileNames) {
  EXPECT_EQ(ScenarioRefusal("", "\"osc-1.a_B\""), "");
  const std::vector<std::string> bad_names = {R"("../x")", R"("/tmp/x")", R"("")", R"("a\nb")", R"("a\u0000b")",
                                             R"(".x")", R"("a/b")", "\"" + std::string(101, 'a') + "\""};
  for (const std::string& bad : bad_names) {
    const std::string m = ScenarioRefusal("", bad);
    EXPECT_EQ(m.rfind("s.json: agents[0].name: expected 1 to 100 characters of [A-Za-z0-9._-]", 0), 0u) << bad << ": " << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  }
}

TEST(ScenarioRules, AnUndrawablePopulationNamesTheFile) {
  // A unstable for every draw: the expansion fails on agent 0, and the message says where.
  const std::string text = R"({"format": "mfdc-scenario/1", "population": {"count": 3, "A": [[1, 0], [0, 1]], "B": [[1], [0]]}})";
  try {
    Scenario::FromJson(ParseJson(text, "p.json"), "p.json");
    FAIL();
  } catch (const NumericalError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("p.json: population agent 0: no stable, controllable draw", 0), 0u) << e.what();
  }
}
// An undamped harmonic oscillator, x1' = x2, x2' = -w^2 x1, from x0 = (1, 0): x1 = cos(w t),
// x2 = -w sin(w t).
Scenario Harmonic(double noise_std, std::uint64_t seed = 3) {
  const std::string text = R"({"format": "mfdc-scenario/1", "sample_time": 0.001, "duration": 2, "substeps": 2,
      "noise": {"std": )" + std::to_string(noise_std) + R"(, "seed": )" + std::to_string(seed) + R"(},
      "agents": [{"name": "h", "A": [[0, 1], [-9, 0]], "B": [[0], [0]], "x0": [1, 0]}]})";
  return Scenario::FromJson(ParseJson(text, "h.json"), "h.json");
}

TEST(SimulateAgent, FollowsTheClosedFormOnAUniformTimeColumn) {
  const Scenario sc = Harmonic(0);
  ASSERT_EQ(sc.NumSamples(), 2001);
  const Eigen::MatrixXd log = SimulateAgent(sc, 0);
  ASSERT_EQ(log.rows(), 2001);
  ASSERT_EQ(log.cols(), 4);  // t, x1, x2, u
  double worst = 0;
  for (Eigen::Index i = 0; i < log.rows(); ++i) {
    const double t = log(i, 0);
    EXPECT_NEAR(t, 0.001 * static_cast<double>(i), 1e-15);
    worst = std::max({worst, std::abs(log(i, 1) - std::cos(3 * t)), std::abs(log(i, 2) + 3 * std::sin(3 * t))});
  }
  // RK4 with h = 5e-4 on w = 3: global error about (w h)^4 w t / 120, below 1e-12 here.
  EXPECT_LT(worst, 1e-11);
  EXPECT_GT(worst, 0.0);  // an integrator, not the closed form itself
  // A prefix of the log is the log's first rows.
  const Eigen::MatrixXd head = SimulateAgent(sc, 0, 100);
  EXPECT_EQ(head, log.topRows(100));
}

TEST(SimulateAgent, NoiseIsOnTheStatesOnlyWithTheGivenSpreadAndSeed) {
  const Eigen::MatrixXd clean = SimulateAgent(Harmonic(0), 0);
  const Eigen::MatrixXd noisy = SimulateAgent(Harmonic(0.01), 0);
  EXPECT_EQ(noisy.col(0), clean.col(0));
  EXPECT_EQ(noisy.col(3), clean.col(3));
  const Eigen::ArrayXXd error = noisy.middleCols(1, 2) - clean.middleCols(1, 2);
  const double std = std::sqrt(error.square().mean());
  EXPECT_NEAR(std, 0.01, 0.0005);  // 4,002 draws: the sample std is within 2 % of 0.01
  EXPECT_LT(std::abs(error.mean()), 0.001);
  EXPECT_EQ(SimulateAgent(Harmonic(0.01), 0), noisy);     // the same seed, the same log
  EXPECT_NE(SimulateAgent(Harmonic(0.01, 4), 0), noisy);  // another seed, another log
}

TEST(Scenario, JsonFormReadsBackToTheSameLogs) {
  const Scenario sc = Harmonic(0.01);
  const Scenario again = Scenario::FromJson(sc.ToJson(), "again");
  EXPECT_EQ(SimulateAgent(again, 0), SimulateAgent(sc, 0));
  EXPECT_EQ(AgentLogColumns(again.agents[0]), (std::vector<std::string>{"t", "x1", "x2", "u"}));
}

}  // namespace
}  // namespace mfdc
