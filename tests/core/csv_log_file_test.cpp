// CSV logs as files: reading mapped files, empty files and pipes, writing and reading back.
#include "core/csv_log.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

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
#include "tests/core/csv_log_cases.h"

namespace mfdc {
namespace {

using test::Bits;
using test::ParseError;
using test::TempDir;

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
