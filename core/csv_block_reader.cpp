#include "core/csv_block_reader.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cstring>
#include <limits>
#include <optional>

#include "core/csv_parsing.h"
#include "core/error.h"

namespace mfdc {

namespace {

// Counts of the distinct positive steps of a time column, up to a capacity: open addressing on
// the bit patterns (never 0 for a positive double, so 0 marks an empty slot).
class StepCounts {
 public:
  explicit StepCounts(std::size_t max_distinct) : max_distinct_(max_distinct) {
    const std::size_t slots = std::bit_ceil(std::max<std::size_t>(2 * max_distinct, 16));
    keys_.assign(slots, 0);
    counts_.assign(slots, 0);
  }
  bool overflowed() const { return overflowed_; }
  void Add(std::uint64_t bits) {
    if (bits == last_bits_) {  // clean logs repeat a few step values
      ++counts_[last_slot_];
      return;
    }
    const std::size_t mask = keys_.size() - 1;
    std::size_t slot = static_cast<std::size_t>((bits * 0x9E3779B97F4A7C15ull) >> 20) & mask;
    while (keys_[slot] != 0 && keys_[slot] != bits) slot = (slot + 1) & mask;
    if (keys_[slot] == 0) {
      if (distinct_ == max_distinct_ || overflowed_) {
        overflowed_ = true;
        return;
      }
      keys_[slot] = bits;
      ++distinct_;
    }
    ++counts_[slot];
    last_bits_ = bits;
    last_slot_ = slot;
  }
  // The step of 0-based rank `rank` in increasing order (requires !overflowed()).
  double Select(std::int64_t rank) const {
    std::vector<std::pair<std::uint64_t, std::int64_t>> entries;
    entries.reserve(distinct_);
    for (std::size_t s = 0; s < keys_.size(); ++s)
      if (keys_[s] != 0) entries.emplace_back(keys_[s], counts_[s]);
    std::sort(entries.begin(), entries.end());
    for (const auto& [bits, count] : entries) {
      if (rank < count) return std::bit_cast<double>(bits);
      rank -= count;
    }
    return std::numeric_limits<double>::quiet_NaN();  // rank beyond the count: a programmer error
  }

