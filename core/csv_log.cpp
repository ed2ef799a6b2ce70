#include "core/csv_log.h"

#include <fast_float/fast_float.h>
#include <fcntl.h>
#include <fmt/format.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#if defined(__AVX2__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <bit>
#include <cassert>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <exception>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/parallel_for.h"

namespace mfdc {

namespace {

constexpr std::string_view kUtf8Bom = "\xEF\xBB\xBF";

inline bool IsBlank(char c) { return c == ' ' || c == '\t'; }
inline bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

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

// 1-based column in characters (UTF-8 code points), as an editor shows it: continuation bytes
// 10xxxxxx do not start a character.
std::int64_t CharColumn(const char* line_start, const char* pos) {
  std::int64_t column = 1;
  for (const char* q = line_start; q < pos; ++q) {
    if ((static_cast<unsigned char>(*q) & 0xC0) != 0x80) ++column;
  }
  return column;
}

// A token as it is shown in a message: control bytes escaped, long tokens cut.
std::string Shown(std::string_view token) {
  constexpr std::size_t kMaxShown = 40;
  std::string out;
  const bool cut = token.size() > kMaxShown;
  if (cut) {
    std::size_t n = kMaxShown;
    while (n > 0 && (static_cast<unsigned char>(token[n]) & 0xC0) == 0x80) --n;  // whole characters
    token = token.substr(0, n);
  }
  for (char c : token) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7F) {
      out += fmt::format("\\x{:02x}", static_cast<unsigned>(static_cast<unsigned char>(c)));
    } else {
      out += c;
    }
  }
  if (cut) out += "...";
  return out;
}

std::string FieldCount(std::size_t n) { return fmt::format("{} field{}", n, n == 1 ? "" : "s"); }

std::string JoinNames(const std::vector<std::string>& names) { return fmt::format("{}", fmt::join(names, ", ")); }

// Parses a CSV log held in [begin, end). Data rows are parsed in one pass by a loop that only
// checks that every field is a finite number followed by the expected separator; anything else
// hands the row to Diagnose(), which re-reads it carefully to say what is wrong and where.
class CsvParser {
 public:
  CsvParser(std::string_view text, const std::string& path, const CsvReadOptions& options)
      : path_(path), options_(options) {
    if (text.substr(0, kUtf8Bom.size()) == kUtf8Bom) text.remove_prefix(kUtf8Bom.size());
    begin_ = text.data();
    end_ = text.data() + text.size();
    // Blank trailing lines (and trailing blanks) are not rows; dropping them here lets the row
    // count be the number of line ends, and the hot loop never meets them.
    while (end_ > begin_ && IsSpace(end_[-1])) --end_;
  }

  Log Parse() {
    Log log;
    log.path = path_;
    if (begin_ == end_) {
      Fail(1, 1, "expected a header row of column names, found an empty file");
    }
    const char* header_end =
        static_cast<const char*>(std::memchr(begin_, '\n', static_cast<std::size_t>(end_ - begin_)));
    ParseHeader(header_end ? header_end : end_);
    log.names = names_;
    if (!header_end) {
      Fail(2, 1,
           fmt::format("expected data rows after the header, found none (header-only file; columns: {})",
                       JoinNames(names_)));
    }
    data_begin_ = header_end + 1;

    Eigen::Index time_index = -1;
    if (options_.require_time) {
      const auto it = std::find(names_.begin(), names_.end(), options_.time_column);
      if (it == names_.end()) {
        Fail(1, 1,
             fmt::format(
                 "expected a time column '{}' in the header, found columns: {}{}", options_.time_column,
                 JoinNames(names_),
                 HeaderLooksLikeData() ? " (the first row looks like data: a header row of names is required)" : ""));
      }
      time_index = it - names_.begin();
    }

    cols_ = static_cast<Eigen::Index>(names_.size());
    const std::size_t chunks = ChunkCount(static_cast<std::size_t>(end_ - data_begin_));
    if (chunks <= 1) {
      rows_ = 1 + static_cast<Eigen::Index>(CountLineEnds(data_begin_, end_));
      log.values.resize(rows_, cols_);
      ParseRows(log.values.data(), 0, rows_, data_begin_);
    } else {
      ParseRowsInParallel(log.values, chunks);
    }

    if (options_.require_time) {
      log.time_index = time_index;
      log.step = CheckTime(log.values.col(time_index), time_index);
    }
    return log;
  }

