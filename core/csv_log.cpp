#include "core/csv_log.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cassert>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/atomic_file.h"
#include "core/csv_parsing.h"
#include "core/echo.h"
#include "core/error.h"

namespace mfdc {

namespace {

using csv::Fail;
using csv::IsBlank;
using csv::IsSpace;
using csv::kUtf8Bom;

// Parses a CSV log held in [begin, end): the header, every data row (core/csv_parsing.h), then
// the time checks over the whole column.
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
      Fail(path_, 1, 1, "expected a header row of column names, found an empty file");
    }
    csv::FindDialect(begin_, end_, true, path_, &dialect_);
    const char* header = begin_ + dialect_.header_offset;
    const char* header_end =
        static_cast<const char*>(std::memchr(header, '\n', static_cast<std::size_t>(end_ - header)));
    names_ = csv::ParseHeader(header, header_end ? header_end : end_, path_, dialect_, &log.units);
    log.names = names_;
    log.header_line = dialect_.header_line;
    log.separator = dialect_.separator;
    if (!header_end) {
      Fail(path_, dialect_.DataLine(0), 1,
           fmt::format("expected data rows after the header, found none (header-only file; columns: {})",
                       csv::JoinNames(names_)));
    }
    data_begin_ = header_end + 1;

    Eigen::Index time_index = -1;
    if (options_.require_time) time_index = csv::FindTimeColumn(names_, options_.time_column, path_, dialect_.header_line);

    try {
      ParseRows(&log.values);
    } catch (const csv::CommentLineInRows&) {
      TakeOutCommentLines();
      ParseRows(&log.values);
    }

    if (options_.require_time) {
      log.time_index = time_index;
      log.step = CheckTime(log.values.col(time_index), time_index, &log);
    }
    return log;
  }

 private:
  void ParseRows(Eigen::MatrixXd* values) const {
    const auto bytes = static_cast<std::size_t>(end_ - data_begin_);
    csv::ParseRows(data_begin_, end_, 0, names_, path_, csv::ChunkCount(bytes, options_.min_bytes_per_thread), dialect_, values);
  }

  // Comment lines among the data rows (a logger's notes) are taken out of a copy of the rows,
  // which is then parsed instead; messages still give the file's lines (dialect_.comments). The
  // parser meets the first of them (CommentLineInRows), so a log without one is parsed where it
  // lies, at no cost.
  void TakeOutCommentLines() {
    without_comments_.resize(static_cast<std::size_t>(end_ - data_begin_));
    const std::size_t n = csv::RemoveCommentLines(data_begin_, end_, without_comments_.data(), 0, &comments_);
    without_comments_.resize(n);
    data_begin_ = without_comments_.data();
    end_ = data_begin_ + without_comments_.size();
    dialect_.comments = &comments_;
    if (data_begin_ == end_) csv::FailOnlyCommentLines(path_, dialect_, names_);
  }

  // The time column must be strictly increasing with a uniform step h (the paper's sample time).
  // Monotonicity is checked over the whole column first: h is meaningless otherwise.
  double CheckTime(const Eigen::Ref<const Eigen::VectorXd>& t, Eigen::Index time_index, Log* log) const {
    const Eigen::Index m = t.size();
    const std::string& name = names_[static_cast<std::size_t>(time_index)];
    if (m < 2) Fail(path_, dialect_.DataLine(m), 1, csv::TooFewSamplesMessage(name, m));
    for (Eigen::Index k = 1; k < m; ++k) {
      if (!(t[k] > t[k - 1])) {
        Fail(path_, dialect_.DataLine(k), csv::FieldColumn(data_begin_, end_, k, time_index, dialect_),
             csv::NotIncreasingMessage(name, t[k], t[k - 1], k));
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
      if (!csv::StepIsNonUniform(step, median, tolerance)) continue;
      if (!options_.irregular_time) {
        Fail(path_, dialect_.DataLine(k), csv::FieldColumn(data_begin_, end_, k, time_index, dialect_),
             csv::NonUniformStepMessage(name, t[k - 1], t[k], median, tolerance));
      }
      // Irregular time: jitter within a factor of 2 of the median, gaps beyond; a much shorter
      // step is a repeated sample or not a time at all.
      if (step * csv::kJitterFactor < median) {
        Fail(path_, dialect_.DataLine(k), csv::FieldColumn(data_begin_, end_, k, time_index, dialect_),
             csv::ShortStepMessage(name, t[k - 1], t[k], median));
      }
      log->uniform = false;
      if (step > csv::kJitterFactor * median) {
        log->gaps.push_back(k);
      } else {
        log->max_step_deviation = std::max(log->max_step_deviation, std::abs(step - median) / median);
      }
    }
    if (log->uniform) return h;
    // The mean step over the stretches between gaps: unbiased for jitter around a nominal rate
    // (the median of steps that are multiples of a clock tick need not be).
    double span = 0;
    Eigen::Index steps_in_stretches = 0;
    for (Eigen::Index k = 1; k < m; ++k) {
      const double step = t[k] - t[k - 1];
      if (step > csv::kJitterFactor * median) continue;
      span += step;
      ++steps_in_stretches;
    }
    return steps_in_stretches > 0 ? span / static_cast<double>(steps_in_stretches) : median;
  }

  const std::string& path_;
  const CsvReadOptions& options_;
  const char* begin_ = nullptr;
  const char* end_ = nullptr;
  const char* data_begin_ = nullptr;
  csv::Dialect dialect_;
  csv::CommentLines comments_;         // comment lines among the data rows (dialect_.comments)
  std::string without_comments_;       // the data rows without them, parsed instead of the file's bytes
  std::vector<std::string> names_;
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
    return Refuse(error, fmt::format("CsvReadOptions::time_step_tolerance = {}: expected a number in (0, 1)", time_step_tolerance));
  }
  if (min_bytes_per_thread == 0) {
    return Refuse(error, "CsvReadOptions::min_bytes_per_thread = 0: expected a positive number of bytes");
  }
  return true;
}

Eigen::Index FindColumn(const std::string& path, const std::vector<std::string>& names, std::string_view name) {
  const auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end()) {
    throw InputError(fmt::format("{}: no column '{}' (columns: {})", path, Echo(name), csv::JoinNames(names)));
  }
  return it - names.begin();
}

Eigen::Index Log::Column(std::string_view name) const { return FindColumn(path, names, name); }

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
                      path, Echo(name)));
    }
    if (!seen.emplace(name, k).second) {
      throw InputError(fmt::format("{}: duplicate column name '{}' cannot be written", path, Echo(name)));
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
