// The row and dialect layer of the CSV reader (core/csv_parsing.h): chunks parsed in parallel
// against the sequential parse, the dialects real loggers write, irregular time.
#include "core/csv_parsing.h"

#include <gtest/gtest.h>

#include <bit>
#include <cstdint>
#include <string>
#include <vector>

#include "core/csv_log.h"
#include "core/error.h"
#include "core/parallel_for.h"
#include "tests/test_support.h"

namespace mfdc {
namespace {

using test::TempDir;

std::uint64_t ValueBits(double x) { return std::bit_cast<std::uint64_t>(x); }

// ---------------------------------------------------------------------------------------------
// Parallel parsing: the chunks must together give exactly the sequential result.

// Each thread gets at least one byte: even a few lines are split into as many chunks as threads.
CsvReadOptions SplitEverything(bool require_time = true) {
  CsvReadOptions options;
  options.min_bytes_per_thread = 1;
  options.require_time = require_time;
  return options;
}

// The message of the InputError that parsing `text` with `threads` threads throws, or "" when it
// parses.
std::string ErrorWithThreads(const std::string& text, int threads, const CsvReadOptions& options) {
  const ThreadCountScope scope(threads);
  try {
    ParseCsvLog(text, "sample.csv", options);
  } catch (const InputError& e) {
    return e.what();
  }
  return {};
}

// A log of `rows` samples of t (step 0.5, exact), x (normal noise) and u (random bit patterns,
// every exponent), printed shortest-round-trip so `values` holds exactly what the text says. Every
// 7th line ends in CRLF and every 5th has blanks around a separator, so that chunk boundaries meet
// each kind of line end and field.
struct GeneratedLog {
  std::string text;
  Eigen::MatrixXd values;
  std::vector<std::size_t> line_offsets;  // byte offset of each data row
};

GeneratedLog MakeLargeLog(Eigen::Index rows) {
  GeneratedLog log;
  log.values.resize(rows, 3);
  log.line_offsets.reserve(static_cast<std::size_t>(rows));
  log.text = "t,x,u\n";
  log.text.reserve(static_cast<std::size_t>(rows) * 56);
  std::mt19937_64 rng(99);
  std::normal_distribution<double> noise(0.0, 1.0);
  char buffer[64];
  auto append = [&](double v) {
    const std::to_chars_result res = std::to_chars(buffer, buffer + sizeof buffer, v);
    log.text.append(buffer, res.ptr);
  };
  for (Eigen::Index r = 0; r < rows; ++r) {
    double u;
    do {
      u = std::bit_cast<double>(rng());
    } while (!std::isfinite(u));
    log.values(r, 0) = 0.5 * static_cast<double>(r);
    log.values(r, 1) = noise(rng);
    log.values(r, 2) = u;
    log.line_offsets.push_back(log.text.size());
    append(log.values(r, 0));
    log.text += r % 5 == 0 ? " ,\t" : ",";
    append(log.values(r, 1));
    log.text += ',';
    append(log.values(r, 2));
    log.text += r % 7 == 0 ? "\r\n" : "\n";
  }
  return log;
}

const GeneratedLog& LargeLog() {
  static const GeneratedLog log = MakeLargeLog(300000);
  return log;
}

// Replaces data row r (0-based, file line r + 2) of `text` by `line` (without its line end).
std::string WithRow(const GeneratedLog& log, std::size_t r, const std::string& line) {
  const std::size_t begin = log.line_offsets[r];
  const std::size_t end = log.text.find('\n', begin);
  std::string text = log.text;
  text.replace(begin, end - begin, line);
  return text;
}

void ExpectBitIdentical(const Eigen::MatrixXd& actual, const Eigen::MatrixXd& expected, const std::string& what) {
  ASSERT_EQ(actual.rows(), expected.rows()) << what;
  ASSERT_EQ(actual.cols(), expected.cols()) << what;
  for (Eigen::Index c = 0; c < expected.cols(); ++c) {
    for (Eigen::Index r = 0; r < expected.rows(); ++r) {
      ASSERT_EQ(ValueBits(actual(r, c)), ValueBits(expected(r, c))) << what << ": row " << r << " column " << c;
    }
  }
}

TEST(CsvLogParallel, LargeFileIsBitIdenticalOnOneTwoAndThreeThreads) {
  const GeneratedLog& generated = LargeLog();
  ASSERT_GT(generated.text.size(), std::size_t{4} << 20);  // well above the sequential threshold
  TempDir dir("mfdc_csv_");
  const std::string path = dir.File("large.csv");
  {
    std::ofstream out(path, std::ios::binary);
    out << generated.text;
  }
  Log sequential;
  {
    const ThreadCountScope scope(1);
    sequential = ReadCsvLog(path);
  }
  // Against the values the text was printed from, then thread count against thread count.
  ExpectBitIdentical(sequential.values, generated.values, "1 thread vs generated");
  EXPECT_EQ(sequential.step, 0.5);
  for (int threads : {2, 3}) {
    const ThreadCountScope scope(threads);
    const Log parallel = ReadCsvLog(path);
    EXPECT_EQ(parallel.names, sequential.names);
    EXPECT_EQ(parallel.time_index, sequential.time_index);
    EXPECT_EQ(ValueBits(parallel.step), ValueBits(sequential.step));
    ExpectBitIdentical(parallel.values, sequential.values, std::to_string(threads) + " threads vs 1");
  }
}

TEST(CsvLogParallel, ErrorDeepInSecondHalfHasItsLineNumber) {
  const GeneratedLog& generated = LargeLog();
  TempDir dir("mfdc_csv_");
  const std::string path = dir.File("bad.csv");
  {
    std::ofstream out(path, std::ios::binary);
    out << WithRow(generated, 271828, "135914,oops,1");  // line 271830, past the middle
  }
  std::string messages[2];
  for (int threads : {1, 2}) {
    const ThreadCountScope scope(threads);
    try {
      ReadCsvLog(path);
      ADD_FAILURE() << "no error with " << threads << " threads";
    } catch (const InputError& e) {
      messages[threads - 1] = e.what();
    }
  }
  EXPECT_EQ(messages[1], path + ":271830:8: expected a number in column 'x', found 'oops'");
  EXPECT_EQ(messages[1], messages[0]);
}

TEST(CsvLogParallel, ErrorsInBothHalvesReportTheFirst) {
  const GeneratedLog& generated = LargeLog();
  // The second half holds a different error, so reporting it instead would show.
  GeneratedLog both = generated;
  both.text = WithRow(generated, 240000, "120000,1,2,3");
  const std::string text = WithRow(both, 1234, "617,2,zz");
  const CsvReadOptions defaults;
  const std::string two = ErrorWithThreads(text, 2, defaults);
  EXPECT_EQ(two, "sample.csv:1236:7: expected a number in column 'u', found 'zz'");
  EXPECT_EQ(two, ErrorWithThreads(text, 1, defaults));
  // Only the second one: now it is reported, by the second chunk.
  EXPECT_EQ(ErrorWithThreads(both.text, 2, defaults),
            "sample.csv:240002:12: expected 3 fields as in the header, found 4 (too many fields)");
}

TEST(CsvLogParallel, EveryErrorPositionAndChunkCountAgreesWithSequential) {
  // 8 short rows split into 2 and 3 chunks, so that every row is in turn the first or last of a
  // chunk or neither, with a bad row at every position, alone or followed by a second one on the
  // next row: the message must be the sequential one, naming the first bad line.
  std::vector<std::string> rows;
  for (int r = 0; r < 8; ++r) rows.push_back(fmt::format("{},{}{}", r, r * r, r % 3 == 0 ? "\r" : ""));
  auto join = [](const std::vector<std::string>& lines) {
    std::string text = "t,x\n";
    for (const std::string& line : lines) text += line + "\n";
    return text;
  };
  std::vector<std::string> texts = {join(rows)};
  std::vector<std::size_t> first_bad_line = {0};  // 0: none
  const std::vector<std::string> bad_rows = {"abc,1", "  \t", "1,2,3", "1,2\rx"};
  for (std::size_t i = 0; i < rows.size(); ++i) {
    for (const std::string& bad : bad_rows) {
      std::vector<std::string> bad_text = rows;
      bad_text[i] = bad;
      texts.push_back(join(bad_text));
      const bool trailing_blank = i + 1 == rows.size() && bad == "  \t";
      first_bad_line.push_back(trailing_blank ? 0 : i + 2);
      if (i + 1 < rows.size() && bad == bad_rows[0]) {
        bad_text[i + 1] = "9,nan";
        texts.push_back(join(bad_text));
        first_bad_line.push_back(i + 2);
      }
    }
  }
  const CsvReadOptions split = SplitEverything();
  std::vector<std::string> sequential;
  for (std::size_t k = 0; k < texts.size(); ++k) {
    sequential.push_back(ErrorWithThreads(texts[k], 1, split));
    if (first_bad_line[k] == 0) {
      EXPECT_EQ(sequential[k], "") << texts[k];
    } else {
      EXPECT_EQ(sequential[k].rfind(fmt::format("sample.csv:{}:", first_bad_line[k]), 0), 0u) << sequential[k];
    }
  }
  EXPECT_EQ(sequential.back(), "sample.csv:9:3: expected a number in column 'x', found '2\\x0dx'");
  for (int threads : {2, 3}) {
    for (std::size_t k = 0; k < texts.size(); ++k) {
      EXPECT_EQ(ErrorWithThreads(texts[k], threads, split), sequential[k]) << threads << " threads:\n" << texts[k];
    }
  }
}

TEST(CsvLogParallel, SmallTextsGiveSequentialValuesAndTimeErrors) {
  const std::string text = "t, x\r\n0,1\n0.5, -2e-3\r\n1,+4\n1.5,  .25\n2,7\n\n";
  Log sequential;
  {
    const ThreadCountScope scope(1);
    sequential = ParseCsvLog(text, "sample.csv");
  }
  EXPECT_EQ(sequential.values(1, 1), -2e-3);
  for (int threads : {2, 3, 7, 100}) {
    const ThreadCountScope scope(threads);
    const Log parallel = ParseCsvLog(text, "sample.csv", SplitEverything());
    ExpectBitIdentical(parallel.values, sequential.values, std::to_string(threads) + " threads");
    EXPECT_EQ(parallel.step, 0.5);
  }
  // The time checks run on the assembled column, so they see rows from different chunks.
  const std::string backwards = "t,x\n0,1\n1,2\n2,3\n1.5,4\n3,5\n4,6\n";
  const std::string message = ErrorWithThreads(backwards, 3, SplitEverything());
  EXPECT_EQ(message, ErrorWithThreads(backwards, 1, SplitEverything()));
  EXPECT_NE(message.find("sample.csv:5:1: expected time strictly increasing"), std::string::npos) << message;
}

TEST(CsvLogParallel, MinBytesPerThreadMustBePositive) {
  CsvReadOptions options;
  options.min_bytes_per_thread = 0;
  std::string error;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_EQ(error, "CsvReadOptions::min_bytes_per_thread = 0: expected a positive number of bytes");
  EXPECT_THROW(ParseCsvLog("t,x\n0,1\n1,2\n", "sample.csv", options), InputError);
}


// ---------------------------------------------------------------------------------------------
// Dialects real loggers write: comment lines, ';' or tab separators, quoted names, units.

std::string DialectError(const std::string& text, const CsvReadOptions& options = {}) {
  return test::CsvParseError(text, "logger.csv", options);
}

TEST(CsvDialect, CommentsSemicolonsQuotedNamesAndUnits) {
  const Log log = ParseCsvLog("# logger 2.1\n  # sample rate: 10 Hz\n\"t [s]\";\"pos [m]\"; vel (m/s) ;u\n"
                              "0;1.5;0;2\n0.1;1.25;-2.5;2\n0.2;1;-2.5;-1\n",
                              "logger.csv");
  EXPECT_EQ(log.names, (std::vector<std::string>{"t", "pos", "vel", "u"}));
  EXPECT_EQ(log.units, (std::vector<std::string>{"s", "m", "m/s", ""}));
  EXPECT_EQ(log.header_line, 3);
  EXPECT_EQ(log.separator, ';');
  EXPECT_EQ(log.values(1, 1), 1.25);
  EXPECT_EQ(log.values(2, 3), -1);
  EXPECT_DOUBLE_EQ(log.step, 0.1);
  EXPECT_EQ(log.Column("pos"), 1);
}

TEST(CsvDialect, TabSeparatedWithBlanksAndCrlf) {
  const Log log = ParseCsvLog("time\tx (deg)\r\n0\t 1\r\n0.5\t2 \r\n1\t3\r\n", "logger.csv");
  EXPECT_EQ(log.names, (std::vector<std::string>{"time", "x"}));
  EXPECT_EQ(log.units[1], "deg");
  EXPECT_EQ(log.separator, '\t');
  EXPECT_EQ(log.values(2, 1), 3);
  // An empty field between two tabs is a missing number, on the line of the file.
  const std::string error = DialectError("# x\nt\tx\tu\n0\t1\t2\n1\t\t3\n");
  EXPECT_NE(error.find("logger.csv:4:3: expected a number in column 'x', found an empty field"), std::string::npos) << error;
}

TEST(CsvDialect, LineNumbersCountTheCommentLines) {
  std::string error = DialectError("# a\n# b\nt;x\n0;1\n0.1;abc\n");
  EXPECT_NE(error.find("logger.csv:5:5: expected a number in column 'x', found 'abc'"), std::string::npos) << error;
  error = DialectError("# a\nt,x\n0,1\n0.1,2\n0.1,3\n");
  EXPECT_NE(error.find("logger.csv:5:1: expected time strictly increasing"), std::string::npos) << error;
  error = DialectError("# a\nclock,x\n0,1\n");
  EXPECT_NE(error.find("logger.csv:2:1: expected a time column"), std::string::npos) << error;
  EXPECT_NE(error.find("CsvReadOptions::time_column"), std::string::npos) << error;
  // Comment lines among the rows (a logger's notes) are skipped and still counted.
  error = DialectError("# a\nt,x\n0,1\n# b\n  # c\n1,abc\n");
  EXPECT_NE(error.find("logger.csv:6:3: expected a number in column 'x', found 'abc'"), std::string::npos) << error;
  error = DialectError("t,x\n0,1\n# b\n0.1,2\n0.1,3\n");
  EXPECT_NE(error.find("logger.csv:5:1: expected time strictly increasing"), std::string::npos) << error;
  error = DialectError("t,x\n# only comments\n# after the header\n");
  EXPECT_NE(error.find("logger.csv:4:1: expected data rows after the header, found only comment lines"), std::string::npos)
      << error;
}

TEST(CsvDialect, Refusals) {
  std::string error = DialectError("# only\n# comments\n");
  EXPECT_NE(error.find("logger.csv:2:1: expected a header row of column names after the comment lines"),
            std::string::npos)
      << error;
  error = DialectError("t,\"x [m]\n0,1\n");
  EXPECT_NE(error.find("logger.csv:1:3: expected a closing '\"'"), std::string::npos) << error;
  error = DialectError("t,\"x\" y,z\n0,1,2\n");
  EXPECT_NE(error.find("logger.csv:1:7: expected ',' or the end of the line after the quoted name"), std::string::npos)
      << error;
  // `x [m]` and `x (cm)` are both the column x.
  error = DialectError("t,x [m],x (cm)\n0,1,2\n");
  EXPECT_NE(error.find("logger.csv:1:9: duplicate column name 'x' in header field 3"), std::string::npos) << error;
  // A bracketed name alone is a name, not a unit.
  const Log log = ParseCsvLog("t,[m]\n0,1\n1,2\n", "logger.csv");
  EXPECT_EQ(log.names[1], "[m]");
  EXPECT_EQ(log.units[1], "");
}

// ---------------------------------------------------------------------------------------------
// Irregular time: jitter within a factor of 2 of the median step, gaps beyond.

TEST(CsvIrregularTime, JitterAndGapsAcceptedOnlyWhenAsked) {
  const std::string text = "t,x\n0,0\n0.12,1\n0.2,2\n0.29,3\n0.4,4\n0.9,5\n1.0,6\n1.1,7\n";
  // The default reader refuses the first step off the median (0.1) by more than the tolerance.
  std::string error = DialectError(text);
  EXPECT_NE(error.find("logger.csv:3:1: expected a uniform time step"), std::string::npos) << error;
  EXPECT_NE(error.find("CsvReadOptions::time_step_tolerance"), std::string::npos) << error;
  CsvReadOptions irregular;
  irregular.irregular_time = true;
  const Log log = ParseCsvLog(text, "logger.csv", irregular);
  EXPECT_FALSE(log.uniform);
  EXPECT_NEAR(log.step, 0.1, 1e-12);  // the median step
  EXPECT_EQ(log.gaps, (std::vector<Eigen::Index>{5}));  // 0.4 -> 0.9: five steps
  EXPECT_NEAR(log.max_step_deviation, 0.2, 1e-9);  // 0.12
  // A uniform log is unchanged by the option.
  const Log uniform = ParseCsvLog("t,x\n0,0\n0.1,1\n0.2,2\n", "logger.csv", irregular);
  EXPECT_TRUE(uniform.uniform);
  EXPECT_TRUE(uniform.gaps.empty());
  // A step under half the median is a repeated sample or not a time: refused.
  error = DialectError("t,x\n0,0\n0.1,1\n0.2,2\n0.24,3\n0.34,4\n0.44,5\n", irregular);
  EXPECT_NE(error.find("logger.csv:5:1: expected steps within a factor of 2 of the median step"), std::string::npos)
      << error;
  EXPECT_NE(error.find("CsvReadOptions::time_column"), std::string::npos) << error;
}

}  // namespace
}  // namespace mfdc
