// Scenario populations: the compact description round-trips through JSON with the same agents,
// small ones expand into explicit agents equal to the draws, and malformed descriptions are
// refused naming the key.
#include <gtest/gtest.h>

#include "core/error.h"
#include "core/scenario.h"

namespace mfdc {
namespace {

nlohmann::json PopulationJson(long long count) {
  nlohmann::json j = nlohmann::json::parse(R"({"format": "mfdc-scenario/1", "sample_time": 0.01, "duration": 1,
    "states": ["x1", "x2"], "inputs": ["u"],
    "inputs_schedule": [{"type": "zero", "t_start": 0, "t_end": 1}],
    "population": {"A": [[-0.1, 2], [-2, -0.1]], "B": [[1], [0]], "spread": 0.3, "seed": 5}})");
  j["population"]["count"] = count;
  return j;
}

TEST(ScenarioPopulation, SmallPopulationsExpandIntoTheirDraws) {
  const Scenario sc = Scenario::FromJson(PopulationJson(50), "pop.json");
  ASSERT_TRUE(sc.population.has_value());
  ASSERT_EQ(sc.agents.size(), 50u);
  EXPECT_EQ(sc.NumAgents(), 50);
  for (Eigen::Index i : {0, 13, 49}) {
    double A[4], x0[2];
    sc.population->Draw(i, A, x0);
    const auto& a = sc.agents[static_cast<size_t>(i)];
    EXPECT_EQ(a.name, "agent" + std::to_string(i));
    EXPECT_EQ(a.dynamics.A(0, 1), A[1]);
    EXPECT_EQ(a.dynamics.A(1, 0), A[2]);
    EXPECT_EQ(a.x0[1], x0[1]);
    EXPECT_EQ(a.states, (std::vector<std::string>{"x1", "x2"}));
  }
  EXPECT_NO_THROW(sc.RequireExpanded("simulate"));
}

TEST(ScenarioPopulation, LargePopulationsStayCompactAndRoundTrip) {
  const Scenario sc = Scenario::FromJson(PopulationJson(3000000), "big.json");
  EXPECT_TRUE(sc.agents.empty());
  EXPECT_EQ(sc.NumAgents(), 3000000);
  try {
    sc.RequireExpanded("simulate");
    ADD_FAILURE() << "a compact population passed for explicit agents";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("3000000"), std::string::npos) << e.what();
  }
  const nlohmann::json j = sc.ToJson();
  EXPECT_LT(j.dump().size(), 1000u);
  const Scenario back = Scenario::FromJson(j, "back.json");
  double A1[4], A2[4], x1[2], x2[2];
  sc.population->Draw(2999999, A1, x1);
  back.population->Draw(2999999, A2, x2);
  for (int c = 0; c < 4; ++c) EXPECT_EQ(A1[c], A2[c]);
  EXPECT_EQ(x1[0], x2[0]);
}

TEST(ScenarioPopulation, MalformedDescriptionsNameTheKey) {
  auto refused = [](nlohmann::json j, const std::string& expected) {
    try {
      Scenario::FromJson(j, "pop.json");
      ADD_FAILURE() << "accepted: " << expected;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  };
  auto j = PopulationJson(10);
  j["population"]["count"] = 0;
  refused(j, "population.count");
  j = PopulationJson(10);
  j["population"]["spread"] = 1.5;
  refused(j, "population.spread");
  j = PopulationJson(10);
  j["agents"] = nlohmann::json::array();
  refused(j, "either 'agents' or 'population'");
  j = PopulationJson(10);
  j["inputs"] = {"u", "v"};
  refused(j, "2 input names");
}

}  // namespace
}  // namespace mfdc
