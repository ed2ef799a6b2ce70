#include "core/json_input.h"

#include <gtest/gtest.h>

#include <string>

#include "core/error.h"
#include "tests/test_support.h"

namespace mfdc {
namespace {

using test::InputRefusal;

TEST(ParseJson, RefusesDeepNestingWithLineAndColumnBeforeParsing) {
  const int depth = 70000;  // deep enough to overflow the stack of a recursive copy or dump
  const std::string deep = "{\n \"fit\": " + std::string(depth, '[') + std::string(depth, ']') + "}";
  const std::string m = InputRefusal([&] { ParseJson(deep, "m.json"); });
  // The 101st bracket: the object is level 1, so the 100th '[' of line 2 (column 9 + 99).
  EXPECT_EQ(m, "m.json:2:108: expected JSON nested at most 100 levels deep, found more");
  const std::string ok = std::string(kMaxJsonDepth, '[') + std::string(kMaxJsonDepth, ']');
  EXPECT_EQ(ParseJson(ok, "ok.json").size(), 1u);
  // Brackets inside strings are not nesting.
  EXPECT_TRUE(ParseJson("{\"a\": \"" + std::string(500, '[') + "\\\"[\"}", "s.json").is_object());
}

TEST(ParseJson, RefusesDuplicateKeysByPath) {
  EXPECT_EQ(InputRefusal([] { ParseJson(R"({"a": [1, {"b": 1, "c": 2, "b": 3}]})", "d.json"); }),
            "d.json: a[1].b: expected each key once in an object, found it twice");
  EXPECT_EQ(InputRefusal([] { ParseJson(R"({"x": 1, "y": {"x": 2}})", "d.json"); }), "");  // other objects
}

TEST(ParseJson, ReportsSyntaxErrorsWithoutLibraryText) {
  const std::string syntax = InputRefusal([] { ParseJson("{\n  \"a\": x}", "s.json"); });
  EXPECT_EQ(syntax.rfind("s.json:2:8: not valid JSON: ", 0), 0u) << syntax;
  const std::string overflow = InputRefusal([] { ParseJson(R"({"a": 1e400})", "o.json"); });
  EXPECT_EQ(overflow.rfind("o.json: not valid JSON: number overflow", 0), 0u) << overflow;
  for (const auto& m : {syntax, overflow}) EXPECT_EQ(m.find("json.exception"), std::string::npos) << m;
}

TEST(JsonFields, IntegersAreWholeAndInRange) {
  EXPECT_EQ(Integer(nlohmann::json(7), "f: n", 1, 10), 7);
  EXPECT_EQ(InputRefusal([] { Integer(nlohmann::json(1.5), "f: n", 1, 10); }), "f: n: expected an integer in 1..10, found 1.5");
  EXPECT_EQ(InputRefusal([] { Integer(nlohmann::json(1e308), "f: n", 1, 10); }),
            "f: n: expected an integer in 1..10, found 1e+308");
  EXPECT_EQ(InputRefusal([] { Integer(nlohmann::json(-1), "f: n", 0, 10); }), "f: n: expected an integer in 0..10, found -1");
  EXPECT_EQ(InputRefusal([] { Integer(nlohmann::json("3"), "f: n", 0, 10); }), "f: n: expected an integer in 0..10, found \"3\"");
  EXPECT_EQ(Member("f:", "a"), "f: a");
  EXPECT_EQ(Member("f: a", "b"), "f: a.b");
}

}  // namespace
}  // namespace mfdc