 private:
  std::size_t max_distinct_;
  std::size_t distinct_ = 0;
  bool overflowed_ = false;
  std::vector<std::uint64_t> keys_;
  std::vector<std::int64_t> counts_;
  std::uint64_t last_bits_ = 0;
  std::size_t last_slot_ = 0;
};

// Calls visit(k, previous, t, block_row) for every data row k >= 1 of a log whose time checks
// have passed up to monotonicity, reading it again from the start.
template <class Visit>
void ForEachStep(CsvBlockReader& reader, Visit&& visit) {
  reader.Rewind();
  Eigen::MatrixXd block;
  double previous = 0;
  while (reader.Next(&block)) {
    const auto t = block.col(reader.time_index());
    for (Eigen::Index r = 0; r < t.size(); ++r) {
      const Eigen::Index k = reader.first_row() + r;
      if (k > 0) visit(k, previous, t[r], r);
      previous = t[r];
    }
  }
}

}  // namespace

bool CsvBlockOptions::IsValid(std::string* error) const {
  if (block_bytes == 0) {
    return Refuse(error, "CsvBlockOptions::block_bytes = 0: expected a positive number of bytes");
  }
  if (max_distinct_steps == 0) {
    return Refuse(error, "CsvBlockOptions::max_distinct_steps = 0: expected a positive count");
  }
  return true;
}

CsvBlockReader::CsvBlockReader(const std::string& path, const CsvReadOptions& options, std::size_t block_bytes)
    : path_(path), options_(options), block_bytes_(block_bytes) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(fmt::format("CSV read options for {}: {}", path, error));
  if (block_bytes == 0) throw InputError(fmt::format("CSV block reader for {}: block_bytes = 0: expected a positive number of bytes", path));
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) throw InputError(fmt::format("{}: cannot open the CSV log: {}", path, std::strerror(errno)));
  try {
    struct stat st {};
    if (::fstat(fd_, &st) != 0) {
      throw InputError(fmt::format("{}: cannot read the CSV log: {}", path, std::strerror(errno)));
    }
    if (S_ISDIR(st.st_mode)) throw InputError(fmt::format("{}: is a folder, expected a CSV log file", path));
    if (!S_ISREG(st.st_mode)) {
      throw InputError(fmt::format(
          "{}: not a regular file (a pipe or a device); a log read in blocks is read more than once, so it must be a "
          "file",
          path));
    }
    file_bytes_ = static_cast<std::uint64_t>(st.st_size);
    // Posix_fadvise is a hint (read-ahead); failure is harmless.
    ::posix_fadvise(fd_, 0, 0, POSIX_FADV_SEQUENTIAL);

    std::uint64_t begin = 0;
    if (file_bytes_ >= csv::kUtf8Bom.size()) {
      std::array<char, 3> head{};
      ReadFully(head.data(), head.size(), 0);
      if (std::string_view(head.data(), head.size()) == csv::kUtf8Bom) begin = csv::kUtf8Bom.size();
    }
    // The end of the text without its trailing blanks and blank lines, as ReadCsvLog trims them,
    // found by reading backwards from the end of the file.
    data_end_ = file_bytes_;
    std::vector<char> tail(std::size_t{1} << 16);
    while (data_end_ > begin) {
      const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(tail.size(), data_end_ - begin));
      ReadFully(tail.data(), n, data_end_ - n);
      std::size_t i = n;
      while (i > 0 && csv::IsSpace(tail[i - 1])) --i;
      data_end_ -= n - i;
      if (i > 0) break;
    }
    if (data_end_ == begin) csv::Fail(path_, 1, 1, "expected a header row of column names, found an empty file");

    // The comment lines and the header line, read in growing pieces until the header's line end.
    std::vector<char> header;
    const char* newline = nullptr;
    std::uint64_t at = begin;
    bool found = false;
    while (!newline) {
      if (!found && !header.empty()) found = csv::FindDialect(header.data(), header.data() + header.size(), at == data_end_, path_, &dialect_);
      if (found) {
        const char* line = header.data() + dialect_.header_offset;
        newline = static_cast<const char*>(
            std::memchr(line, '\n', static_cast<std::size_t>(header.data() + header.size() - line)));
      }
      if (newline || at == data_end_) break;
      const std::size_t old = header.size();
      const std::size_t n =
          static_cast<std::size_t>(std::min<std::uint64_t>(std::max<std::size_t>(old, 4096), data_end_ - at));
      header.resize(old + n);
      ReadFully(header.data() + old, n, at);
      at += n;
    }
    const char* header_line = header.data() + dialect_.header_offset;
    const char* header_end = newline ? newline : header.data() + header.size();
    names_ = csv::ParseHeader(header_line, header_end, path_, dialect_, &units_);
    if (!newline) {
      csv::Fail(path_, dialect_.DataLine(0), 1,
                fmt::format("expected data rows after the header, found none (header-only file; columns: {})",
                            csv::JoinNames(names_)));
    }
    data_begin_ = begin + static_cast<std::uint64_t>(newline - header.data()) + 1;
    dialect_.comments = &comments_;
    if (options_.require_time) time_index_ = csv::FindTimeColumn(names_, options_.time_column, path_, dialect_.header_line);
  } catch (...) {
    ::close(fd_);
    throw;
  }
  buffer_.resize(block_bytes_);
  Rewind();
}

CsvBlockReader::~CsvBlockReader() {
  if (fd_ >= 0) ::close(fd_);
}

void CsvBlockReader::ReadFully(char* out, std::size_t bytes, std::uint64_t offset) const {
  while (bytes > 0) {
    const ssize_t got = ::pread(fd_, out, bytes, static_cast<off_t>(offset));
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) throw InputError(fmt::format("{}: cannot read the CSV log: {}", path_, std::strerror(errno)));
    if (got == 0) {
      throw InputError(fmt::format("{}: the file ended at byte {} while it was being read (changed by another program?)",
                                   path_, offset));
    }
    out += got;
    offset += static_cast<std::uint64_t>(got);
    bytes -= static_cast<std::size_t>(got);
  }
}

