// CSV logs that are refused, each refusal naming file:line:column and what was expected.
#include "core/csv_log.h"

#include <gtest/gtest.h>

#include <string>

#include "core/error.h"
#include "tests/core/csv_log_cases.h"

namespace mfdc {
namespace {

using test::NoTime;
using test::ParseError;

// Refusals: each names file:line:column and what was expected.

TEST(CsvLog, RefusesNonNumericToken) {
  const std::string error = ParseError("t,x1,x2\n0,1,2\n0.1,abc,3\n");
  EXPECT_NE(error.find("sample.csv:3:5: expected a number in column 'x1', found 'abc'"), std::string::npos) << error;
  // A number followed by garbage is not a number either; blanks before it move the column.
  const std::string tail = ParseError("t,x1,x2\n0,1,2\n0.1, \t2.5x ,3\n");
  EXPECT_NE(tail.find("sample.csv:3:7: expected a number in column 'x1', found '2.5x'"), std::string::npos) << tail;
  const std::string inner = ParseError("t,x1,x2\n0,1,2\n0.1,2,3 4\n");
  EXPECT_NE(inner.find("sample.csv:3:7: expected a number in column 'x2', found '3 4'"), std::string::npos) << inner;
  const std::string quoted = ParseError("t,x\n0,\"1\"\n1,2\n");
  EXPECT_NE(quoted.find("sample.csv:2:3: expected a number in column 'x', found '\"1\"'"), std::string::npos) << quoted;
  const std::string sign = ParseError("t,x\n0,1\n1,+-2\n");
  EXPECT_NE(sign.find("sample.csv:3:3: expected a number in column 'x', found '+-2'"), std::string::npos) << sign;
}

TEST(CsvLog, ColumnCountsCharactersNotBytes) {
  // θ and µ are 2 bytes each in UTF-8 but one character in an editor.
  const std::string token = ParseError("t,\xCE\xB8,x\n0,1\xC2\xB5,zz\n");
  EXPECT_NE(token.find("sample.csv:2:3: expected a number in column '\xCE\xB8', found '1\xC2\xB5'"), std::string::npos)
      << token;
  // "1,µµ,2," is 7 characters (9 bytes): the surplus field starts at character 8.
  const std::string extra = ParseError("t,x,y\n1,\xC2\xB5\xC2\xB5,2,3\n");
  EXPECT_NE(extra.find("sample.csv:2:8: expected 3 fields as in the header, found 4"), std::string::npos) << extra;
  // "θθ,t," is 5 characters (7 bytes).
  const std::string duplicate = ParseError("\xCE\xB8\xCE\xB8,t,\xCE\xB8\xCE\xB8\n1,0,2\n2,1,3\n");
  EXPECT_NE(duplicate.find("sample.csv:1:6: duplicate column name"), std::string::npos) << duplicate;
}

TEST(CsvLog, RefusesNonFiniteValues) {
  for (const std::string token : {"nan", "NaN", "inf", "-inf", "Infinity", "+inf"}) {
    const std::string error = ParseError("t,x1,x2\n0,1,2\n0.1,2," + token + "\n");
    EXPECT_NE(error.find("sample.csv:3:7:"), std::string::npos) << error;
    EXPECT_NE(error.find("non-finite value not allowed"), std::string::npos) << error;
    EXPECT_NE(error.find("column 'x2'"), std::string::npos) << error;
    EXPECT_NE(error.find("'" + token + "'"), std::string::npos) << error;
  }
  const std::string overflow = ParseError("t,x\n0,1e400\n1,2\n");
  EXPECT_NE(overflow.find("sample.csv:2:3:"), std::string::npos) << overflow;
  EXPECT_NE(overflow.find("non-finite value not allowed"), std::string::npos) << overflow;
  EXPECT_NE(overflow.find("double range"), std::string::npos) << overflow;
}

TEST(CsvLog, RefusesEmptyFields) {
  const std::string middle = ParseError("t,x1,x2\n0,1,2\n0.1,,3\n");
  EXPECT_NE(middle.find("sample.csv:3:5: expected a number in column 'x1', found an empty field"), std::string::npos)
      << middle;
  const std::string blanks = ParseError("t,x1,x2\n0,1,2\n0.1, \t ,3\n");
  EXPECT_NE(blanks.find("sample.csv:3:8:"), std::string::npos) << blanks;
  EXPECT_NE(blanks.find("empty field"), std::string::npos) << blanks;
  const std::string last = ParseError("t,x1,x2\r\n0,1,\r\n0.1,2,3\r\n");
  EXPECT_NE(last.find("sample.csv:2:5: expected a number in column 'x2', found an empty field"), std::string::npos)
      << last;
  const std::string first = ParseError("t,x\n0,1\n,2\n");
  EXPECT_NE(first.find("sample.csv:3:1: expected a number in column 't', found an empty field"), std::string::npos)
      << first;
}

TEST(CsvLog, RefusesRaggedRows) {
  const std::string fewer = ParseError("t,x1,x2\n0,1,2\n0.1,1\n0.2,1,2\n");
  EXPECT_NE(fewer.find("sample.csv:3:6: expected 3 fields as in the header, found 2"), std::string::npos) << fewer;
  const std::string more = ParseError("t,x1,x2\n0,1,2\n0.1,1,2,3\n");
  EXPECT_NE(more.find("sample.csv:3:9: expected 3 fields as in the header, found 4"), std::string::npos) << more;
  // A trailing comma is one field too many, even on the last line without a line end.
  const std::string trailing = ParseError("t,x1,x2\n0,1,2\n0.1,1,2,");
  EXPECT_NE(trailing.find("sample.csv:3:9: expected 3 fields as in the header, found 4"), std::string::npos)
      << trailing;
  // The count is checked before the tokens.
  const std::string both = ParseError("t,x1,x2\r\n0,1,2\r\nabc,1\r\n");
  EXPECT_NE(both.find("sample.csv:3:6: expected 3 fields as in the header, found 2"), std::string::npos) << both;
}

TEST(CsvLog, RefusesBlankLineInside) {
  const std::string error = ParseError("t,x\n0,1\n   \n1,2\n");
  EXPECT_NE(error.find("sample.csv:3:1: expected 2 fields as in the header, found a blank line"), std::string::npos)
      << error;
  const std::string crlf = ParseError("t,x\r\n0,1\r\n\r\n1,2\r\n");
  EXPECT_NE(crlf.find("sample.csv:3:1:"), std::string::npos) << crlf;
  EXPECT_NE(crlf.find("blank line"), std::string::npos) << crlf;
}

TEST(CsvLog, RefusesTimeNotStrictlyIncreasing) {
  const std::string repeated = ParseError("t,x\n0,1\n0.1,2\n0.1,3\n0.2,4\n");
  EXPECT_NE(repeated.find("sample.csv:4:1:"), std::string::npos) << repeated;
  EXPECT_NE(repeated.find("strictly increasing in column 't'"), std::string::npos) << repeated;
  EXPECT_NE(repeated.find("found 0.1 after the previous time 0.1 (line 3)"), std::string::npos) << repeated;
  const std::string backwards = ParseError("x,  t\n1,  0\n2,  0.5\n3,  0.25\n4,  1\n");
  EXPECT_NE(backwards.find("sample.csv:4:5:"), std::string::npos) << backwards;
  EXPECT_NE(backwards.find("found 0.25 after the previous time 0.5"), std::string::npos) << backwards;
  // Monotonicity is checked before uniformity: the early large step is not what gets reported.
  const std::string order = ParseError("t,x\n0,1\n5,2\n6,3\n5.5,4\n7,5\n");
  EXPECT_NE(order.find("sample.csv:5:1:"), std::string::npos) << order;
  EXPECT_NE(order.find("strictly increasing"), std::string::npos) << order;
}

// Without a name the time column is t, time or timestamp in any case, in that order; a name given
// is matched exactly.
TEST(CsvLog, FindsTheTimeColumnByItsUsualNames) {
  for (const char* header : {"x,t,u", "x,Time,u", "x,TIMESTAMP,u", "x,time,t"}) {
    const Log log = ParseCsvLog(std::string(header) + "\n1,0,2\n3,0.5,4\n5,1,6\n", "sample.csv");
    const std::string expected = std::string(header) == "x,time,t" ? "t" : log.names[1];
    EXPECT_EQ(log.names[static_cast<size_t>(log.time_index)], expected) << header;
    EXPECT_DOUBLE_EQ(log.step, std::string(header) == "x,time,t" ? 2.0 : 0.5) << header;
  }
  CsvReadOptions named;
  named.time_column = "Time";
  EXPECT_EQ(ParseCsvLog("Time,x\n0,1\n1,2\n", "sample.csv", named).time_index, 0);
}

TEST(CsvLog, RefusesMissingTimeColumn) {
  const std::string error = ParseError("a,b\n1,2\n3,4\n");
  EXPECT_NE(error.find("sample.csv:1:1: expected a time column (t, time or timestamp, in any case; CsvReadOptions::time_column names another) "
                       "in the header, found columns: a, b"),
            std::string::npos)
      << error;
  CsvReadOptions named;
  named.time_column = "t";
  const std::string named_error = ParseError("a,b\n1,2\n3,4\n", named);
  EXPECT_NE(named_error.find("sample.csv:1:1: expected a time column 't' in the header"), std::string::npos) << named_error;
  const std::string no_header = ParseError("0,1\n0.1,2\n");
  EXPECT_NE(no_header.find("sample.csv:1:1:"), std::string::npos) << no_header;
  EXPECT_NE(no_header.find("looks like data"), std::string::npos) << no_header;
}

TEST(CsvLog, RefusesEmptyAndHeaderOnlyFiles) {
  for (const std::string& text :
       {std::string(), std::string("\n\n"), std::string(" \r\n\t"), std::string("\xEF\xBB\xBF")}) {
    const std::string error = ParseError(text);
    EXPECT_NE(error.find("sample.csv:1:1:"), std::string::npos) << error;
    EXPECT_NE(error.find("empty file"), std::string::npos) << error;
  }
  for (const std::string& text : {std::string("t,x"), std::string("t,x\n"), std::string("t,x\r\n\r\n\n")}) {
    const std::string error = ParseError(text);
    EXPECT_NE(error.find("sample.csv:2:1:"), std::string::npos) << error;
    EXPECT_NE(error.find("header-only"), std::string::npos) << error;
  }
  // Also without the time checks.
  EXPECT_NE(ParseError("a,b\n", NoTime()).find("header-only"), std::string::npos);
}

TEST(CsvLog, RefusesFewerThanTwoSamplesWithTime) {
  const std::string error = ParseError("t,x\n0,1\n");
  EXPECT_NE(error.find("sample.csv:3:1:"), std::string::npos) << error;
  EXPECT_NE(error.find("need at least 2 samples"), std::string::npos) << error;
  EXPECT_NE(error.find("found 1"), std::string::npos) << error;
}

TEST(CsvLog, RefusesBadHeaderNames) {
  const std::string empty = ParseError("t,,x\n0,1,2\n1,2,3\n");
  EXPECT_NE(empty.find("sample.csv:1:3: expected a column name in header field 2, found an empty name"),
            std::string::npos)
      << empty;
  const std::string trailing = ParseError("t,x,\n0,1,2\n1,2,3\n");
  EXPECT_NE(trailing.find("sample.csv:1:5:"), std::string::npos) << trailing;
  EXPECT_NE(trailing.find("empty name"), std::string::npos) << trailing;
  const std::string blank = ParseError("t, \t,x\n0,1,2\n1,2,3\n");
  EXPECT_NE(blank.find("sample.csv:1:5:"), std::string::npos) << blank;
  const std::string duplicate = ParseError("t,x1, x1\n0,1,2\n1,2,3\n");
  EXPECT_NE(duplicate.find("sample.csv:1:7: duplicate column name 'x1' in header field 3 (already field 2)"),
            std::string::npos)
      << duplicate;
}

TEST(CsvLog, ReportsLineNumbersDeepInTheFile) {
  std::string text = "t,x\n";
  for (int k = 0; k < 1000; ++k) text += std::to_string(k) + ",1\n";
  text += "1000,oops\n";
  const std::string error = ParseError(text);
  EXPECT_NE(error.find("sample.csv:1002:6: expected a number in column 'x', found 'oops'"), std::string::npos) << error;
}

TEST(CsvLog, LongTokensAreShortenedAndControlBytesEscaped) {
  const std::string error = ParseError("t,x\n0,1\n1," + std::string(200, 'z') + "\n");
  EXPECT_NE(error.find("sample.csv:3:3:"), std::string::npos) << error;
  EXPECT_LT(error.size(), 150u) << error;
  const std::string control = ParseError("t,x\n0,1\x01\n1,2\n");
  EXPECT_NE(control.find("found '1\\x01'"), std::string::npos) << control;
}

}  // namespace
}  // namespace mfdc
