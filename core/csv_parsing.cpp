#include "core/csv_parsing.h"

#include <fast_float/fast_float.h>
#include <fmt/format.h>
#include <fmt/ranges.h>
#if defined(__AVX2__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cctype>
#include <bit>
#include <cassert>
#include <cstring>
#include <exception>
#include <unordered_map>

#include "core/echo.h"
#include "core/error.h"
#include "core/parallel_for.h"

namespace mfdc::csv {

namespace {

// One number starting exactly at p (no leading blanks). fast_float follows std::from_chars, which
// refuses a leading '+'; spreadsheets and some loggers write one, so it is accepted here. Returns
// the end of the number, or nullptr when p does not start a number.
inline const char* ParseNumber(const char* p, const char* end, double& value) {
  fast_float::from_chars_result r = fast_float::from_chars(p, end, value);
  if (r.ec == std::errc()) [[likely]]
    return r.ptr;
  if (end - p >= 2 && p[0] == '+' && p[1] != '+' && p[1] != '-') {
    r = fast_float::from_chars(p + 1, end, value);
    if (r.ec == std::errc()) return r.ptr;
  }
  return nullptr;
}

std::string FieldCount(std::size_t n) { return fmt::format("{} field{}", n, n == 1 ? "" : "s"); }

// Data rows of one text, parsed in one pass by a loop that only checks that every field is a
// finite number followed by the expected separator; anything else hands the row to Diagnose(),
// which re-reads it carefully to say what is wrong and where.
class RowParser {
 public:
  RowParser(const char* end, Eigen::Index first_row, const std::vector<std::string>& names, const std::string& path,
            const Dialect& dialect)
      : end_(end), first_row_(first_row), names_(names), path_(path), dialect_(dialect) {}

  // Rows [row_begin, row_end) (0-based in the text), row_begin starting at p, into out[r + c * ld].
  void Parse(double* out_base, Eigen::Index ld, Eigen::Index row_begin, Eigen::Index row_end, const char* p) const {
    const char* const end = end_;
    const char sep = dialect_.separator;
    const auto n = static_cast<Eigen::Index>(names_.size());
    for (Eigen::Index r = row_begin; r < row_end; ++r) {
      const char* const line = p;
      double* out = out_base + r;
      for (Eigen::Index c = 0; c < n; ++c, out += ld) {
        while (p < end && dialect_.IsFieldBlank(*p)) ++p;
        double v;
        const char* q = ParseNumber(p, end, v);
        if (!q || !std::isfinite(v)) [[unlikely]]
          Diagnose(r, line);
        p = q;
        while (p < end && dialect_.IsFieldBlank(*p)) ++p;
        if (c + 1 < n) {
          if (p < end && *p == sep) [[likely]] {
            ++p;
          } else {
            Diagnose(r, line);
          }
        } else if (p < end) {
          if (*p == '\n') [[likely]] {
            ++p;
          } else if (*p == '\r' && p + 1 < end && p[1] == '\n') {
            p += 2;
          } else {
            Diagnose(r, line);
          }
        }
        *out = v;
      }
    }
  }