void CsvBlockReader::Rewind() {
  position_ = data_begin_;
  filled_ = 0;
  consumed_ = 0;
  parsed_ = 0;
  first_row_ = 0;
  rows_read_ = 0;
}

bool CsvBlockReader::Next(Eigen::MatrixXd* values) {
  for (;;) {
    // What is left of the last read after the last block: the start of a row.
    std::memmove(buffer_.data(), buffer_.data() + consumed_, filled_ - consumed_);
    filled_ -= consumed_;
    consumed_ = 0;
    if (filled_ == 0 && position_ == data_end_) {
      if (rows_read_ == 0) csv::FailOnlyCommentLines(path_, dialect_, names_);  // ReadCsvLog's refusal
      return false;
    }
    const std::uint64_t block_start = position_ - filled_;  // the file offset of the buffer's first byte
    std::size_t block_end = 0;
    for (;;) {
      const auto n = static_cast<std::size_t>(std::min<std::uint64_t>(buffer_.size() - filled_, data_end_ - position_));
      ReadFully(buffer_.data() + filled_, n, position_);
      position_ += n;
      filled_ += n;
      if (position_ == data_end_) {
        block_end = filled_;
        break;
      }
      const void* last = ::memrchr(buffer_.data(), '\n', filled_);
      if (last) {
        block_end = static_cast<std::size_t>(static_cast<const char*>(last) - buffer_.data()) + 1;
        break;
      }
      buffer_.resize(2 * buffer_.size());  // a row longer than the buffer
    }
    char* text = buffer_.data();
    consumed_ = block_end;
    parsed_ = block_end;
    const auto parse = [&] {
      csv::ParseRows(text, text + parsed_, rows_read_, names_, path_,
                     csv::ChunkCount(parsed_, options_.min_bytes_per_thread), dialect_, values);
    };
    try {
      parse();
    } catch (const csv::CommentLineInRows&) {
      // Comment lines out, in place; where they were is recorded the first time through only.
      const bool first_time = block_start >= comments_known_;
      parsed_ = csv::RemoveCommentLines(text, text + block_end, text, rows_read_, first_time ? &comments_ : nullptr);
      comments_known_ = std::max(comments_known_, block_start + block_end);
      if (comments_.runs() > kMaxCommentRuns) {
        csv::Fail(path_, dialect_.DataLine(rows_read_), 1,
                  fmt::format("expected at most {} runs of comment lines among the data rows of a log read in blocks, "
                              "found more (a log read whole takes any number)",
                              kMaxCommentRuns));
      }
      if (parsed_ == 0) continue;  // a block of comment lines only
      parse();
    }
    first_row_ = rows_read_;
    rows_read_ += values->rows();
    return true;
  }
}

std::int64_t CsvBlockReader::FieldColumn(Eigen::Index row, Eigen::Index field) const {
  return csv::FieldColumn(buffer_.data(), buffer_.data() + parsed_, row, field, dialect_);
}

