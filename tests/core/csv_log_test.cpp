#include "core/csv_log.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <gtest/gtest.h>

#include "tests/test_support.h"
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/parallel_for.h"

namespace mfdc {
namespace {

using test::TempDir;

std::string ParseError(const std::string& text, const CsvReadOptions& options = {}) {
  return test::CsvParseError(text, "sample.csv", options);
}

CsvReadOptions NoTime() {
  CsvReadOptions options;
  options.require_time = false;
  return options;
}

std::uint64_t Bits(double x) { return std::bit_cast<std::uint64_t>(x); }

// A fresh folder under the system temporary folder, removed at the end of the test.

// ---------------------------------------------------------------------------------------------
// Accepted variants

TEST(CsvLog, ParsesValuesColumnMajorWithStep) {
  const Log log = ParseCsvLog("t,x1,x2\n0,1.5,-2\n0.25,3,4.125\n0.5,-0.001,7\n", "sample.csv");
  ASSERT_EQ(log.rows(), 3);
  ASSERT_EQ(log.values.cols(), 3);
  EXPECT_EQ(log.names, (std::vector<std::string>{"t", "x1", "x2"}));
  EXPECT_EQ(log.path, "sample.csv");
  EXPECT_EQ(log.time_index, 0);
  EXPECT_EQ(log.step, 0.25);  // (0.5 - 0) / 2
  const double expected[3][3] = {{0, 1.5, -2}, {0.25, 3, 4.125}, {0.5, -0.001, 7}};
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) EXPECT_EQ(log.values(r, c), expected[r][c]) << r << "," << c;
  }
  // Each signal is contiguous.
  EXPECT_EQ(log.values.data()[3 + 1], 3.0);
}

TEST(CsvLog, ColumnsInAnyOrder) {
  const Log log = ParseCsvLog("u,x1,t\n10,1,0.1\n20,2,0.2\n30,3,0.3\n", "sample.csv");
  EXPECT_EQ(log.time_index, 2);
  EXPECT_EQ(log.Column("t"), 2);
  EXPECT_EQ(log.Column("u"), 0);
  EXPECT_TRUE(log.HasColumn("x1"));
  EXPECT_FALSE(log.HasColumn("x2"));
  const Eigen::VectorXd t = log.Time();
  EXPECT_EQ(t[0], 0.1);
  EXPECT_EQ(t[1], 0.2);
  EXPECT_EQ(t[2], 0.3);
  EXPECT_DOUBLE_EQ(log.step, 0.1);
  const Eigen::MatrixXd selected = log.Select({"x1", "u"});
  ASSERT_EQ(selected.rows(), 3);
  ASSERT_EQ(selected.cols(), 2);
  for (int r = 0; r < 3; ++r) {
    EXPECT_EQ(selected(r, 0), r + 1.0);
    EXPECT_EQ(selected(r, 1), 10.0 * (r + 1));
  }
}

TEST(CsvLog, CrlfLineEnds) {
  const Log log = ParseCsvLog("t,x\r\n0,1.25\r\n1,2.5\r\n2,-3\r\n", "sample.csv");
  ASSERT_EQ(log.rows(), 3);
  EXPECT_EQ(log.names, (std::vector<std::string>{"t", "x"}));
  EXPECT_EQ(log.values(0, 1), 1.25);
  EXPECT_EQ(log.values(1, 1), 2.5);
  EXPECT_EQ(log.values(2, 1), -3.0);
  EXPECT_EQ(log.step, 1.0);
}

TEST(CsvLog, BlanksAroundSeparatorsAndNames) {
  const Log log = ParseCsvLog(" t ,\tx1\t, x2\n 0 , 1\t,\t2 \n\t1,  3 ,4\t\r\n2 ,5,  6", "sample.csv");
  EXPECT_EQ(log.names, (std::vector<std::string>{"t", "x1", "x2"}));
  ASSERT_EQ(log.rows(), 3);
  EXPECT_EQ(log.values(0, 1), 1.0);
  EXPECT_EQ(log.values(0, 2), 2.0);
  EXPECT_EQ(log.values(1, 1), 3.0);
  EXPECT_EQ(log.values(1, 2), 4.0);
  EXPECT_EQ(log.values(2, 0), 2.0);
  EXPECT_EQ(log.values(2, 2), 6.0);
}

