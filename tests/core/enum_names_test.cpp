#include "core/enum_names.h"

#include <gtest/gtest.h>

#include "core/agent_dynamics.h"
#include "core/input_hold.h"
#include "core/scenario.h"
#include "core/sparse_model.h"
#include "tests/test_support.h"

namespace mfdc {
namespace {

TEST(EnumNames, CoreTablesRoundTrip) {
  test::ExpectNameTableRoundTrips<InputHold>();
  test::ExpectNameTableRoundTrips<AgentDynamics::Type>();
  test::ExpectNameTableRoundTrips<InputSegment::Type>();
  test::ExpectNameTableRoundTrips<SparseModel::Kind>();
}

TEST(EnumNames, RefusalListsTheTableAndEscapesTheName) {
  EXPECT_EQ(EnumChoices<SparseModel::Kind>(), "dynamics or feedback-law");
  EXPECT_EQ(EnumChoices<InputHold>(), "one of zoh, linear, cubic or auto");
  try {
    ParseEnum<InputHold>("fo\x01h", "--input-hold");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "--input-hold fo\\x01h: expected one of zoh, linear, cubic or auto");
  }
  // Names are matched exactly: no case folding, no prefixes.
  EXPECT_FALSE(FindEnum<InputHold>("ZOH").has_value());
  EXPECT_FALSE(FindEnum<InputHold>("zo").has_value());
  EXPECT_FALSE(FindEnum<InputHold>("").has_value());
}

TEST(EnumNames, ModelFilesAndScenariosReadTheirNamesFromTheTables) {
  nlohmann::json agent = {{"model", "van-der-pol"}, {"mu", 2.0}};
  const AgentDynamics d = AgentDynamics::FromJson(agent, "s.json: agents[0]");
  EXPECT_EQ(d.type, AgentDynamics::Type::kVanDerPol);
  EXPECT_EQ(d.ToJson()["model"], "van-der-pol");
  agent["model"] = "vdp";
  try {
    AgentDynamics::FromJson(agent, "s.json: agents[0]");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "s.json: agents[0].model: expected one of linear, duffing, van-der-pol or pendulum, found 'vdp'");
  }
}

}  // namespace
}  // namespace mfdc