CsvLogScan ScanCsvLog(CsvBlockReader& reader,
                      const std::function<void(const Eigen::MatrixXd& block, Eigen::Index first_row)>& on_block,
                      const CsvBlockOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(fmt::format("CSV block options for {}: {}", reader.path(), error));
  CsvLogScan scan;
  scan.names = reader.names();
  scan.time_index = reader.time_index();
  scan.passes = 1;
  const std::string& path = reader.path();
  const bool timed = reader.options().require_time;
  const Eigen::Index ti = reader.time_index();

  struct Failure {
    std::int64_t line, column;
    std::string what;
  };
  std::optional<Failure> not_increasing;  // reported only once every row has parsed
  StepCounts counts(options.max_distinct_steps);
  double first = 0, previous = 0;
  double smallest = std::numeric_limits<double>::infinity(), largest = -smallest;
  const std::string time_name = timed ? scan.names[static_cast<std::size_t>(ti)] : std::string();

  reader.Rewind();
  Eigen::MatrixXd block;
  while (reader.Next(&block)) {
    ++scan.blocks;
    if (on_block) on_block(block, reader.first_row());
    if (!timed) continue;
    const auto t = block.col(ti);
    for (Eigen::Index r = 0; r < t.size(); ++r) {
      const Eigen::Index k = reader.first_row() + r;
      if (k == 0) {
        first = t[r];
      } else if (t[r] > previous) {
        const double step = t[r] - previous;
        counts.Add(std::bit_cast<std::uint64_t>(step));
        smallest = std::min(smallest, step);
        largest = std::max(largest, step);
      } else if (!not_increasing) {
        not_increasing = Failure{reader.dialect().DataLine(k), reader.FieldColumn(r, ti), csv::NotIncreasingMessage(time_name, t[r], previous, k)};
      }
      previous = t[r];
    }
  }
  const Eigen::Index m = reader.rows_read();
  scan.rows = m;
  if (!timed) return scan;
  if (m < 2) csv::Fail(path, reader.dialect().DataLine(m), 1, csv::TooFewSamplesMessage(time_name, m));
  if (not_increasing) csv::Fail(path, not_increasing->line, not_increasing->column, not_increasing->what);

  const std::int64_t rank = (m - 1) / 2;
  double median;
  if (!counts.overflowed()) {
    median = counts.Select(rank);
  } else {
    // Radix selection on the bit patterns, 16 bits a pass.
    std::uint64_t prefix = 0;
    std::int64_t remaining = rank;
    std::vector<std::int64_t> histogram(std::size_t{1} << 16);
    for (int level = 0; level < 4; ++level) {
      const int shift = 48 - 16 * level;
      std::fill(histogram.begin(), histogram.end(), 0);
      ForEachStep(reader, [&](Eigen::Index, double before, double t, Eigen::Index) {
        const auto bits = std::bit_cast<std::uint64_t>(t - before);
        if (level == 0 || (bits >> (shift + 16)) == prefix) ++histogram[(bits >> shift) & 0xFFFF];
      });
      ++scan.passes;
      std::size_t bucket = 0;
      while (remaining >= histogram[bucket]) remaining -= histogram[bucket++];
      prefix = (prefix << 16) | bucket;
    }
    median = std::bit_cast<double>(prefix);
  }
  const double tolerance = reader.options().time_step_tolerance;
  const bool irregular = reader.options().irregular_time;
  scan.step = (previous - first) / static_cast<double>(m - 1);
  if (csv::StepIsNonUniform(smallest, median, tolerance) || csv::StepIsNonUniform(largest, median, tolerance)) {
    // Some step is off: find the first that is not a gap, for its position; with irregular time,
    // the gaps, and h as ReadCsvLog finds it, the mean of the other steps summed in order. A short
    // step anywhere is ReadCsvLog's refusal and comes first; jitter is refused only without one.
    std::optional<Failure> off, jitter;
    double span = 0;
    Eigen::Index steps_in_stretches = 0;
    ForEachStep(reader, [&](Eigen::Index k, double before, double t, Eigen::Index r) {
      const double step = t - before;
      if (irregular && step > csv::kJitterFactor * median) {
        scan.gaps.push_back(k);
        return;
      }
      span += step;
      ++steps_in_stretches;
      if (off || !csv::StepIsNonUniform(step, median, tolerance)) return;
      const auto here = [&](std::string what) { return Failure{reader.dialect().DataLine(k), reader.FieldColumn(r, ti), std::move(what)}; };
      if (!irregular) {
        off = here(csv::NonUniformStepMessage(time_name, before, t, median, tolerance));
      } else if (step * csv::kJitterFactor < median) {
        off = here(csv::ShortStepMessage(time_name, before, t, median));
      } else if (!jitter) {
        jitter = here(csv::JitterInBlocksMessage(time_name, before, t, median, tolerance));
      }
    });
    ++scan.passes;
    if (!off) off = jitter;
    if (off) csv::Fail(path, off->line, off->column, off->what);
    if (!scan.gaps.empty() && steps_in_stretches > 0) scan.step = span / static_cast<double>(steps_in_stretches);
  }
  return scan;
}

}  // namespace mfdc