TEST(CsvLog, ScientificAndOtherNumberForms) {
  const Log log = ParseCsvLog(
      "t,a,b,c\n"
      "1e-3,1.2345000000000001e-01,-3.3e-05,1.5E+02\n"
      "2e-3,.5,5.,+2.5\n"
      "3E-3,-0,1e-320,-1.7976931348623157e308\n",
      "sample.csv");
  ASSERT_EQ(log.rows(), 3);
  EXPECT_EQ(log.values(0, 0), 1e-3);
  EXPECT_EQ(log.values(0, 1), 1.2345000000000001e-01);
  EXPECT_EQ(log.values(0, 2), -3.3e-05);
  EXPECT_EQ(log.values(0, 3), 150.0);
  EXPECT_EQ(log.values(1, 1), 0.5);
  EXPECT_EQ(log.values(1, 2), 5.0);
  EXPECT_EQ(log.values(1, 3), 2.5);
  EXPECT_EQ(Bits(log.values(2, 1)), Bits(-0.0));
  EXPECT_EQ(log.values(2, 2), 1e-320);  // subnormal
  EXPECT_EQ(log.values(2, 3), -std::numeric_limits<double>::max());
}

TEST(CsvLog, NoTrailingNewlineAndBlankTrailingLines) {
  const std::string body = "t,x\n0,1\n1,2\n2,3";
  for (const std::string& tail :
       {std::string(), std::string("\n"), std::string("\n\n\n"), std::string("\r\n\r\n  \n\t\n"), std::string("   ")}) {
    const Log log = ParseCsvLog(body + tail, "sample.csv");
    ASSERT_EQ(log.rows(), 3) << "tail '" << tail << "'";
    EXPECT_EQ(log.values(2, 1), 3.0);
    EXPECT_EQ(log.step, 1.0);
  }
}

TEST(CsvLog, Utf8ByteOrderMarkSkipped) {
  const Log log = ParseCsvLog("\xEF\xBB\xBFt,x\n0,1\n1,2\n", "sample.csv");
  EXPECT_EQ(log.names, (std::vector<std::string>{"t", "x"}));
  EXPECT_EQ(log.time_index, 0);
  // Columns are counted after the mark.
  EXPECT_NE(ParseError("\xEF\xBB\xBFt,,x\n0,1,2\n1,2,3\n").find("sample.csv:1:3:"), std::string::npos);
}

TEST(CsvLog, SingleColumnLog) {
  const Log log = ParseCsvLog("t\n0\n0.5\n1\n", "sample.csv");
  ASSERT_EQ(log.rows(), 3);
  EXPECT_EQ(log.step, 0.5);
  EXPECT_NE(ParseError("t\n0\n\n1\n").find("sample.csv:3:1: expected 1 field as in the header, found a blank line"),
            std::string::npos);
}

TEST(CsvLog, WithoutTimeNoTimeChecks) {
  // Not increasing, one row, no 't' column: all fine when the time base is not required.
  const Log one = ParseCsvLog("a,b\n3,4\n", "sample.csv", NoTime());
  EXPECT_EQ(one.rows(), 1);
  EXPECT_EQ(one.time_index, -1);
  EXPECT_EQ(one.step, 0.0);
  const Log log = ParseCsvLog("t,y\n5,1\n1,2\n1,3\n", "sample.csv", NoTime());
  EXPECT_EQ(log.time_index, -1);
  EXPECT_EQ(log.step, 0.0);
  EXPECT_EQ(log.values(1, 0), 1.0);
  EXPECT_THROW(log.Time(), InputError);
}

TEST(CsvLog, CustomTimeColumnName) {
  CsvReadOptions options;
  options.time_column = "time_s";
  const Log log = ParseCsvLog("x,time_s\n1,10\n2,10.5\n3,11\n", "sample.csv", options);
  EXPECT_EQ(log.time_index, 1);
  EXPECT_EQ(log.step, 0.5);
}

TEST(CsvLog, StepNonUniformWithinToleranceAccepted) {
  // The median step is 0.1; the steps 0.10004, 0.09996, 0.1, 0.1 deviate by at most 4e-4 of it < 1e-3.
  const Log log = ParseCsvLog("t,x\n0,0\n0.10004,1\n0.2,2\n0.3,3\n0.4,4\n", "sample.csv");
  EXPECT_DOUBLE_EQ(log.step, 0.1);
  // The same file with a tolerance of 1e-4 is refused at the first step (line 3).
  CsvReadOptions tight;
  tight.time_step_tolerance = 1e-4;
  const std::string error = ParseError("t,x\n0,0\n0.10004,1\n0.2,2\n0.3,3\n0.4,4\n", tight);
  EXPECT_NE(error.find("sample.csv:3:1:"), std::string::npos) << error;
  EXPECT_NE(error.find("uniform time step"), std::string::npos) << error;
  EXPECT_NE(error.find("step 0.10004"), std::string::npos) << error;
  EXPECT_NE(error.find("median step is 0.1"), std::string::npos) << error;
  EXPECT_NE(error.find("tolerance 0.0001"), std::string::npos) << error;
}