 private:
  // Row r (0-based in the text) starting at `line` failed the fast checks: find the first problem
  // in it, in the order a reader would: blank line, wrong field count, then field by field.
  [[noreturn, gnu::noinline, gnu::cold]] void Diagnose(Eigen::Index r, const char* line) const {
    const std::int64_t line_no = dialect_.DataLine(static_cast<std::int64_t>(first_row_ + r));
    const char sep = dialect_.separator;
    auto blank = [this](char c) { return dialect_.IsFieldBlank(c); };
    const char* line_end = static_cast<const char*>(std::memchr(line, '\n', static_cast<std::size_t>(end_ - line)));
    if (!line_end) line_end = end_;
    const char* content_end = line_end;
    if (content_end > line && content_end[-1] == '\r') --content_end;
    const std::size_t n = names_.size();

    if (IsCommentLine(line, content_end)) throw CommentLineInRows();
    if (std::all_of(line, content_end, IsBlank)) {
      Fail(path_, line_no, 1,
           fmt::format("expected {} as in the header, found a blank line (blank lines are allowed only at "
                       "the end of the file)",
                       FieldCount(n)));
    }
    const std::size_t fields = 1 + static_cast<std::size_t>(std::count(line, content_end, sep));
    if (fields > n) {
      const char* extra = line;
      for (std::size_t k = 0; k < n; ++k) extra = std::find(extra, content_end, sep) + 1;
      while (extra < content_end && blank(*extra)) ++extra;
      Fail(path_, line_no, CharColumn(line, extra),
           fmt::format("expected {} as in the header, found {} (too many fields)", FieldCount(n), fields));
    }
    if (fields < n) {
      Fail(path_, line_no, CharColumn(line, content_end),
           fmt::format("expected {} as in the header, found {} (too few fields)", FieldCount(n), fields));
    }
    const char* field = line;
    for (std::size_t c = 0; c < n; ++c) {
      const char* comma = std::find(field, content_end, sep);
      const char* a = field;
      const char* b = comma;
      while (a < b && blank(*a)) ++a;
      while (b > a && blank(b[-1])) --b;
      const std::string_view token(a, static_cast<std::size_t>(b - a));
      if (token.empty()) {
        Fail(path_, line_no, CharColumn(line, a),
             fmt::format("expected a number in column '{}', found an empty field", Echo(names_[c])));
      }
      double v;
      const char* q = ParseNumber(a, b, v);
      if (q != b) {
        Fail(path_, line_no, CharColumn(line, a),
             fmt::format("expected a number in column '{}', found '{}'", Echo(names_[c]), Echo(token)));
      }
      if (!std::isfinite(v)) {
        const char* digits = a + (*a == '-' || *a == '+');
        const bool overflow = digits < b && ((*digits >= '0' && *digits <= '9') || *digits == '.');
        Fail(path_, line_no, CharColumn(line, a),
             fmt::format("expected a finite number in column '{}', found '{}': non-finite value not allowed{}",
                         Echo(names_[c]), Echo(token), overflow ? " (magnitude beyond the double range)" : ""));
      }
      field = comma + 1;
    }
    // The fast loop and this one accept the same rows; reaching here is a bug in one of them.
    assert(false && "row refused by the fast parser but accepted by Diagnose");
    Fail(path_, line_no, 1, "unreadable row");
  }

