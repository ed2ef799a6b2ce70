#pragma once
// The grammar of CSV logs shared by the whole-file reader (ReadCsvLog, core/csv_log.h) and the
// block reader (CsvBlockReader, core/csv_block_reader.h): the header, the data rows and the time
// checks, with their messages. Both readers parse every cell with the same code, so they give the
// same numbers and refuse the same files with the same "<file>:<line>:<column>: ..." message.

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <string>
#include <string_view>
#include <vector>

namespace mfdc::csv {

inline constexpr std::string_view kUtf8Bom = "\xEF\xBB\xBF";

inline bool IsBlank(char c) { return c == ' ' || c == '\t'; }
inline bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

/// Comment lines among the data rows, taken out before the rows are parsed (RemoveCommentLines):
/// for each run of them, the data row that follows it, so that a row's line in the file is known
/// again. One entry per run, not per line.
class CommentLines {
 public:
  /// `count` comment lines just before data row `row`; rows do not decrease from call to call.
  void Add(std::int64_t row, std::int64_t count);
  /// Comment lines before data row `row` (0-based).
  std::int64_t Before(std::int64_t row) const;
  std::size_t runs() const { return rows_.size(); }

 private:
  std::vector<std::int64_t> rows_;   // the row after each run, increasing
  std::vector<std::int64_t> total_;  // comment lines up to and including each run
};

/// What ParseRows throws at a comment line among the rows (not an error: see ParseRows).
struct CommentLineInRows : std::exception {
  const char* what() const noexcept override { return "a comment line among the data rows"; }
};

/// Copies the lines of [begin, end) that are not comment lines (IsCommentLine) to `out`, in order,
/// and returns the bytes written; `out` may be `begin` (the lines only move forward). Records each
/// run of comment lines in *comments (when not null), numbering the data rows from `first_row`.
std::size_t RemoveCommentLines(const char* begin, const char* end, char* out, std::int64_t first_row,
                               CommentLines* comments);

/// How a log is written, found from its first lines (FindDialect): comment lines before the
/// header, the field separator. Loggers write `# key: value` preambles, tab- or semicolon-separated
/// files (the latter where the decimal mark of the locale is a comma; the numbers must still use
/// a point).
struct Dialect {
  char separator = ',';           // ',', ';' or '\t'
  std::int64_t header_line = 1;    // 1-based line of the header (after the comment lines)
  std::size_t header_offset = 0;   // byte of the header's first character in the text
  /// Blanks around fields: spaces, and tabs unless they separate the fields.
  bool IsFieldBlank(char c) const { return c == ' ' || (c == '\t' && separator != '\t'); }
  /// Comment lines among the data rows (owned by the reader), or none.
  const CommentLines* comments = nullptr;
  /// 1-based line in the file of data row `row` (0-based).
  std::int64_t DataLine(std::int64_t row) const { return header_line + 1 + row + (comments ? comments->Before(row) : 0); }
};

/// Whether the line starting at p is a comment: its first non-blank character is '#'.
bool IsCommentLine(const char* p, const char* end);

/// The dialect of the text [begin, end) (after any byte-order mark): skips comment lines, then
/// picks the separator that occurs most often outside double quotes in the header line (','
/// on a tie or when there is none). `complete` = false (a prefix of a file): returns false when
/// the text ends before the header line does (read more), true otherwise. A file of comments only
/// is refused (InputError naming `path`).
bool FindDialect(const char* begin, const char* end, bool complete, const std::string& path, Dialect* dialect);

/// Throws InputError "<path>:<line>:<column>: <what>".
[[noreturn]] void Fail(const std::string& path, std::int64_t line, std::int64_t column, const std::string& what);
/// Refuses a log whose every line after the header is a comment line, at the first of them.
[[noreturn]] void FailOnlyCommentLines(const std::string& path, const Dialect& dialect, const std::vector<std::string>& names);

/// 1-based column in characters (UTF-8 code points) of `pos` in the line starting at `line_start`.
std::int64_t CharColumn(const char* line_start, const char* pos);

/// Column names as a message shows them (core/echo.h): at most 10 of them, cut at 120 bytes.
std::string JoinNames(const std::vector<std::string>& names);

/// Number of '\n' in [p, end).
std::size_t CountLineEnds(const char* p, const char* end);

/// The column names of the header line [line_begin, line_end) (line_end at its '\n' or the end of
/// the text), fields split at dialect.separator. A name may be quoted ("pos [m]"; "" is a quote
/// inside quotes). A unit at the end of a name, `pos [m]` or `pos (m)` (a blank before the
/// parenthesis: `f(x)` is a name), is split off: the name is
/// `pos`, *units (when given, one per name, "" for none) gets `m`. Refuses empty names, duplicate
/// names (after the units are split off) and unclosed quotes, on the header's line.
std::vector<std::string> ParseHeader(const char* line_begin, const char* line_end, const std::string& path,
                                     const Dialect& dialect, std::vector<std::string>* units = nullptr);

/// Whether every header name parses as a number (a file without a header row).
bool HeaderLooksLikeData(const std::vector<std::string>& names);

/// Index of the time column, or a refusal (on the header's line) naming the columns found.
Eigen::Index FindTimeColumn(const std::vector<std::string>& names, const std::string& time_column,
                            const std::string& path, std::int64_t header_line = 1);

/// Character column of field `field` (0-based, after blanks) in the `row`-th line (0-based) of
/// the text starting at `text`, for messages about values that parsed but are wrong in context.
std::int64_t FieldColumn(const char* text, const char* end, Eigen::Index row, Eigen::Index field,
                         const Dialect& dialect);

/// Data rows of a text of whole rows [begin, end): every row but the last ends with a line end,
/// the last one may (a block cut after a line end) or may not (the end of the file).
Eigen::Index CountRows(const char* begin, const char* end);

/// Parses the data rows of the text [begin, end) (whole rows, as for CountRows; `begin` is the
/// first byte of data row `first_row`, 0-based, of the file, which numbers the lines in messages)
/// into values (resized to rows x names.size(), column-major). Uses up to `chunks` threads over
/// contiguous row ranges; the values and the error (always that of the first bad line) do not
/// depend on it. Throws CommentLineInRows when the first bad line is a comment line: the caller
/// takes them out (RemoveCommentLines) and parses again, so a log without one pays nothing.
void ParseRows(const char* begin, const char* end, Eigen::Index first_row, const std::vector<std::string>& names,
               const std::string& path, std::size_t chunks, const Dialect& dialect, Eigen::MatrixXd* values);

/// How many chunks a text of `bytes` bytes is parsed in: one per thread, each at least
/// `min_bytes_per_thread` long.
std::size_t ChunkCount(std::size_t bytes, std::size_t min_bytes_per_thread);

/// Messages of the time checks (without the "<file>:<line>:<column>: " prefix).
std::string TooFewSamplesMessage(const std::string& time_name, Eigen::Index samples);
/// Data row k (0-based) has time t, not above the previous time.
std::string NotIncreasingMessage(const std::string& time_name, double t, double previous, Eigen::Index k);
std::string NonUniformStepMessage(const std::string& time_name, double previous, double t, double median,
                                  double tolerance);
/// A step shorter than half the median step (jitter is accepted within a factor of 2).
std::string ShortStepMessage(const std::string& time_name, double previous, double t, double median);
/// A jittered step in a log read in blocks, where only gaps are taken (jitter is resampled, which
/// needs the whole log).
std::string JitterInBlocksMessage(const std::string& time_name, double previous, double t, double median, double tolerance);
/// Irregular time (CsvReadOptions::irregular_time): a step is jitter when within a factor of
/// kJitterFactor of the median step, a gap (a segment break) when longer than that.
inline constexpr double kJitterFactor = 2.0;
/// Whether a step differs from the median step by more than the tolerance (relative).
inline bool StepIsNonUniform(double step, double median, double tolerance) {
  return std::abs(step - median) > tolerance * median;
}

}  // namespace mfdc::csv
