#include "core/network_file.h"

#include <gtest/gtest.h>

#include <string>

#include "core/error.h"
#include "core/json_input.h"

namespace mfdc {
namespace {

NetworkFile Read(const std::string& text) { return NetworkFileFromJson(ParseJson(text, "network.json"), "network.json"); }

std::string NetworkRefusal(const std::string& text) {
  try {
    Read(text);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(NetworkFile, ReadsOneCouplingOrOnePerAgentAndTheLinearTruth) {
  // As control --logs writes it: a coupling per agent, a nonlinear agent as null in both lists.
  const NetworkFile per_agent = Read(R"({"agents": 3, "inner_coupling": [[[0, 0], [-1.25, -2.5]], null, [[1, 2], [3, 4]]],
    "true_dynamics": [{"A": [[0, 1], [-2, -0.5]], "B": [[0], [1]]}, null, {"A": [[1, 0], [0, 1]], "B": [[2], [3]]}]})");
  ASSERT_EQ(per_agent.inner_coupling.size(), 3u);
  ASSERT_TRUE(per_agent.inner_coupling[0].has_value());
  EXPECT_EQ((*per_agent.inner_coupling[0])(1, 1), -2.5);
  EXPECT_FALSE(per_agent.inner_coupling[1].has_value());
  EXPECT_EQ((*per_agent.inner_coupling[2])(1, 0), 3);
  ASSERT_EQ(per_agent.true_dynamics.size(), 3u);
  EXPECT_EQ(per_agent.true_dynamics[0]->A(1, 0), -2);
  EXPECT_EQ(per_agent.true_dynamics[0]->B.cols(), 1);
  EXPECT_FALSE(per_agent.true_dynamics[1].has_value());
  EXPECT_EQ(per_agent.true_dynamics[2]->B(1, 0), 3);

  const NetworkFile shared = Read(R"({"inner_coupling": [[0.5, 0.2], [0, 0]]})");
  ASSERT_EQ(shared.inner_coupling.size(), 1u);
  EXPECT_EQ((*shared.inner_coupling[0])(0, 1), 0.2);
  EXPECT_TRUE(shared.true_dynamics.empty());
  EXPECT_TRUE(Read("{}").inner_coupling.empty());
}

TEST(NetworkFile, RefusesMalformedFieldsNamingThem) {
  // Read before any identification work; each refusal names the field.
  EXPECT_EQ(NetworkRefusal("[1, 2]"), "network.json: expected a JSON object, found a list of 2 items");
  EXPECT_EQ(NetworkRefusal(R"({"true_dynamics": {"A": [[1]]}})"),
            "network.json: true_dynamics: expected a list of agents, found an object with 1 keys");
  EXPECT_EQ(NetworkRefusal(R"({"inner_coupling": [[1, 2], [3]]})"), "network.json: inner_coupling: row 1 has 1 entries, expected 2");
  EXPECT_EQ(NetworkRefusal(R"({"inner_coupling": [[[1]], [[1, "x"]]]})"),
            "network.json: inner_coupling[1][0][1]: expected a finite number");
  EXPECT_EQ(NetworkRefusal(R"({"true_dynamics": [{"A": [[1]]}]})"),
            "network.json: true_dynamics[0]: expected 'A' and 'B', found an object with 1 keys");
  EXPECT_EQ(NetworkRefusal(R"({"true_dynamics": [{"A": [[1, 0]], "B": [[1]]}]})"),
            "network.json: true_dynamics[0]: expected A n x n and B n x k, found 1x2 and 1x1");
  EXPECT_EQ(NetworkRefusal(R"({"true_dynamics": [7]})"), "network.json: true_dynamics[0]: expected an object, found 7");
}

}  // namespace
}  // namespace mfdc