  const char* end_;
  Eigen::Index first_row_;
  const std::vector<std::string>& names_;
  const std::string& path_;
  const Dialect dialect_;
};

// The end of the line ends that count rows: a text cut right after a line end has as many rows
// as line ends, one that ends inside its last row one more.
const char* CountEnd(const char* begin, const char* end) { return end > begin && end[-1] == '\n' ? end - 1 : end; }

}  // namespace

void Fail(const std::string& path, std::int64_t line, std::int64_t column, const std::string& what) {
  throw InputError(fmt::format("{}:{}:{}: {}", path, line, column, what));
}

// Editors count characters: continuation bytes 10xxxxxx do not start one.
std::int64_t CharColumn(const char* line_start, const char* pos) {
  std::int64_t column = 1;
  for (const char* q = line_start; q < pos; ++q) {
    if ((static_cast<unsigned char>(*q) & 0xC0) != 0x80) ++column;
  }
  return column;
}

std::string JoinNames(const std::vector<std::string>& names) {
  constexpr std::size_t kShown = 10;
  std::string joined;
  for (std::size_t i = 0; i < std::min(kShown, names.size()); ++i) {
    if (i) joined += ", ";
    joined += names[i];
  }
  // One cut for the whole list: ten names of escaped bytes would make a message of kilobytes.
  std::string text = Echo(joined, 120);
  if (names.size() > kShown) text += fmt::format(", ... ({} columns)", names.size());
  return text;
}

// Lines are short (~80 bytes), so one memchr call per line costs more in calls than in scanning;
// with AVX2, 32 bytes are compared at once.
std::size_t CountLineEnds(const char* p, const char* end) {
  std::size_t count = 0;
#if defined(__AVX2__)
  const __m256i newline = _mm256_set1_epi8('\n');
  for (; end - p >= 32; p += 32) {
    const __m256i chunk = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
    const auto mask = static_cast<unsigned>(_mm256_movemask_epi8(_mm256_cmpeq_epi8(chunk, newline)));
    count += static_cast<std::size_t>(std::popcount(mask));
  }
#endif
  while (p < end) {
    const void* q = std::memchr(p, '\n', static_cast<std::size_t>(end - p));
    if (!q) break;
    ++count;
    p = static_cast<const char*>(q) + 1;
  }
  return count;
}

bool IsCommentLine(const char* p, const char* end) {
  while (p < end && IsBlank(*p)) ++p;
  return p < end && *p == '#';
}

void CommentLines::Add(std::int64_t row, std::int64_t count) {
  assert(rows_.empty() || row >= rows_.back());
  if (count <= 0) return;
  if (!rows_.empty() && rows_.back() == row) {
    total_.back() += count;  // a run that a block boundary cut in two
    return;
  }
  rows_.push_back(row);
  total_.push_back((total_.empty() ? 0 : total_.back()) + count);
}

std::int64_t CommentLines::Before(std::int64_t row) const {
  // The last run whose following row is at most `row` (comments just before `row` count).
  const auto it = std::upper_bound(rows_.begin(), rows_.end(), row);
  return it == rows_.begin() ? 0 : total_[static_cast<std::size_t>(it - rows_.begin() - 1)];
}

void FailOnlyCommentLines(const std::string& path, const Dialect& dialect, const std::vector<std::string>& names) {
  Fail(path, dialect.DataLine(0), 1,
       fmt::format("expected data rows after the header, found only comment lines (columns: {})", JoinNames(names)));
}

std::size_t RemoveCommentLines(const char* begin, const char* end, char* out, std::int64_t first_row,
                               CommentLines* comments) {
  char* const start = out;
  std::int64_t row = first_row, run = 0;
  for (const char* line = begin; line < end;) {
    const char* newline = static_cast<const char*>(std::memchr(line, '\n', static_cast<std::size_t>(end - line)));
    const char* next = newline ? newline + 1 : end;
    if (IsCommentLine(line, next)) {
      ++run;
    } else {
      if (run > 0 && comments) comments->Add(row, run);
      run = 0;
      std::memmove(out, line, static_cast<std::size_t>(next - line));
      out += next - line;
      ++row;
    }
    line = next;
  }
  if (run > 0 && comments) comments->Add(row, run);
  return static_cast<std::size_t>(out - start);
}

bool FindDialect(const char* begin, const char* end, bool complete, const std::string& path, Dialect* dialect) {
  *dialect = Dialect{};
  const char* line = begin;
  for (;;) {
    const char* line_end = static_cast<const char*>(std::memchr(line, '\n', static_cast<std::size_t>(end - line)));
    if (!line_end && !complete) return false;
    if (!line_end) line_end = end;
    if (!IsCommentLine(line, line_end)) break;
    if (line_end == end) {
      Fail(path, dialect->header_line, 1,
           "expected a header row of column names after the comment lines, found only comment lines ('#')");
    }
    line = line_end + 1;
    ++dialect->header_line;
  }
  dialect->header_offset = static_cast<std::size_t>(line - begin);
  const char* line_end = static_cast<const char*>(std::memchr(line, '\n', static_cast<std::size_t>(end - line)));
  if (!line_end) line_end = end;
  // The separator occurring most often in the header, quoted names aside.
  std::size_t commas = 0, semicolons = 0, tabs = 0;
  bool quoted = false;
  for (const char* p = line; p < line_end; ++p) {
    if (*p == '"') quoted = !quoted;
    if (quoted) continue;
    commas += *p == ',';
    semicolons += *p == ';';
    tabs += *p == '\t';
  }
  if (semicolons > commas && semicolons >= tabs) {
    dialect->separator = ';';
  } else if (tabs > commas && tabs > semicolons) {
    dialect->separator = '\t';
  }
  return true;
}

namespace {

// Splits a unit off the end of a column name: "pos [m]", "pos[m]" and "pos (m)" are the column pos in m.
// A name that is only a bracketed text ("[m]") keeps it.
void SplitUnit(std::string& name, std::string& unit) {
  unit.clear();
  if (name.size() < 2) return;
  const char close = name.back();
  const char open = close == ']' ? '[' : close == ')' ? '(' : '\0';
  if (!open) return;
  const std::size_t at = name.rfind(open);
  if (at == std::string::npos || at == 0) return;
  // "f(x)" is a name; a unit in parentheses follows a blank: "pos (m)".
  if (open == '(' && !IsBlank(name[at - 1])) return;
  std::size_t base_end = at;
  while (base_end > 0 && IsBlank(name[base_end - 1])) --base_end;
  if (base_end == 0) return;
  std::string inside = name.substr(at + 1, name.size() - at - 2);
  const auto first = inside.find_first_not_of(" \t");
  inside = first == std::string::npos ? std::string() : inside.substr(first, inside.find_last_not_of(" \t") - first + 1);
  unit = std::move(inside);
  name.resize(base_end);
}

}  // namespace

std::vector<std::string> ParseHeader(const char* line_begin, const char* line_end, const std::string& path,
                                     const Dialect& dialect, std::vector<std::string>* units) {
  const char* content_end = line_end;
  if (content_end > line_begin && content_end[-1] == '\r') --content_end;
  const std::int64_t line_no = dialect.header_line;
  const char sep = dialect.separator;
  auto blank = [&dialect](char c) { return dialect.IsFieldBlank(c); };
  std::vector<std::string> names;
  if (units) units->clear();
  std::unordered_map<std::string, std::size_t> seen;
  const char* field = line_begin;
  for (std::size_t k = 1;; ++k) {
    const char* a = field;
    while (a < content_end && blank(*a)) ++a;
    std::string name;
    const char* next;  // the separator after the field, or content_end
    if (a < content_end && *a == '"') {
      // A quoted name: up to the closing quote, "" standing for one quote.
      const char* p = a + 1;
      for (;;) {
        if (p == content_end) {
          Fail(path, line_no, CharColumn(line_begin, a),
               fmt::format("expected a closing '\"' for the quoted name in header field {}", k));
        }
        if (*p == '"') {
          if (p + 1 < content_end && p[1] == '"') {
            name += '"';
            p += 2;
            continue;
          }
          ++p;
          break;
        }
        name += *p++;
      }
      while (p < content_end && blank(*p)) ++p;
      if (p < content_end && *p != sep) {
        Fail(path, line_no, CharColumn(line_begin, p),
             fmt::format("expected '{}' or the end of the line after the quoted name in header field {}, found '{}'",
                         sep == '\t' ? "\\t" : std::string(1, sep), k, Echo(std::string_view(p, 1))));
      }
      next = p;
    } else {
      next = std::find(a, content_end, sep);
      const char* b = next;
      while (b > a && blank(b[-1])) --b;
      name.assign(a, static_cast<std::size_t>(b - a));
    }
    std::string unit;
    SplitUnit(name, unit);
    if (name.empty()) {
      Fail(path, line_no, CharColumn(line_begin, a),
           fmt::format("expected a column name in header field {}, found an empty name", k));
    }
    const auto [it, inserted] = seen.emplace(name, k);
    if (!inserted) {
      Fail(path, line_no, CharColumn(line_begin, a),
           fmt::format("duplicate column name '{}' in header field {} (already field {}): expected unique names",
                       Echo(name), k, it->second));
    }
    names.push_back(std::move(name));
    if (units) units->push_back(std::move(unit));
    if (next == content_end) break;
    field = next + 1;
  }
  return names;
}

bool HeaderLooksLikeData(const std::vector<std::string>& names) {
  for (const std::string& name : names) {
    double v;
    const char* e = name.data() + name.size();
    if (ParseNumber(name.data(), e, v) != e) return false;
  }
  return true;
}

Eigen::Index FindTimeColumn(const std::vector<std::string>& names, const std::string& time_column,
                            const std::string& path, std::int64_t header_line) {
  if (time_column.empty()) {
    // t, time or timestamp in any case, in that order of preference.
    auto lower = [](std::string s) {
      for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      return s;
    };
    for (const char* candidate : {"t", "time", "timestamp"}) {
      for (size_t k = 0; k < names.size(); ++k)
        if (lower(names[k]) == candidate) return static_cast<Eigen::Index>(k);
    }
    Fail(path, header_line, 1,
         fmt::format("expected a time column (t, time or timestamp, in any case; CsvReadOptions::time_column names another) in the header, "
                     "found columns: {}{}",
                     JoinNames(names),
                     HeaderLooksLikeData(names) ? " (the first row looks like data: a header row of names is required)" : ""));
  }
  const auto it = std::find(names.begin(), names.end(), time_column);
  if (it == names.end()) {
    Fail(path, header_line, 1,
         fmt::format("expected a time column '{}' in the header, found columns: {}{}", Echo(time_column), JoinNames(names),
                     HeaderLooksLikeData(names) ? " (the first row looks like data: a header row of names is required)"
                                                : ""));
  }
  return it - names.begin();
}

std::int64_t FieldColumn(const char* text, const char* end, Eigen::Index row, Eigen::Index field,
                         const Dialect& dialect) {
  const char* line = text;
  for (Eigen::Index k = 0; k < row; ++k) {
    line = static_cast<const char*>(std::memchr(line, '\n', static_cast<std::size_t>(end - line))) + 1;
  }
  const char* p = line;
  for (Eigen::Index k = 0; k < field; ++k)
    p = static_cast<const char*>(std::memchr(p, dialect.separator, static_cast<std::size_t>(end - p))) + 1;
  while (p < end && dialect.IsFieldBlank(*p)) ++p;
  return CharColumn(line, p);
}

Eigen::Index CountRows(const char* begin, const char* end) {
  if (begin == end) return 0;
  return 1 + static_cast<Eigen::Index>(CountLineEnds(begin, CountEnd(begin, end)));
}

std::size_t ChunkCount(std::size_t bytes, std::size_t min_bytes_per_thread) {
  const auto threads = static_cast<std::size_t>(std::max(ThreadCount(), 1));
  return std::max<std::size_t>(1, std::min(threads, bytes / std::max<std::size_t>(min_bytes_per_thread, 1)));
}

// With several chunks, a first parallel pass counts the line ends in equal byte ranges and notes
// where each range's first line end is; that sizes the matrix and tells each chunk its first row
// and where it starts. Chunk i takes the rows that start in byte range i (the first row goes to
// chunk 0), so the chunks are balanced in bytes and together hold every row once.
//
// A row parsed from its first byte gives the same values and the same error whoever parses it,
// and row r starts right after the r-th line end whenever rows 0..r-1 are well formed. So the
// chunk holding the first bad line reports exactly what a sequential pass would, every chunk
// before it parses cleanly, and the matrix is bit-identical to a sequential parse.
void ParseRows(const char* begin, const char* end, Eigen::Index first_row, const std::vector<std::string>& names,
               const std::string& path, std::size_t chunks, const Dialect& dialect, Eigen::MatrixXd* values) {
  const auto cols = static_cast<Eigen::Index>(names.size());
  const RowParser parser(end, first_row, names, path, dialect);
  const char* const count_end = CountEnd(begin, end);
  if (begin == end) {
    values->resize(0, cols);
    return;
  }
  if (chunks <= 1) {
    const Eigen::Index rows = 1 + static_cast<Eigen::Index>(CountLineEnds(begin, count_end));
    values->resize(rows, cols);
    parser.Parse(values->data(), rows, 0, rows, begin);
    return;
  }
  struct Chunk {
    const char* range_begin = nullptr;
    const char* range_end = nullptr;
    const char* first_line_end = nullptr;  // in the range, or nullptr
    std::size_t line_ends = 0;             // in the range
    Eigen::Index row_begin = 0;
    Eigen::Index row_end = 0;
    const char* row_start = nullptr;  // first byte of row row_begin
    std::exception_ptr failure;
  };
  std::vector<Chunk> parts(chunks);
  const auto bytes = static_cast<std::size_t>(count_end - begin);
  for (std::size_t i = 0; i < chunks; ++i) {
    parts[i].range_begin = begin + bytes * i / chunks;
    parts[i].range_end = begin + bytes * (i + 1) / chunks;
  }
  // Counting cannot throw (no allocation, no parsing).
  parallel_for(0, static_cast<std::int64_t>(chunks), [&parts](std::int64_t i) {
    Chunk& part = parts[static_cast<std::size_t>(i)];
    part.first_line_end = static_cast<const char*>(
        std::memchr(part.range_begin, '\n', static_cast<std::size_t>(part.range_end - part.range_begin)));
    part.line_ends = part.first_line_end ? CountLineEnds(part.first_line_end, part.range_end) : 0;
  });
  // Row k >= 1 starts after the k-th line end, so the rows starting in range i are those after
  // its line ends, shifted by the line ends before it.
  Eigen::Index row = 0;
  for (std::size_t i = 0; i < chunks; ++i) {
    Chunk& part = parts[i];
    part.row_begin = row;
    part.row_start = i == 0 ? begin : (part.first_line_end ? part.first_line_end + 1 : nullptr);
    row += static_cast<Eigen::Index>(part.line_ends) + (i == 0 ? 1 : 0);
    part.row_end = row;
  }
  const Eigen::Index rows = row;
  values->resize(rows, cols);
  double* const out = values->data();
  parallel_for(0, static_cast<std::int64_t>(chunks), [&parser, &parts, out, rows](std::int64_t i) {
    Chunk& part = parts[static_cast<std::size_t>(i)];
    if (part.row_begin == part.row_end) return;
    try {
      parser.Parse(out, rows, part.row_begin, part.row_end, part.row_start);
    } catch (...) {
      part.failure = std::current_exception();
    }
  });
  for (const Chunk& part : parts) {
    if (part.failure) std::rethrow_exception(part.failure);
  }
}

std::string TooFewSamplesMessage(const std::string& time_name, Eigen::Index samples) {
  return fmt::format("need at least 2 samples to define the time step of column '{}', found {}", Echo(time_name), samples);
}

std::string NotIncreasingMessage(const std::string& time_name, double t, double previous, Eigen::Index k) {
  return fmt::format("expected time strictly increasing in column '{}', found {} after the previous time {} (line {})",
                     Echo(time_name), t, previous, k + 1);
}

std::string NonUniformStepMessage(const std::string& time_name, double previous, double t, double median,
                                  double tolerance) {
  return fmt::format(
      "expected a uniform time step in column '{}', found step {} (from {} to {}) but the median step is {} "
      "(tolerance {} relative; CsvReadOptions::time_step_tolerance widens it; a log read whole, not in blocks, may "
      "have jittered and gapped time)",
      Echo(time_name), t - previous, previous, t, median, tolerance);
}

std::string ShortStepMessage(const std::string& time_name, double previous, double t, double median) {
  return fmt::format(
      "expected steps within a factor of {} of the median step {} in column '{}', found step {} (from {} to {}): "
      "a repeated sample, or the wrong time column (CsvReadOptions::time_column names another)",
      kJitterFactor, median, Echo(time_name), t - previous, previous, t);
}

std::string JitterInBlocksMessage(const std::string& time_name, double previous, double t, double median, double tolerance) {
  return fmt::format(
      "expected a uniform time step in column '{}' between gaps, found step {} (from {} to {}) against the median step "
      "{} (tolerance {} relative): a log read in blocks takes gaps (steps over {} medians) but not jitter, which is "
      "resampled when the log is read whole",
      Echo(time_name), t - previous, previous, t, median, tolerance, kJitterFactor);
}

}  // namespace mfdc::csv