TEST(CsvLog, StepBeyondToleranceRefused) {
  // The median step is 0.1; the step from 0.2 to 0.31 is 0.11, 10 % off.
  const std::string error = ParseError("x, t\n1, 0\n2, 0.1\n3, 0.2\n4, 0.31\n5, 0.4\n");
  EXPECT_NE(error.find("sample.csv:5:4:"), std::string::npos) << error;
  EXPECT_NE(error.find("column 't'"), std::string::npos) << error;
  EXPECT_NE(error.find("uniform"), std::string::npos) << error;
  EXPECT_NE(error.find("median step is 0.1"), std::string::npos) << error;
  EXPECT_NE(error.find("tolerance 0.001"), std::string::npos) << error;
  EXPECT_NE(error.find("from 0.2 to 0.31"), std::string::npos) << error;
}

// ---------------------------------------------------------------------------------------------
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

// ---------------------------------------------------------------------------------------------
// Log accessors and options

TEST(CsvLog, ColumnErrorNamesFileAndColumns) {
  const Log log = ParseCsvLog("t,x1,x2\n0,1,2\n1,2,3\n", "sample.csv");
  try {
    log.Column("y");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "sample.csv: no column 'y' (columns: t, x1, x2)");
  }
  EXPECT_THROW(log.Select({"x1", "nope"}), InputError);
}

TEST(CsvLog, OptionsValidity) {
  std::string error;
  EXPECT_TRUE(CsvReadOptions{}.IsValid(&error));
  for (double bad : {-1.0, 0.0, 1.0, 2.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    CsvReadOptions options;
    options.time_step_tolerance = bad;
    error.clear();
    EXPECT_FALSE(options.IsValid(&error)) << bad;
    EXPECT_NE(error.find("time_step_tolerance = "), std::string::npos) << error;
    EXPECT_NE(error.find("expected a number in (0, 1)"), std::string::npos) << error;
    EXPECT_THROW(ParseCsvLog("t,x\n0,1\n1,2\n", "sample.csv", options), InputError);
  }
  {
    CsvReadOptions options;
    options.time_step_tolerance = -1;
    options.IsValid(&error);
    EXPECT_NE(error.find("CsvReadOptions::time_step_tolerance = -1: expected a number in (0, 1)"), std::string::npos) << error;
  }
  CsvReadOptions no_name;  // no name: the time column is found by its usual names
  no_name.time_column = "";
  EXPECT_TRUE(no_name.IsValid(&error));
  no_name.require_time = false;
  EXPECT_TRUE(no_name.IsValid(&error));
  CsvReadOptions almost_one;
  almost_one.time_step_tolerance = 0.999;
  EXPECT_TRUE(almost_one.IsValid(nullptr));
}

// ---------------------------------------------------------------------------------------------
// Files

TEST(CsvLog, ReadMissingFileNamesIt) {
  TempDir dir("mfdc_csv_");
  const std::string path = dir.File("absent.csv");
  try {
    ReadCsvLog(path);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  try {
    ReadCsvLog(dir.File(""));
    FAIL() << "no error for a folder";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("folder"), std::string::npos) << e.what();
  }
}

TEST(CsvLog, ReadFileReportsItsPath) {
  TempDir dir("mfdc_csv_");
  const std::string path = dir.File("bad.csv");
  {
    std::ofstream out(path, std::ios::binary);
    out << "t,x\n0,1\n1,x\n";
  }
  try {
    ReadCsvLog(path);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path + ":3:3: expected a number in column 'x', found 'x'"), std::string::npos)
        << e.what();
  }
}

