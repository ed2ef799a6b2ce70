// CSV logs that are read: the accepted forms of a log, its accessors and options.
#include "core/csv_log.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "core/error.h"
#include "tests/core/csv_log_cases.h"

namespace mfdc {
namespace {

using test::Bits;
using test::NoTime;
using test::ParseError;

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

}  // namespace
}  // namespace mfdc
