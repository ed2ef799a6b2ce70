#pragma once
// Measured logs: a CSV file with a header row of column names and one row per sample, the time
// column strictly increasing with a uniform step (the paper's sample time h).

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace mfdc {

struct CsvReadOptions {
  /// Name of the time column. Empty (the default): the first column named t, time or timestamp,
  /// in any case (CsvTimeColumnCandidates), preferred in that order.
  std::string time_column;
  /// A time step is uniform when |t[k+1] - t[k] - s| <= time_step_tolerance * s, s the median step;
  /// the sample time is then h = (t_last - t_first) / (m - 1). Default 1e-3 (0.1 % of the step).
  double time_step_tolerance = 1e-3;
  /// Accept irregular time (real loggers' clocks): steps within a factor of 2 (csv::kJitterFactor)
  /// of the median step are jitter, longer steps are gaps that cut the log into stretches
  /// (Log::gaps); only a step shorter than half the median is refused. Off (the default): every
  /// step must be within time_step_tolerance of the median.
  bool irregular_time = false;
  /// Whether to run the time-column checks at all (off for logs without a time base, e.g. the
  /// regression data of a Lasso reference).
  bool require_time = true;
  /// Data rows are split into up to ThreadCount() contiguous chunks parsed in parallel, each chunk
  /// at least this many bytes; logs shorter than 2 * min_bytes_per_thread are parsed on one thread,
  /// where starting threads would cost more than it saves. The result (values and the error
  /// reported, always the one on the first offending line) does not depend on it. Default 512 KiB.
  std::size_t min_bytes_per_thread = std::size_t{512} << 10;

  /// Returns false and fills *error (naming the option and its value) when an option is invalid.
  bool IsValid(std::string* error) const;
};

/// A parsed log. Column k of `values` holds the samples of `names[k]`, in file order (the time
/// column included); rows are samples.
struct Log {
  std::string path;                // for messages
  std::vector<std::string> names;  // header, file order
  Eigen::MatrixXd values;          // samples x columns, column-major so each signal is contiguous
  double step = 0;                 // uniform sample time h (0 when require_time is false)
  Eigen::Index time_index = -1;    // column of the time, or -1
  /// Units written in the header (`pos [m]` or `pos (m)`: name pos, unit m), one per name, ""
  /// for none.
  std::vector<std::string> units;
  std::int64_t header_line = 1;    // line of the header (after `#` comment lines)
  char separator = ',';            // of the fields: ',', ';' or '\t'
  /// CsvReadOptions::irregular_time: whether every step is within time_step_tolerance of the
  /// median (then `step` is the mean step, as for a uniform log; otherwise the mean of the steps
  /// that are not gaps),
  /// the largest |step - median| / median, and the rows that start a new stretch after a gap
  /// (a step longer than csv::kJitterFactor median steps), increasing.
  bool uniform = true;
  double max_step_deviation = 0;
  std::vector<Eigen::Index> gaps;

  Eigen::Index rows() const { return values.rows(); }
  /// Index of a column by name; throws InputError "<path>: no column '<name>' (columns: ...)".
  Eigen::Index Column(std::string_view name) const;
  bool HasColumn(std::string_view name) const;
  /// The time column as a vector view; throws InputError when there is none (require_time = false).
  Eigen::Ref<const Eigen::VectorXd> Time() const;
  /// Columns gathered by name, in the order given (samples x names.size()).
  Eigen::MatrixXd Select(const std::vector<std::string>& names) const;
};

/// Index of a column by name among `names`; throws InputError "<path>: no column '<name>' (columns: ...)".
Eigen::Index FindColumn(const std::string& path, const std::vector<std::string>& names, std::string_view name);

/// Reads and validates a CSV log. Accepts: `#` comment lines before the header and among the rows
/// (skipped; messages still count them as lines of the file), fields separated
/// by ',', ';' or tabs (the one most frequent in the header), quoted header names, units in header
/// names (Log::units), columns in any order, LF or CRLF line ends, spaces or
/// tabs around separators, scientific notation, a leading '+', a UTF-8 byte-order mark, a trailing
/// newline or not, blank trailing lines (a blank line before the last row is refused). The column in
/// messages counts characters (UTF-8 code points) from 1 and points at the start of the offending field.
/// Refuses with InputError "<file>:<line>:<column>: <what was expected>": a row with more or fewer
/// fields than the header, a token that is not a number, NaN or Inf, time not strictly increasing,
/// a non-uniform time step (CsvReadOptions::irregular_time relaxes it), a missing time column, an empty or header-only file, duplicate or
/// empty header names, fewer than 2 samples when the time is required. Numbers are parsed with
/// fast_float (no iostreams). A regular file is mapped read-only rather than copied, so the peak
/// memory is the matrix plus page cache; pipes and other special files are read into a buffer.
/// For logs larger than memory, CsvBlockReader and ScanCsvLog (core/csv_block_reader.h) read the
/// same grammar a block of rows at a time, with the same numbers and the same messages.
Log ReadCsvLog(const std::string& path, const CsvReadOptions& options = {});

/// Same as ReadCsvLog on text already in memory; `path` is used in messages only.
Log ParseCsvLog(std::string_view text, const std::string& path, const CsvReadOptions& options = {});

/// Writes a log as CSV (header, then rows with 17 significant digits so values round-trip),
/// atomically. Throws InputError for what ReadCsvLog would refuse: non-finite values, empty or
/// duplicate names, names with commas, line breaks or surrounding blanks, and a name count that
/// differs from values.cols().
void WriteCsvLog(const std::string& path, const std::vector<std::string>& names,
                 const Eigen::Ref<const Eigen::MatrixXd>& values);

}  // namespace mfdc
