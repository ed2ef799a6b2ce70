// libFuzzer target: the streaming CSV log reader as `identify --stream` runs it (ScanCsvLog over
// a CsvBlockReader, then Rewind and a second pass of Next), checked against the whole-file reader
// ReadCsvLog on the same file: both accept or both refuse with the same message, and an accepted
// log gives the same rows, step and values in both passes. The first input byte picks the block
// size (1 to 256 bytes, so rows straddle block ends), the table of distinct steps (1 to 4, so
// the median often comes from the radix passes) and, by its lowest bit, irregular time (gaps cut
// the log in both readers; jitter, which only the whole-file reader resamples, is refused in
// blocks); the rest is the file.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "core/csv_block_reader.h"
#include "core/csv_log.h"
#include "core/error.h"
#include "tests/fuzz/fuzz_common.h"

namespace {

[[noreturn]] void Disagree(const std::string& what) {
  std::fprintf(stderr, "streaming and whole-file readers disagree: %s\n", what.c_str());
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  using namespace mfdc;
  if (size == 0) return 0;
  mfdc::CsvBlockOptions blocks;
  blocks.block_bytes = 1 + data[0];
  blocks.max_distinct_steps = 1 + (data[0] >> 6);
  const std::string_view text = fuzz::AsText(data + 1, size - 1);
  const std::string& path = fuzz::WriteScratchFile(text);
  if (path.empty()) return 0;
  CsvReadOptions options;
  options.irregular_time = (data[0] & 1) != 0;

  std::string whole_error;
  Log whole;
  try {
    whole = ReadCsvLog(path, options);
  } catch (const Error& e) {
    whole_error = e.what();
    fuzz::CheckMessage(whole_error, path.c_str(), text);
  }

  std::string stream_error;
  CsvLogScan scan;
  Eigen::MatrixXd first_pass;
  try {
    CsvBlockReader reader(path, options, blocks.block_bytes);
    scan = ScanCsvLog(
        reader,
        [&](const Eigen::MatrixXd& block, Eigen::Index) {
          first_pass.conservativeResize(first_pass.rows() + block.rows(), block.cols());
          first_pass.bottomRows(block.rows()) = block;
        },
        blocks);
    // The second pass, as the identification reads the selected columns.
    reader.Rewind();
    Eigen::MatrixXd block;
    Eigen::Index row = 0;
    while (reader.Next(&block)) {
      if (reader.first_row() != row || row + block.rows() > first_pass.rows() ||
          !(first_pass.middleRows(row, block.rows()).array() == block.array()).all()) {
        Disagree("the second pass differs from the first");
      }
      row += block.rows();
    }
    if (row != scan.rows) Disagree("the second pass has another row count");
  } catch (const Error& e) {
    stream_error = e.what();
    fuzz::CheckMessage(stream_error, path.c_str(), text);
  }

  // Jitter the whole-file reader took (a step off the median, not a gap) is refused in blocks.
  const bool jitter = options.irregular_time && whole_error.empty() && whole.max_step_deviation > 0;
  if (jitter && stream_error.find("between gaps") != std::string::npos) return 0;
  if (whole_error != stream_error) Disagree("refusals '" + whole_error + "' and '" + stream_error + "'");
  if (!whole_error.empty()) return 0;
  if (scan.rows != whole.rows() || scan.names != whole.names || scan.time_index != whole.time_index) {
    Disagree("rows, names or time column");
  }
  // The step: the same formula on the same first and last times.
  if (scan.step != whole.step) Disagree("step " + std::to_string(scan.step) + " and " + std::to_string(whole.step));
  if (scan.gaps != whole.gaps) Disagree("gaps");
  if (first_pass.rows() != whole.values.rows() || !(first_pass.array() == whole.values.array()).all()) {
    Disagree("values");
  }
  return 0;
}
