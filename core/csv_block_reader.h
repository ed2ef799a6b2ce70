#pragma once
// CSV logs larger than memory: the grammar of ReadCsvLog (core/csv_log.h) read a block of rows
// at a time through a bounded buffer (pread, no mapping of the whole file, so neither the text
// nor the values of the whole log are ever resident), and the checks ReadCsvLog runs over the
// whole time column done in one streaming pass.

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/csv_log.h"
#include "core/csv_parsing.h"

namespace mfdc {

struct CsvBlockOptions {
  /// Bytes of CSV text read and parsed at a time; a line longer than this is read whole. The
  /// default 1 MiB (about 13,000 rows of a four-column log) keeps the text and its values in cache
  /// between the read and the parse (larger blocks were slower: docs/performance.md).
  std::size_t block_bytes = std::size_t{1} << 20;
  /// Distinct time steps counted in memory to find the exact median step in the first pass
  /// (table of 32 bytes per value). A log with more (jittered time stamps) finds the median by
  /// four more passes over the file instead. Default 65536; the result does not depend on it.
  std::size_t max_distinct_steps = std::size_t{1} << 16;

  /// Returns false and fills *error (naming the option and its value) when an option is invalid.
  bool IsValid(std::string* error) const;
};

/// Reads a CSV log's data rows in blocks. The header is read and checked on construction, with
/// ReadCsvLog's messages (empty file, header-only file, bad or duplicate names, missing time
/// column); each block is parsed by ReadCsvLog's row parser, so values are bit-identical and a
/// bad row is refused with the same "<file>:<line>:<column>: ..." message. Time checks are not
/// done here (they need the whole column): see ScanCsvLog. The file must be a regular file, so
/// that it can be read again from the start (Rewind). Comment lines among the rows are skipped, as
/// ReadCsvLog skips them; the reader keeps one entry per run of them (at most kMaxCommentRuns).
class CsvBlockReader {
 public:
  /// Runs of comment lines among the data rows the reader keeps track of (16 bytes each), beyond
  /// which a log is refused: its memory would grow with the log.
  static constexpr std::size_t kMaxCommentRuns = std::size_t{1} << 20;
  /// Throws InputError naming the file when it cannot be opened, is a folder, a pipe or a
  /// device, or its header is refused; and naming the option when an option is invalid.
  CsvBlockReader(const std::string& path, const CsvReadOptions& options = {},
                 std::size_t block_bytes = CsvBlockOptions{}.block_bytes);
  ~CsvBlockReader();
  CsvBlockReader(const CsvBlockReader&) = delete;
  CsvBlockReader& operator=(const CsvBlockReader&) = delete;

  const std::string& path() const { return path_; }
  const CsvReadOptions& options() const { return options_; }
  const std::vector<std::string>& names() const { return names_; }
  /// Units from the header (Log::units), one per name.
  const std::vector<std::string>& units() const { return units_; }
  /// Comment lines, separator and header line, as found in the file.
  const csv::Dialect& dialect() const { return dialect_; }
  /// Column of the time (options().time_column), or -1 when options().require_time is false.
  Eigen::Index time_index() const { return time_index_; }
  /// Size of the file in bytes.
  std::uint64_t file_bytes() const { return file_bytes_; }

  /// Parses the next block of rows into *values (rows x names().size(), column-major); returns
  /// false, leaving *values alone, when every row has been read.
  bool Next(Eigen::MatrixXd* values);
  /// Data row (0-based; line dialect().DataLine(first_row()) of the file) of the last block's first row.
  Eigen::Index first_row() const { return first_row_; }
  /// Data rows returned so far.
  Eigen::Index rows_read() const { return rows_read_; }
  /// Character column where field `field` of row `row` of the last block starts, as in messages.
  std::int64_t FieldColumn(Eigen::Index row, Eigen::Index field) const;
  /// Starts again at the first data row.
  void Rewind();

 private:
  void ReadFully(char* out, std::size_t bytes, std::uint64_t offset) const;

  std::string path_;
  CsvReadOptions options_;
  std::size_t block_bytes_;
  int fd_ = -1;
  std::uint64_t file_bytes_ = 0;
  std::uint64_t data_begin_ = 0;  // first byte of the first data row
  std::uint64_t data_end_ = 0;    // after the last non-blank byte (trailing blank lines are not rows)
  std::vector<std::string> names_;
  std::vector<std::string> units_;
  csv::Dialect dialect_;
  csv::CommentLines comments_;          // comment lines among the data rows (dialect_.comments)
  std::uint64_t comments_known_ = 0;    // file bytes whose comment lines comments_ holds
  Eigen::Index time_index_ = -1;
  std::vector<char> buffer_;
  std::uint64_t position_ = 0;  // next byte of the file to read into the buffer
  std::size_t filled_ = 0;      // bytes of the buffer holding text
  std::size_t consumed_ = 0;    // bytes of the buffer taken as the last block
  std::size_t parsed_ = 0;      // bytes of its rows, comment lines taken out (FieldColumn reads them)
  Eigen::Index first_row_ = 0;
  Eigen::Index rows_read_ = 0;
};

/// What ReadCsvLog returns about a log, but its values.
struct CsvLogScan {
  std::vector<std::string> names;
  Eigen::Index time_index = -1;
  Eigen::Index rows = 0;  // data rows
  double step = 0;        // h as Log::step: (t_last - t_first) / (rows - 1), or the mean step over the stretches; 0 without require_time
  /// With CsvReadOptions::irregular_time, the rows that start a stretch after a gap (a step over
  /// csv::kJitterFactor median steps), as Log::gaps. Jitter is not resampled in blocks: a step
  /// off the median by more than the tolerance, and not a gap, is refused.
  std::vector<Eigen::Index> gaps;
  Eigen::Index blocks = 0;
  int passes = 0;         // reads of the whole file (1, or 5 when the median needed them)
};

/// Reads the whole log once, from its first row, and runs every check ReadCsvLog runs, refusing
/// with the same message for the same file: the first bad row (any column), then too few samples,
/// then the first time not strictly increasing, then the first step farther than the tolerance
/// from the median step (a gap is none with CsvReadOptions::irregular_time). The exact median (the element of rank (rows - 1) / 2 of the steps, as
/// ReadCsvLog's) comes from a table of the distinct steps, or, beyond
/// options.max_distinct_steps of them, from four more passes that fix 16 bits of it each (steps
/// are positive, so their bit patterns sort as they do). on_block (optional) sees every block of
/// the first pass as it is read, before the time checks are complete. Leaves the reader at the end.
CsvLogScan ScanCsvLog(CsvBlockReader& reader,
                      const std::function<void(const Eigen::MatrixXd& block, Eigen::Index first_row)>& on_block = {},
                      const CsvBlockOptions& options = {});

}  // namespace mfdc
