#include "core/json_input.h"

#include <gtest/gtest.h>

#include <string>

#include "core/atomic_file.h"
#include "core/echo.h"
#include "core/error.h"
#include "core/scenario.h"

namespace mfdc {
namespace {

// The InputError message of f(), or "" when it does not throw.
template <typename F>
std::string Refusal(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Echo, EscapesNonPrintableBytesAndCuts) {
  // Well-formed UTF-8 stays (column names may be Greek); control bytes, C1 controls and bytes of
  // no character are escaped.
  EXPECT_EQ(Echo(std::string("a\0b\n\x1b[1m\xce\xb8\xff\xc3(\xc2\x85", 15)), "a\\x00b\\x0a\\x1b[1m\xce\xb8\\xff\\xc3(\\xc2\\x85");
  EXPECT_EQ(Echo(std::string(100, 'y'), 10), "yyyyyyyyyy... (100 bytes)");
  EXPECT_EQ(Echo("\xce\xb8\xce\xb8\xce\xb8", 5), "\xce\xb8\xce\xb8... (6 bytes)");  // cut between characters
  const std::string once = Echo("tab\there");
  EXPECT_EQ(Echo(once), once);  // idempotent: safe to apply where a message leaves the program
}

TEST(ParseJson, RefusesDeepNestingWithLineAndColumnBeforeParsing) {
  const int depth = 70000;  // deep enough to overflow the stack of a recursive copy or dump
  const std::string deep = "{\n \"fit\": " + std::string(depth, '[') + std::string(depth, ']') + "}";
  const std::string m = Refusal([&] { ParseJson(deep, "m.json"); });
  // The 101st bracket: the object is level 1, so the 100th '[' of line 2 (column 9 + 99).
  EXPECT_EQ(m, "m.json:2:108: expected JSON nested at most 100 levels deep, found more");
  const std::string ok = std::string(kMaxJsonDepth, '[') + std::string(kMaxJsonDepth, ']');
  EXPECT_EQ(ParseJson(ok, "ok.json").size(), 1u);
  // Brackets inside strings are not nesting.
  EXPECT_TRUE(ParseJson("{\"a\": \"" + std::string(500, '[') + "\\\"[\"}", "s.json").is_object());
}

TEST(ParseJson, RefusesDuplicateKeysByPath) {
  EXPECT_EQ(Refusal([] { ParseJson(R"({"a": [1, {"b": 1, "c": 2, "b": 3}]})", "d.json"); }),
            "d.json: a[1].b: expected each key once in an object, found it twice");
  EXPECT_EQ(Refusal([] { ParseJson(R"({"x": 1, "y": {"x": 2}})", "d.json"); }), "");  // other objects
}

TEST(ParseJson, ReportsSyntaxErrorsWithoutLibraryText) {
  const std::string syntax = Refusal([] { ParseJson("{\n  \"a\": x}", "s.json"); });
  EXPECT_EQ(syntax.rfind("s.json:2:8: not valid JSON: ", 0), 0u) << syntax;
  const std::string overflow = Refusal([] { ParseJson(R"({"a": 1e400})", "o.json"); });
  EXPECT_EQ(overflow.rfind("o.json: not valid JSON: number overflow", 0), 0u) << overflow;
  for (const auto& m : {syntax, overflow}) EXPECT_EQ(m.find("json.exception"), std::string::npos) << m;
}

TEST(JsonFields, IntegersAreWholeAndInRange) {
  EXPECT_EQ(Integer(nlohmann::json(7), "f: n", 1, 10), 7);
  EXPECT_EQ(Refusal([] { Integer(nlohmann::json(1.5), "f: n", 1, 10); }), "f: n: expected an integer in 1..10, found 1.5");
  EXPECT_EQ(Refusal([] { Integer(nlohmann::json(1e308), "f: n", 1, 10); }),
            "f: n: expected an integer in 1..10, found 1e+308");
  EXPECT_EQ(Refusal([] { Integer(nlohmann::json(-1), "f: n", 0, 10); }), "f: n: expected an integer in 0..10, found -1");
  EXPECT_EQ(Refusal([] { Integer(nlohmann::json("3"), "f: n", 0, 10); }), "f: n: expected an integer in 0..10, found \"3\"");
  EXPECT_EQ(Member("f:", "a"), "f: a");
  EXPECT_EQ(Member("f: a", "b"), "f: a.b");
}

std::string ScenarioRefusal(const std::string& extra, const std::string& name = "\"a\"") {
  const std::string text = R"({"format": "mfdc-scenario/1", "sample_time": 0.01, "duration": 1)" + extra +
                           R"(, "agents": [{"name": )" + name + R"(, "A": [[-1, 0], [0, -1]], "B": [[1], [0]]}]})";
  return Refusal([&] { Scenario::FromJson(ParseJson(text, "s.json"), "s.json"); });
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
  EXPECT_TRUE(IsSafeFileName("a"));
  EXPECT_FALSE(IsSafeFileName(".."));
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

}  // namespace
}  // namespace mfdc