TEST(CsvLog, WriteReadRoundTripIsBitExact) {
  TempDir dir("mfdc_csv_");
  std::mt19937_64 rng(20240611);
  const Eigen::Index rows = 2000;
  Eigen::MatrixXd values(rows, 4);
  for (Eigen::Index r = 0; r < rows; ++r) {
    values(r, 0) = 0.01 * static_cast<double>(r);  // uniform time
    for (Eigen::Index c = 1; c < 4; ++c) {
      // Random bit patterns cover every exponent and subnormals; redraw the non-finite ones.
      double x;
      do {
        x = std::bit_cast<double>(rng());
      } while (!std::isfinite(x));
      values(r, c) = x;
    }
  }
  const double specials[] = {0.0,
                             -0.0,
                             std::numeric_limits<double>::min(),
                             std::numeric_limits<double>::denorm_min(),
                             -std::numeric_limits<double>::max(),
                             0.1,
                             1.0 / 3.0,
                             1e22,
                             123456789012345678.0};
  for (std::size_t k = 0; k < std::size(specials); ++k) values(static_cast<Eigen::Index>(k), 2) = specials[k];

  const std::vector<std::string> names = {"t", "x1", "x2", "u"};
  const std::string path = dir.File("sub/roundtrip.csv");  // parent folder created on write
  WriteCsvLog(path, names, values);
  const Log log = ReadCsvLog(path);
  EXPECT_EQ(log.names, names);
  ASSERT_EQ(log.rows(), rows);
  ASSERT_EQ(log.values.cols(), 4);
  for (Eigen::Index c = 0; c < 4; ++c) {
    for (Eigen::Index r = 0; r < rows; ++r) {
      ASSERT_EQ(Bits(log.values(r, c)), Bits(values(r, c))) << "row " << r << " column " << c << ": " << values(r, c);
    }
  }
  EXPECT_NEAR(log.step, 0.01, 1e-15);

  // Each value is printed with 17 significant digits, as %.17g.
  std::ifstream in(path);
  std::string header, first;
  std::getline(in, header);
  std::getline(in, first);
  EXPECT_EQ(header, "t,x1,x2,u");
  char expected[128];
  std::snprintf(expected, sizeof expected, "%.17g,%.17g,%.17g,%.17g", values(0, 0), values(0, 1), values(0, 2),
                values(0, 3));
  EXPECT_EQ(first, expected);
}

TEST(CsvLog, WriteRefusesWhatCannotBeReadBack) {
  TempDir dir("mfdc_csv_");
  const std::string path = dir.File("out.csv");
  Eigen::MatrixXd values(2, 2);
  values << 0, 1, 1, 2;
  EXPECT_THROW(WriteCsvLog(path, {"t"}, values), InputError);
  EXPECT_THROW(WriteCsvLog(path, {"t", "a,b"}, values), InputError);
  EXPECT_THROW(WriteCsvLog(path, {"t", ""}, values), InputError);
  EXPECT_THROW(WriteCsvLog(path, {"t", " x"}, values), InputError);
  EXPECT_THROW(WriteCsvLog(path, {"t", "t"}, values), InputError);
  values(1, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(WriteCsvLog(path, {"t", "x"}, values), InputError);
  EXPECT_FALSE(std::filesystem::exists(path));
}


// ---------------------------------------------------------------------------------------------
// Reading files: mapped regular files, empty files, pipes.

TEST(CsvLog, ReadEmptyFileIsRefusedAsEmpty) {
  TempDir dir("mfdc_csv_");
  const std::string path = dir.File("empty.csv");
  { std::ofstream out(path, std::ios::binary); }
  try {
    ReadCsvLog(path);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), path + ":1:1: expected a header row of column names, found an empty file");
  }
}

TEST(CsvLog, ReadFromPipe) {
  // A FIFO cannot be mapped: the reader falls back to reading it. The writer is a child process
  // (the read blocks until it opens the FIFO), writing more than one pipe buffer.
  TempDir dir("mfdc_csv_");
  const std::string path = dir.File("log.fifo");
  ASSERT_EQ(::mkfifo(path.c_str(), 0600), 0) << std::strerror(errno);
  std::string text = "t,x\n";
  for (int k = 0; k < 20000; ++k) text += fmt::format("{},{}\n", k, 3 * k);
  ASSERT_GT(text.size(), std::size_t{1} << 17);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    const int fd = ::open(path.c_str(), O_WRONLY);
    std::size_t done = 0;
    while (fd >= 0 && done < text.size()) {
      const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
      if (n <= 0) break;
      done += static_cast<std::size_t>(n);
    }
    ::_exit(done == text.size() ? 0 : 1);
  }
  Log log;
  std::string error;
  try {
    log = ReadCsvLog(path);
  } catch (const InputError& e) {
    error = e.what();
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  ASSERT_EQ(error, "");
  ASSERT_EQ(log.rows(), 20000);
  EXPECT_EQ(log.values(19999, 1), 3.0 * 19999);
  EXPECT_EQ(log.step, 1.0);
}

TEST(CsvLog, EchoedColumnNamesStayShort) {
  // Thirteen names of 80 control bytes each: every byte shows as \xNN, the list is cut once.
  std::string header = "t";
  for (int i = 0; i < 12; ++i) header += "," + std::string(80, '\x0b') + std::to_string(i);
  const std::string error = ParseError(header + "\n");
  EXPECT_NE(error.find("header-only file; columns: t, \\x0b"), std::string::npos) << error;
  EXPECT_NE(error.find("... (13 columns)"), std::string::npos) << error;
  EXPECT_LT(error.size(), 700u) << error;
}
}  // namespace
}  // namespace mfdc
