// The block reader against the whole-file reader: the same values bit for bit, the same step, and
// the same refusal (message, line and column) for every bad log, whatever the block size.
#include "core/csv_block_reader.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "tests/test_support.h"
#include <unistd.h>

#include <bit>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "core/csv_log.h"
#include "core/error.h"

namespace mfdc {
namespace {

using test::TempDir;


// t, x, u rows with a uniform step, 17 significant digits as the writer produces them.
std::string LogText(int rows, const std::string& line_end = "\n", double step = 1e-3) {
  std::string text = "t,x,u" + line_end;
  for (int k = 0; k < rows; ++k) {
    text += fmt::format("{:.17g},{:.17g},{:.17g}{}", k * step, std::sin(0.01 * k) * 3.7, (k / 13) % 2 ? 1.5 : -0.25,
                        line_end);
  }
  return text;
}

// Every block of a file, concatenated.
Eigen::MatrixXd ReadAllBlocks(CsvBlockReader& reader, Eigen::Index* blocks = nullptr) {
  Eigen::MatrixXd all(0, static_cast<Eigen::Index>(reader.names().size())), block;
  Eigen::Index count = 0;
  while (reader.Next(&block)) {
    EXPECT_EQ(reader.first_row(), all.rows());
    Eigen::MatrixXd grown(all.rows() + block.rows(), all.cols());
    grown << all, block;
    all.swap(grown);
    ++count;
  }
  if (blocks) *blocks = count;
  return all;
}

std::string WholeFileError(const std::string& file, const CsvReadOptions& options = {}) {
  try {
    ReadCsvLog(file, options);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

std::string ScanError(const std::string& file, std::size_t block_bytes, const CsvReadOptions& options = {},
                      std::size_t max_distinct_steps = 1 << 16) {
  try {
    CsvBlockReader reader(file, options, block_bytes);
    CsvBlockOptions blocks;
    blocks.block_bytes = block_bytes;
    blocks.max_distinct_steps = max_distinct_steps;
    ScanCsvLog(reader, {}, blocks);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

TEST(CsvBlockReader, BlocksConcatenateToTheWholeFileBitForBit) {
  TempDir dir("mfdc_blocks_");
  const std::vector<std::pair<std::string, std::string>> variants = {
      {"lf.csv", LogText(700)},
      {"crlf.csv", LogText(700, "\r\n")},
      {"bom_trailing_blanks.csv", "\xEF\xBB\xBF" + LogText(500) + " \n\n\t\r\n"},
      {"no_final_newline.csv", LogText(300).substr(0, LogText(300).size() - 1)},
      {"blanks.csv", "t , x ,u\n0, 1 ,2\n 0.5,\t3,4  \n1,5,6"},
      {"comments_semicolons_units.csv", "# logger 2.1\n  # rate: 2 Hz\n\"t [s]\"; \"x (m)\" ;u\n0;1;2\n0.5; 3 ;4\n1;5;6\n"},
      {"tabs.csv", "t\tx\tu\r\n0\t1\t2\r\n0.5\t 3\t4\r\n1\t5\t6\r\n"}};
  for (const auto& [name, text] : variants) {
    const std::string file = dir.Write(name, text);
    const Log whole = ReadCsvLog(file);
    for (std::size_t block_bytes : {std::size_t{1}, std::size_t{37}, std::size_t{4096}, std::size_t{1} << 20}) {
      CsvBlockReader reader(file, {}, block_bytes);
      EXPECT_EQ(reader.names(), whole.names);
      EXPECT_EQ(reader.units(), whole.units);
      Eigen::Index blocks = 0;
      const Eigen::MatrixXd all = ReadAllBlocks(reader, &blocks);
      ASSERT_EQ(all.rows(), whole.rows()) << name << " block " << block_bytes;
      for (Eigen::Index c = 0; c < all.cols(); ++c)
        for (Eigen::Index r = 0; r < all.rows(); ++r)
          ASSERT_EQ(std::bit_cast<std::uint64_t>(all(r, c)), std::bit_cast<std::uint64_t>(whole.values(r, c)))
              << name << " block " << block_bytes << " row " << r;
      if (block_bytes <= 4096 && text.size() > 8192) {
        EXPECT_GT(blocks, 2) << name;
      }
      // A second reading after Rewind is the same.
      reader.Rewind();
      EXPECT_EQ(ReadAllBlocks(reader), all);
      CsvBlockReader scanned(file, {}, block_bytes);
      const CsvLogScan scan = ScanCsvLog(scanned);
      EXPECT_EQ(scan.rows, whole.rows());
      EXPECT_EQ(std::bit_cast<std::uint64_t>(scan.step), std::bit_cast<std::uint64_t>(whole.step)) << name;
      EXPECT_EQ(scan.time_index, whole.time_index);
    }
  }
}

// Each bad log is refused by the scan with the whole-file reader's message, including which of
// several errors wins: a bad row anywhere before a time going back, before a non-uniform step.
TEST(CsvBlockReader, ScanRefusesEveryBadLogAsTheWholeFileReaderDoes) {
  TempDir dir("mfdc_blocks_");
  std::vector<std::string> lines;
  {
    const std::string text = LogText(400);
    std::size_t at = 0;
    while (at < text.size()) {
      const std::size_t nl = text.find('\n', at);
      lines.push_back(text.substr(at, nl - at));
      at = nl + 1;
    }
  }
  auto join = [](const std::vector<std::string>& ls) {
    std::string s;
    for (const auto& l : ls) s += l + "\n";
    return s;
  };
  auto with = [&](std::initializer_list<std::pair<int, std::string>> edits) {
    std::vector<std::string> ls = lines;
    for (const auto& [line, text] : edits) ls[static_cast<size_t>(line - 1)] = text;
    return join(ls);
  };
  std::vector<std::string> dropped = lines;
  dropped.erase(dropped.begin() + 300);  // a missing sample: one step twice the median
  std::vector<std::string> dropped_and_back = dropped;
  dropped_and_back[350] = dropped_and_back[349];  // ... and later a time that does not advance
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"ragged", with({{250, lines[249] + ",7"}})},
      {"token", with({{123, "0.121,abc,1"}})},
      {"nan", with({{380, "0.378,nan,1"}})},
      {"empty_field", with({{57, "0.055,,1"}})},
      {"blank_inside", with({{200, "  "}})},
      {"not_increasing", with({{90, lines[88]}})},
      {"gap", join(dropped)},
      {"gap_then_back", join(dropped_and_back)},
      {"back_then_bad_row", with({{40, lines[38]}, {390, "1,2"}})},
      {"header_only", "t,x,u\n\n  \n"},
      {"empty", " \n\r\n"},
      {"duplicate", "t,x,x\n0,1,2\n1,2,3\n"},
      {"no_time", "clock,x\n0,1\n1,2\n"},
      {"one_sample", "t,x\n0,1\n"},
      {"token_after_comments", "# a\nt;x\n0;1\n# b\n1;abc\n"},
      {"time_after_comments", "t;x\n0;1\n# b\n# c\n0;2\n1;3\n"},
      {"only_comments_after_header", "t;x\n# b\n# c\n"},
      {"tab_empty_field", "# a\nt\tx\tu\n0\t1\t2\n1\t\t3\n"},
      {"unclosed_quote", "# a\n\"t,x\n0,1\n"},
      {"comments_only", "# a\n# b\n"},
      {"semicolon_bad_time", "#\nt;x\n0;1\n1;2\n1;3\n"},
  };
  for (const auto& [name, text] : cases) {
    const std::string file = dir.Write(name + ".csv", text);
    const std::string expected = WholeFileError(file);
    ASSERT_NE(expected, "no error") << name;
    for (std::size_t block_bytes : {std::size_t{1}, std::size_t{64}, std::size_t{1000}, std::size_t{1} << 20}) {
      EXPECT_EQ(ScanError(file, block_bytes), expected) << name << " block " << block_bytes;
    }
  }
}

// Jittered time stamps: every step distinct, so the median comes from the radix passes when the
// table is small; the step, and the refusal of a gap judged against that median, are unchanged.
TEST(CsvBlockReader, MedianStepByRadixPassesEqualsTheExactOne) {
  TempDir dir("mfdc_blocks_");
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> jitter(-2e-7, 2e-7);
  std::string text = "t,x\n";
  std::string gap = text;
  for (int k = 0; k < 3000; ++k) {
    const std::string row = fmt::format("{:.17g},{}\n", k * 1e-3 + jitter(rng), k % 7);
    text += row;
    if (k != 1700) gap += row;
  }
  for (const auto& [name, body] : {std::pair{std::string("jitter.csv"), text}, std::pair{std::string("gap.csv"), gap}}) {
    const std::string file = dir.Write(name, body);
    CsvReadOptions options;
    options.time_step_tolerance = 5e-4;  // the jitter is within, the gap is not
    const std::string expected = WholeFileError(file, options);
    for (std::size_t distinct : {std::size_t{4}, std::size_t{1} << 16}) {
      EXPECT_EQ(ScanError(file, 512, options, distinct), expected) << name << " distinct " << distinct;
      if (expected != "no error") continue;
      CsvBlockReader reader(file, options, 512);
      CsvBlockOptions blocks;
      blocks.block_bytes = 512;
      blocks.max_distinct_steps = distinct;
      const CsvLogScan scan = ScanCsvLog(reader, {}, blocks);
      EXPECT_EQ(std::bit_cast<std::uint64_t>(scan.step), std::bit_cast<std::uint64_t>(ReadCsvLog(file, options).step));
      EXPECT_EQ(scan.passes, distinct == 4 ? 5 : 1);
    }
    if (name == "gap.csv") {
      EXPECT_NE(expected.find("gap.csv:1702:1: expected a uniform time step"), std::string::npos) << expected;
    }
  }
}

TEST(CsvBlockReader, IrregularTimeTakesTheGapsTheWholeFileReaderFindsButNotJitter) {
  TempDir dir("mfdc_blocks_");
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> jitter(-3e-7, 3e-7);
  std::string gaps = "t,x\n", jittered = gaps;
  for (int k = 0; k < 3000; ++k) {
    if (k < 1200 || k > 1210) gaps += fmt::format("{:.17g},{}\n", k * 1e-3, k % 7);  // two gaps: 11 and 3 samples
    if (k == 2500 || k == 2501 || k == 2502) gaps.resize(gaps.rfind('\n', gaps.size() - 2) + 1);
    jittered += fmt::format("{:.17g},{}\n", k * 1e-3 + (k > 2000 ? jitter(rng) : 0.0), k % 7);
  }
  CsvReadOptions options;
  options.irregular_time = true;
  options.time_step_tolerance = 1e-4;  // the jitter (up to 3e-4 of the step) is beyond it
  const std::string gap_file = dir.Write("gaps.csv", gaps), jitter_file = dir.Write("jitter.csv", jittered);
  const Log whole = ReadCsvLog(gap_file, options);
  ASSERT_EQ(whole.gaps.size(), 2u);
  for (std::size_t block_bytes : {std::size_t{300}, std::size_t{1} << 20}) {
    CsvBlockReader reader(gap_file, options, block_bytes);
    CsvBlockOptions blocks;
    blocks.block_bytes = block_bytes;
    const CsvLogScan scan = ScanCsvLog(reader, {}, blocks);
    EXPECT_EQ(scan.gaps, whole.gaps) << block_bytes;
    EXPECT_EQ(std::bit_cast<std::uint64_t>(scan.step), std::bit_cast<std::uint64_t>(whole.step)) << block_bytes;
    EXPECT_EQ(scan.rows, whole.rows());
  }
  // Without irregular time the gap is refused where the whole-file reader refuses it.
  EXPECT_EQ(ScanError(gap_file, 300), WholeFileError(gap_file));
  // Jitter the whole-file reader resamples; in blocks it is refused at its first step, by line.
  EXPECT_NO_THROW(ReadCsvLog(jitter_file, options));
  const std::string refusal = ScanError(jitter_file, 300, options);
  EXPECT_EQ(refusal.rfind(jitter_file + ":", 0), 0u) << refusal;
  EXPECT_NE(refusal.find(": expected a uniform time step in column 't' between gaps"), std::string::npos) << refusal;
  EXPECT_NE(refusal.find("not jitter"), std::string::npos) << refusal;
}

TEST(CsvBlockReader, CommentLinesAmongTheRowsAreSkippedInBlocksAsWhole) {
  // Notes in every form a logger writes them: runs, leading blanks, CRLF, before the first row,
  // across any block boundary, at the end.
  TempDir dir("mfdc_blocks_");
  const std::string plain = LogText(700);
  std::string noted;
  std::size_t line = 0;
  for (std::size_t at = 0; at < plain.size(); ++line) {
    const std::size_t next = plain.find('\n', at) + 1;
    noted += plain.substr(at, next - at);
    if (line % 37 == 5) noted += "# valve opened\n";
    if (line % 91 == 0) noted += "  # two\r\n#\n";
    at = next;
  }
  noted += "# end of run\n";
  const std::string plain_file = dir.Write("plain.csv", plain), noted_file = dir.Write("noted.csv", noted);
  const Log expected = ReadCsvLog(plain_file);
  EXPECT_EQ(ReadCsvLog(noted_file).values, expected.values);
  CsvReadOptions parallel;
  parallel.min_bytes_per_thread = 1024;  // chunks parsed at once, the first comment in any of them
  EXPECT_EQ(ReadCsvLog(noted_file, parallel).values, expected.values);
  // A bad row after the notes is named by its line in the file, however the rows are split.
  std::string bad = noted;
  const std::size_t row_600 = bad.find(fmt::format("\n{:.17g},", 600 * 1e-3)) + 1;
  bad.insert(row_600, "x");
  const std::string bad_file = dir.Write("bad.csv", bad);
  const std::string sequential = WholeFileError(bad_file);
  const std::int64_t line_600 = 2 + 600 + (600 / 37 + 1) + 2 * (600 / 91 + 1);
  EXPECT_EQ(sequential.rfind(fmt::format("{}:{}:1: expected a number in column 't'", bad_file, line_600), 0), 0u) << sequential;
  EXPECT_EQ(WholeFileError(bad_file, parallel), sequential);
  EXPECT_EQ(ScanError(bad_file, 50), sequential);
  for (std::size_t block_bytes : {std::size_t{1}, std::size_t{50}, std::size_t{4096}}) {
    CsvBlockReader reader(noted_file, {}, block_bytes);
    EXPECT_EQ(ReadAllBlocks(reader), expected.values) << block_bytes;
    CsvBlockOptions blocks;
    blocks.block_bytes = block_bytes;
    const CsvLogScan scan = ScanCsvLog(reader, {}, blocks);  // a second pass over the blocks
    EXPECT_EQ(scan.rows, expected.rows());
    EXPECT_EQ(std::bit_cast<std::uint64_t>(scan.step), std::bit_cast<std::uint64_t>(expected.step));
    // Where a row is in the file, after a rewind: header, then 700 rows and the notes before row 650.
    const std::int64_t notes_before = static_cast<std::int64_t>(650 / 37 + 1 + 2 * (650 / 91 + 1));
    EXPECT_EQ(reader.dialect().DataLine(650), 2 + 650 + notes_before) << block_bytes;
  }
}

TEST(CsvBlockReader, RefusesFoldersPipesAndBadOptions) {
  TempDir dir("mfdc_blocks_");
  const std::string folder = std::filesystem::temp_directory_path().string();
  EXPECT_THROW(CsvBlockReader(folder, {}), InputError);
  try {
    CsvBlockReader reader("/dev/null", {});
    ADD_FAILURE() << "no refusal for a device";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not a regular file"), std::string::npos) << e.what();
  }
  EXPECT_THROW(CsvBlockReader(dir.Write("missing_dir/none.csv", ""), {}), InputError);
  const std::string file = dir.Write("ok.csv", LogText(20));
  EXPECT_THROW(CsvBlockReader(file, {}, 0), InputError);
  CsvBlockOptions bad;
  bad.max_distinct_steps = 0;
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("max_distinct_steps = 0"), std::string::npos);
}

}  // namespace
}  // namespace mfdc