 private:
  [[noreturn]] void Fail(std::int64_t line, std::int64_t column, const std::string& what) const {
    throw InputError(fmt::format("{}:{}:{}: {}", path_, line, column, what));
  }

  // Sizes the matrix before the single parsing pass. Lines are short (~80 bytes), so one memchr
  // call per line costs more in calls than in scanning; with AVX2, 32 bytes are compared at once.
  static std::size_t CountLineEnds(const char* p, const char* end) {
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

  void ParseHeader(const char* line_end) {
    const char* content_end = line_end;
    if (content_end > begin_ && content_end[-1] == '\r') --content_end;
    std::unordered_map<std::string_view, std::size_t> seen;
    const char* field = begin_;
    for (std::size_t k = 1;; ++k) {
      const char* comma = std::find(field, content_end, ',');
      const char* a = field;
      const char* b = comma;
      while (a < b && IsBlank(*a)) ++a;
      while (b > a && IsBlank(b[-1])) --b;
      const std::string_view name(a, static_cast<std::size_t>(b - a));
      if (name.empty()) {
        Fail(1, CharColumn(begin_, a),
             fmt::format("expected a column name in header field {}, found an empty name", k));
      }
      const auto [it, inserted] = seen.emplace(name, k);
      if (!inserted) {
        Fail(1, CharColumn(begin_, a),
             fmt::format("duplicate column name '{}' in header field {} (already field {}): expected unique names",
                         Shown(name), k, it->second));
      }
      names_.emplace_back(name);
      if (comma == content_end) break;
      field = comma + 1;
    }
  }

  bool HeaderLooksLikeData() const {
    for (const std::string& name : names_) {
      double v;
      const char* e = name.data() + name.size();
      if (ParseNumber(name.data(), e, v) != e) return false;
    }
    return true;
  }

  // How many chunks the data rows are parsed in: one per thread, each at least
  // min_bytes_per_thread long.
  std::size_t ChunkCount(std::size_t data_bytes) const {
    const auto threads = static_cast<std::size_t>(std::max(ThreadCount(), 1));
    return std::min(threads, data_bytes / options_.min_bytes_per_thread);
  }

  // Parses the data rows in `chunks` contiguous chunks at once. A first parallel pass counts the
  // line ends in equal byte ranges and notes where each range's first line end is; that sizes the
  // matrix and tells each chunk its first row and where it starts. Chunk i takes the rows that
  // start in byte range i (the first row of the file goes to chunk 0), so the chunks are balanced
  // in bytes and together hold every row once.
  //
  // A row parsed from its first byte gives the same values and the same error whoever parses it,
  // and row r starts right after the r-th line end whenever rows 0..r-1 are well formed. So the
  // chunk holding the first bad line reports exactly what a sequential pass would, every chunk
  // before it parses cleanly, and the matrix is bit-identical to a sequential parse.
  void ParseRowsInParallel(Eigen::MatrixXd& values, std::size_t chunks) {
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
    const auto data_bytes = static_cast<std::size_t>(end_ - data_begin_);
    for (std::size_t i = 0; i < chunks; ++i) {
      parts[i].range_begin = data_begin_ + data_bytes * i / chunks;
      parts[i].range_end = data_begin_ + data_bytes * (i + 1) / chunks;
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
      part.row_start = i == 0 ? data_begin_ : (part.first_line_end ? part.first_line_end + 1 : nullptr);
      row += static_cast<Eigen::Index>(part.line_ends) + (i == 0 ? 1 : 0);
      part.row_end = row;
    }
    rows_ = row;
    values.resize(rows_, cols_);

    double* const out = values.data();
    parallel_for(0, static_cast<std::int64_t>(chunks), [this, &parts, out](std::int64_t i) {
      Chunk& part = parts[static_cast<std::size_t>(i)];
      if (part.row_begin == part.row_end) return;
      try {
        ParseRows(out, part.row_begin, part.row_end, part.row_start);
      } catch (...) {
        part.failure = std::current_exception();
      }
    });
    for (const Chunk& part : parts) {
      if (part.failure) std::rethrow_exception(part.failure);
    }
  }

  // Parses data rows [row_begin, row_end), the first starting at p. Row r goes to
  // values[c * rows + r]: column-major, so each signal ends up contiguous.
  void ParseRows(double* values, Eigen::Index row_begin, Eigen::Index row_end, const char* p) const {
    const char* const end = end_;
    const Eigen::Index m = rows_;
    const Eigen::Index n = cols_;
    for (Eigen::Index r = row_begin; r < row_end; ++r) {
      const char* const line = p;
      double* out = values + r;
      for (Eigen::Index c = 0; c < n; ++c, out += m) {
        while (p < end && IsBlank(*p)) ++p;
        double v;
        const char* q = ParseNumber(p, end, v);
        if (!q || !std::isfinite(v)) [[unlikely]]
          Diagnose(r, line);
        p = q;
        while (p < end && IsBlank(*p)) ++p;
        if (c + 1 < n) {
          if (p < end && *p == ',') [[likely]] {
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

  // Row r (0-based data row) starting at `line` failed the fast checks: find the first problem in
  // it, in the order a reader would: blank line, wrong field count, then field by field.
  [[noreturn, gnu::noinline, gnu::cold]] void Diagnose(Eigen::Index r, const char* line) const {
    const std::int64_t line_no = static_cast<std::int64_t>(r) + 2;
    const char* line_end = static_cast<const char*>(std::memchr(line, '\n', static_cast<std::size_t>(end_ - line)));
    if (!line_end) line_end = end_;
    const char* content_end = line_end;
    if (content_end > line && content_end[-1] == '\r') --content_end;
    const std::size_t n = names_.size();

    if (std::all_of(line, content_end, IsBlank)) {
      Fail(line_no, 1,
           fmt::format("expected {} as in the header, found a blank line (blank lines are allowed only at "
                       "the end of the file)",
                       FieldCount(n)));
    }
    const std::size_t fields = 1 + static_cast<std::size_t>(std::count(line, content_end, ','));
    if (fields > n) {
      const char* extra = line;
      for (std::size_t k = 0; k < n; ++k) extra = std::find(extra, content_end, ',') + 1;
      while (extra < content_end && IsBlank(*extra)) ++extra;
      Fail(line_no, CharColumn(line, extra),
           fmt::format("expected {} as in the header, found {} (too many fields)", FieldCount(n), fields));
    }
    if (fields < n) {
      Fail(line_no, CharColumn(line, content_end),
           fmt::format("expected {} as in the header, found {} (too few fields)", FieldCount(n), fields));
    }
    const char* field = line;
    for (std::size_t c = 0; c < n; ++c) {
      const char* comma = std::find(field, content_end, ',');
      const char* a = field;
      const char* b = comma;
      while (a < b && IsBlank(*a)) ++a;
      while (b > a && IsBlank(b[-1])) --b;
      const std::string_view token(a, static_cast<std::size_t>(b - a));
      if (token.empty()) {
        Fail(line_no, CharColumn(line, a),
             fmt::format("expected a number in column '{}', found an empty field", names_[c]));
      }
      double v;
      const char* q = ParseNumber(a, b, v);
      if (q != b) {
        Fail(line_no, CharColumn(line, a),
             fmt::format("expected a number in column '{}', found '{}'", names_[c], Shown(token)));
      }
      if (!std::isfinite(v)) {
        const char* digits = a + (*a == '-' || *a == '+');
        const bool overflow = digits < b && ((*digits >= '0' && *digits <= '9') || *digits == '.');
        Fail(line_no, CharColumn(line, a),
             fmt::format("expected a finite number in column '{}', found '{}': non-finite value not allowed{}",
                         names_[c], Shown(token), overflow ? " (magnitude beyond the double range)" : ""));
      }
      field = comma + 1;
    }
    // The fast loop and this one accept the same rows; reaching here is a bug in one of them.
    assert(false && "row refused by the fast parser but accepted by Diagnose");
    Fail(line_no, 1, "unreadable row");
  }

  // Character column where field `field` of data row r starts (after blanks), for messages about
  // values that parsed but are wrong in context.
  std::int64_t FieldColumn(Eigen::Index r, Eigen::Index field) const {
    const char* line = data_begin_;
    for (Eigen::Index k = 0; k < r; ++k) {
      line = static_cast<const char*>(std::memchr(line, '\n', static_cast<std::size_t>(end_ - line))) + 1;
    }
    const char* p = line;
    for (Eigen::Index k = 0; k < field; ++k)
      p = static_cast<const char*>(std::memchr(p, ',', static_cast<std::size_t>(end_ - p))) + 1;
    while (p < end_ && IsBlank(*p)) ++p;
    return CharColumn(line, p);
  }

  // The time column must be strictly increasing with a uniform step h (the paper's sample time).
  // Monotonicity is checked over the whole column first: h is meaningless otherwise.
  double CheckTime(const Eigen::Ref<const Eigen::VectorXd>& t, Eigen::Index time_index) const {
    const Eigen::Index m = t.size();
    const std::string& name = names_[static_cast<std::size_t>(time_index)];
    if (m < 2) {
      Fail(m + 2, 1, fmt::format("need at least 2 samples to define the time step of column '{}', found {}", name, m));
    }
    for (Eigen::Index k = 1; k < m; ++k) {
      if (!(t[k] > t[k - 1])) {
        Fail(k + 2, FieldColumn(k, time_index),
             fmt::format("expected time strictly increasing in column '{}', found {} after the previous time {} "
                         "(line {})",
                         name, t[k], t[k - 1], k + 1));
      }
    }
    // Steps are judged against the median step, so the message points at the gap itself (a
    // dropped sample shifts the mean step of the whole log, not the median); h itself is the mean
    // step, the best estimate once every step is known to agree.
    std::vector<double> steps(static_cast<std::size_t>(m - 1));
    for (Eigen::Index k = 1; k < m; ++k) steps[static_cast<std::size_t>(k - 1)] = t[k] - t[k - 1];
    std::nth_element(steps.begin(), steps.begin() + static_cast<std::ptrdiff_t>(steps.size() / 2), steps.end());
    const double median = steps[steps.size() / 2];
    const double h = (t[m - 1] - t[0]) / static_cast<double>(m - 1);
    const double tolerance = options_.time_step_tolerance;
    for (Eigen::Index k = 1; k < m; ++k) {
      const double step = t[k] - t[k - 1];
      if (std::abs(step - median) > tolerance * median) {
        Fail(k + 2, FieldColumn(k, time_index),
             fmt::format("expected a uniform time step in column '{}', found step {} (from {} to {}) but the median step is {} "
                         "(tolerance {} relative)",
                         name, step, t[k - 1], t[k], median, tolerance));
      }
    }
    return h;
  }

  const std::string& path_;
  const CsvReadOptions& options_;
  const char* begin_ = nullptr;
  const char* end_ = nullptr;
  const char* data_begin_ = nullptr;
  std::vector<std::string> names_;
  Eigen::Index rows_ = 0;
  Eigen::Index cols_ = 0;
};

// An open file descriptor, closed on every path.
class FileDescriptor {
 public:
  explicit FileDescriptor(int fd) : fd_(fd) {}
  ~FileDescriptor() {
    if (fd_ >= 0) ::close(fd_);
  }
  FileDescriptor(const FileDescriptor&) = delete;
  FileDescriptor& operator=(const FileDescriptor&) = delete;
  int get() const { return fd_; }

 private:
  int fd_;
};

// The bytes of a CSV log, contiguous as the parser wants them. A regular file is mapped rather
// than copied, so a large log costs page cache and no private buffer of its size; pipes and
// other special files, and regular files the kernel refuses to map, are read into a buffer. As
// with any mapped input, a file truncated by another process while it is parsed ends the process
// with SIGBUS instead of an error.
class LogFileBytes {
 public:
  explicit LogFileBytes(const std::string& path) {
    const FileDescriptor fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
    if (fd.get() < 0) throw InputError(fmt::format("{}: cannot open the CSV log: {}", path, std::strerror(errno)));
    struct stat st {};
    if (::fstat(fd.get(), &st) != 0) {
      throw InputError(fmt::format("{}: cannot read the CSV log: {}", path, std::strerror(errno)));
    }
    if (S_ISDIR(st.st_mode)) throw InputError(fmt::format("{}: is a folder, expected a CSV log file", path));
    if (!S_ISREG(st.st_mode)) {
      ReadIntoBuffer(fd.get(), path, 0);
      return;
    }
    const auto size = static_cast<std::size_t>(st.st_size);
    // mmap refuses a zero length; files in /proc and the like also report 0 but have content.
    // MAP_POPULATE: one bulk fault instead of one per page (page faults are costly in a VM).
    void* const mapped =
        size == 0 ? MAP_FAILED : ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd.get(), 0);
    if (mapped == MAP_FAILED) {
      ReadIntoBuffer(fd.get(), path, size);
      return;
    }
    mapped_ = mapped;
    mapped_size_ = size;
    // Only a hint (read-ahead, early reclaim of pages behind the parser): failure is harmless.
    ::madvise(mapped, size, MADV_SEQUENTIAL);
    text_ = std::string_view(static_cast<const char*>(mapped), size);
  }
  ~LogFileBytes() {
    if (mapped_) ::munmap(mapped_, mapped_size_);
  }
  LogFileBytes(const LogFileBytes&) = delete;
  LogFileBytes& operator=(const LogFileBytes&) = delete;

  std::string_view text() const { return text_; }

 private:
  // Reads from fd until the end of the file; `expected_size` (0 when unknown) sizes the buffer so
  // that a regular file is read without regrowing it.
  void ReadIntoBuffer(int fd, const std::string& path, std::size_t expected_size) {
    buffer_.resize(expected_size > 0 ? expected_size + 1 : std::size_t{1} << 16);
    std::size_t done = 0;
    for (;;) {
      if (done == buffer_.size()) buffer_.resize(2 * buffer_.size());
      const ssize_t got = ::read(fd, buffer_.data() + done, buffer_.size() - done);
      if (got < 0 && errno == EINTR) continue;
      if (got < 0) throw InputError(fmt::format("{}: cannot read the CSV log: {}", path, std::strerror(errno)));
      if (got == 0) break;
      done += static_cast<std::size_t>(got);
    }
    buffer_.resize(done);
    text_ = buffer_;
  }

  void* mapped_ = nullptr;
  std::size_t mapped_size_ = 0;
  std::string buffer_;
  std::string_view text_;
};

}  // namespace

bool CsvReadOptions::IsValid(std::string* error) const {
  if (!std::isfinite(time_step_tolerance) || !(time_step_tolerance > 0) || !(time_step_tolerance < 1)) {
    if (error) *error = fmt::format("time_step_tolerance = {}: expected a number in (0, 1)", time_step_tolerance);
    return false;
  }
  if (min_bytes_per_thread == 0) {
    if (error) *error = "min_bytes_per_thread = 0: expected a positive number of bytes";
    return false;
  }
  if (require_time && time_column.empty()) {
    if (error) *error = "time_column = '': expected the name of the time column (require_time = true)";
    return false;
  }
  return true;
}

Eigen::Index Log::Column(std::string_view name) const {
  const auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end()) {
    throw InputError(fmt::format("{}: no column '{}' (columns: {})", path, name, JoinNames(names)));
  }
  return it - names.begin();
}

bool Log::HasColumn(std::string_view name) const { return std::find(names.begin(), names.end(), name) != names.end(); }

Eigen::Ref<const Eigen::VectorXd> Log::Time() const {
  if (time_index < 0) {
    throw InputError(fmt::format("{}: no time column (the log was read with require_time = false)", path));
  }
  return values.col(time_index);
}

Eigen::MatrixXd Log::Select(const std::vector<std::string>& selected) const {
  Eigen::MatrixXd out(values.rows(), static_cast<Eigen::Index>(selected.size()));
  for (std::size_t k = 0; k < selected.size(); ++k) {
    out.col(static_cast<Eigen::Index>(k)) = values.col(Column(selected[k]));
  }
  return out;
}

Log ParseCsvLog(std::string_view text, const std::string& path, const CsvReadOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(fmt::format("CSV read options for {}: {}", path, error));
  return CsvParser(text, path, options).Parse();
}

Log ReadCsvLog(const std::string& path, const CsvReadOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(fmt::format("CSV read options for {}: {}", path, error));
  const LogFileBytes file(path);
  return CsvParser(file.text(), path, options).Parse();
}

void WriteCsvLog(const std::string& path, const std::vector<std::string>& names,
                 const Eigen::Ref<const Eigen::MatrixXd>& values) {
  if (static_cast<Eigen::Index>(names.size()) != values.cols()) {
    throw InputError(fmt::format("{}: {} column names for {} columns of values", path, names.size(), values.cols()));
  }
  // Refuse what the reader would refuse, so that every file written here can be read back.
  std::unordered_map<std::string_view, std::size_t> seen;
  for (std::size_t k = 0; k < names.size(); ++k) {
    const std::string& name = names[k];
    const bool bad = name.empty() || IsBlank(name.front()) || IsBlank(name.back()) ||
                     name.find_first_of(",\r\n") != std::string::npos ||
                     (k == 0 && std::string_view(name).substr(0, kUtf8Bom.size()) == kUtf8Bom);
    if (bad) {
      throw InputError(
          fmt::format("{}: column name '{}' cannot be written: expected a non-empty name without commas, "
                      "line breaks or surrounding blanks",
                      path, Shown(name)));
    }
    if (!seen.emplace(name, k).second) {
      throw InputError(fmt::format("{}: duplicate column name '{}' cannot be written", path, Shown(name)));
    }
  }
  for (Eigen::Index c = 0; c < values.cols(); ++c) {
    for (Eigen::Index r = 0; r < values.rows(); ++r) {
      if (!std::isfinite(values(r, c))) {
        throw InputError(fmt::format("{}: non-finite value {} in column '{}' (row {}) cannot be written", path,
                                     values(r, c), names[static_cast<std::size_t>(c)], r + 1));
      }
    }
  }

  std::string text;
  // 17 significant digits, sign, point and exponent: at most 24 characters plus the separator.
  text.reserve(static_cast<std::size_t>(values.rows() * values.cols()) * 25 + 64 * names.size() + 1);
  for (std::size_t k = 0; k < names.size(); ++k) {
    if (k > 0) text += ',';
    text += names[k];
  }
  text += '\n';
  char buffer[64];
  for (Eigen::Index r = 0; r < values.rows(); ++r) {
    for (Eigen::Index c = 0; c < values.cols(); ++c) {
      if (c > 0) text += ',';
      // 17 significant digits identify every double uniquely (as %.17g does).
      const std::to_chars_result res =
          std::to_chars(buffer, buffer + sizeof buffer, values(r, c), std::chars_format::general, 17);
      assert(res.ec == std::errc());
      text.append(buffer, res.ptr);
    }
    text += '\n';
  }
  WriteFileAtomically(path, text);
}

}  // namespace mfdc
