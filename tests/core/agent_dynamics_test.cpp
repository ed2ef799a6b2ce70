#include "core/agent_dynamics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "core/error.h"

namespace mfdc {
namespace {

// f(x, u) written out here from the formulas of core/agent_dynamics.h's header comment.
Eigen::Vector2d Oscillator(const AgentDynamics& d, const Eigen::Vector2d& x, double u) {
  switch (d.type) {
    case AgentDynamics::Type::kDuffing:
      return {x[1], -d.delta * x[1] - d.alpha * x[0] - d.beta * x[0] * x[0] * x[0] + d.gain * u};
    case AgentDynamics::Type::kVanDerPol: return {x[1], d.mu * (1 - x[0] * x[0]) * x[1] - x[0] + d.gain * u};
    case AgentDynamics::Type::kPendulum: return {x[1], -d.omega2 * std::sin(x[0]) - d.damping * x[1] + d.gain * u};
    case AgentDynamics::Type::kLinear: break;
  }
  return {NAN, NAN};
}

// The value of a canonical term ("x1", "x1^3", "x1^2*x2", "sin(x1)", "u") at (x1, x2, u).
double TermValue(const std::string& name, const Eigen::Vector2d& x, double u) {
  if (name == "x1") return x[0];
  if (name == "x2") return x[1];
  if (name == "u") return u;
  if (name == "x1^3") return x[0] * x[0] * x[0];
  if (name == "x1^2*x2") return x[0] * x[0] * x[1];
  if (name == "sin(x1)") return std::sin(x[0]);
  ADD_FAILURE() << "unexpected term " << name;
  return NAN;
}

TEST(AgentDynamics, OscillatorsEvaluateTheirFormulasAndTheirTrueCoefficients) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> value(-2, 2);
  for (const char* text : {R"({"model": "duffing", "alpha": 1.3, "beta": 0.4, "delta": 0.05, "gain": 2})",
                           R"({"model": "van-der-pol", "mu": 2.5, "gain": 0.5})",
                           R"({"model": "pendulum", "omega2": 9.81, "damping": 0.3, "gain": 1.5})"}) {
    const AgentDynamics d = AgentDynamics::FromJson(nlohmann::json::parse(text), "agent");
    ASSERT_EQ(d.num_states(), 2);
    ASSERT_EQ(d.num_inputs(), 1);
    const nlohmann::json truth = d.TrueCoefficients({"x1", "x2"}, {"u"});
    // The JSON form reads back to the same dynamics.
    const AgentDynamics again = AgentDynamics::FromJson(d.ToJson(), "again");
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::Vector2d x(value(rng), value(rng));
      const double u = value(rng);
      Eigen::Vector2d dx, dx_again;
      d.Evaluate(x.data(), &u, dx.data());
      again.Evaluate(x.data(), &u, dx_again.data());
      const Eigen::Vector2d expected = Oscillator(d, x, u);
      EXPECT_NEAR(dx[0], expected[0], 1e-14 * (1 + std::abs(expected[0]))) << text;
      EXPECT_NEAR(dx[1], expected[1], 1e-13 * (1 + std::abs(expected[1]))) << text;
      EXPECT_EQ(dx, dx_again) << text;
      // The coefficients that identification is checked against give the same f.
      for (int k = 0; k < 2; ++k) {
        double sum = 0;
        for (const auto& [term, c] : truth[k == 0 ? "x1" : "x2"].items()) sum += c.get<double>() * TermValue(term, x, u);
        EXPECT_NEAR(sum, dx[k], 1e-12 * (1 + std::abs(dx[k]))) << text << " equation " << k + 1;
      }
    }
  }
}

TEST(AgentDynamics, LinearAgentsAreAxPlusBuAndRefuseMismatchedShapes) {
  const AgentDynamics d =
      AgentDynamics::FromJson(nlohmann::json::parse(R"({"A": [[0, 1, 0], [0, 0, 1], [-1, -2, -3]], "B": [[0, 1], [0, 0], [1, 0]]})"), "a");
  ASSERT_EQ(d.num_states(), 3);
  ASSERT_EQ(d.num_inputs(), 2);
  const Eigen::Vector3d x(0.5, -1, 2);
  const Eigen::Vector2d u(3, -4);
  Eigen::Vector3d dx;
  d.Evaluate(x.data(), u.data(), dx.data());
  EXPECT_EQ(dx, Eigen::Vector3d(-1 - 4, 2, -0.5 + 2 - 6 + 3));
  const auto refusal = [](const char* text) {
    try {
      AgentDynamics::FromJson(nlohmann::json::parse(text), "s.json: agents[1]");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(refusal(R"({"A": [[1, 2]], "B": [[1]]})"), "s.json: agents[1].A: is 1x2, expected square");
  EXPECT_EQ(refusal(R"({"A": [[1]], "B": [[1], [2]]})"), "s.json: agents[1].B: has 2 rows, expected 1 (the rows of A)");
  EXPECT_EQ(refusal(R"({"A": [[1]]})"), "s.json: agents[1]: a linear agent needs 'A' and 'B'");
  EXPECT_EQ(refusal(R"({"model": "lorenz"})"),
            "s.json: agents[1].model: expected one of linear, duffing, van-der-pol or pendulum, found 'lorenz'");
}

}  // namespace
}  // namespace mfdc
