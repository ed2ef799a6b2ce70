#ifdef MFDC_HAVE_MPI

#include "cli/batch_distributed.h"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <exception>
#include <filesystem>
#include <stdexcept>
#include <string_view>

#include "cli/option_names.h"
#include "core/error.h"
#include "distributed/mpi_context.h"
#include "distributed/work_split.h"

namespace mfdc::cli {

namespace {

// A flat message of length-prefixed fields ("<bytes>:<field>"), so paths and error messages travel
// byte for byte whatever they hold (commas, line breaks, any encoding).
class BatchMessageWriter {
 public:
  void Add(std::string_view field) {
    text_ += std::to_string(field.size());
    text_ += ':';
    text_ += field;
  }
  void Add(std::int64_t v) { Add(std::to_string(v)); }
  // Shortest representation that reads back to the same double; "nan" for NaN.
  void Add(double v) { Add(std::isnan(v) ? std::string("nan") : fmt::format("{}", v)); }
  const std::string& text() const { return text_; }

 private:
  std::string text_;
};

class BatchMessageReader {
 public:
  explicit BatchMessageReader(const std::string& text) : text_(text) {}

  bool AtEnd() const { return pos_ == text_.size(); }
  std::string_view Field() {
    const std::size_t colon = text_.find(':', pos_);
    std::size_t length = 0;
    const auto r = std::from_chars(text_.data() + pos_, text_.data() + (colon == std::string::npos ? pos_ : colon), length);
    if (colon == std::string::npos || r.ec != std::errc() || r.ptr != text_.data() + colon ||
        length > text_.size() - colon - 1) {
      throw Error(fmt::format("malformed batch message at byte {}", pos_));
    }
    pos_ = colon + 1 + length;
    return std::string_view(text_).substr(colon + 1, length);
  }
  std::int64_t Integer() {
    const std::string_view f = Field();
    std::int64_t v = 0;
    const auto r = std::from_chars(f.data(), f.data() + f.size(), v);
    if (r.ec != std::errc() || r.ptr != f.data() + f.size()) throw Error("malformed integer in a batch message");
    return v;
  }
  double Real() {
    const std::string_view f = Field();
    if (f == "nan") return BatchLogResult::kNone;
    double v = 0;
    const auto r = std::from_chars(f.data(), f.data() + f.size(), v);
    if (r.ec != std::errc() || r.ptr != f.data() + f.size()) throw Error("malformed number in a batch message");
    return v;
  }

 private:
  const std::string& text_;
  std::size_t pos_ = 0;
};

// A failed result for a log whose rank could not run its share.
void MarkRankFailure(const std::string& what, BatchLogResult* r) {
  r->status = BatchStatus::kFailed;
  r->message = what.find(r->log) == std::string::npos ? fmt::format("{}: {}", r->log, what) : what;
  r->active_terms = -1;
  r->residual = r->validation_error = BatchLogResult::kNone;
  r->seconds = 0;
}

}  // namespace

std::optional<BatchWork> ShareBatchWork(const std::function<std::vector<std::string>()>& list) {
  BatchMessageWriter message;
  std::exception_ptr error;
  if (MpiContext::Rank() == 0) {
    try {
      const std::vector<std::string> logs = list();
      message.Add(std::string_view("logs"));
      message.Add(static_cast<std::int64_t>(logs.size()));
      for (const auto& log : logs) {
        std::error_code ec;
        const std::uintmax_t bytes = std::filesystem::file_size(log, ec);
        message.Add(log);
        message.Add(static_cast<std::int64_t>(ec ? 0 : bytes));
      }
    } catch (...) {
      error = std::current_exception();
      message = BatchMessageWriter();
      message.Add(std::string_view("error"));
    }
  }
  const std::string shared = MpiContext::Broadcast(message.text());
  if (error) std::rethrow_exception(error);
  BatchMessageReader reader(shared);
  if (reader.Field() != "logs") return std::nullopt;
  BatchWork work;
  const std::int64_t n = reader.Integer();
  for (std::int64_t i = 0; i < n; ++i) {
    work.logs.emplace_back(reader.Field());
    work.bytes.push_back(static_cast<std::uint64_t>(reader.Integer()));
  }
  return work;
}

namespace {

// This rank's share of the logs through RunBatch (progress shown on rank 0 only). An error of
// the whole share (checked on rank 0 before the split, so not a user's) fails each of its logs.
std::vector<BatchLogResult> RunMyLogs(const std::vector<std::string>& my_logs, const BatchOptions& options,
                                      const BatchProgress& progress, std::size_t total) {
  const int rank = MpiContext::Rank();
  try {
    return RunBatch(my_logs, options, [&](const BatchLogResult& r, std::size_t done, std::size_t) {
      if (rank == 0 && progress) progress(r, done, total);
    });
  } catch (const std::exception& e) {
    std::vector<BatchLogResult> failed(my_logs.size(), BatchLogResult{});
    for (std::size_t k = 0; k < my_logs.size(); ++k) {
      failed[k].log = my_logs[k];
      failed[k].model = BatchModelPath(options.out_dir, my_logs[k]);
      MarkRankFailure(InCommandLineTerms(e.what()), &failed[k]);
    }
    return failed;
  }
}

// This rank's results as one message for rank 0: per log its index, status, message, active
// terms, residual, validation error and seconds.
std::string ResultsMessage(const std::vector<std::size_t>& mine, const std::vector<BatchLogResult>& my_results) {
  BatchMessageWriter message;
  for (std::size_t k = 0; k < my_results.size(); ++k) {
    const BatchLogResult& r = my_results[k];
    message.Add(static_cast<std::int64_t>(mine[k]));
    message.Add(std::string_view(NameOf(r.status)));
    message.Add(r.message);
    message.Add(static_cast<std::int64_t>(r.active_terms));
    message.Add(r.residual);
    message.Add(r.validation_error);
    message.Add(r.seconds);
  }
  return message.text();
}

// Rank `from`'s message into the results; the logs it brought are appended to *arrived. Any log
// of that rank left without a result (a malformed or short message) becomes a failed row, never a
// missing one.
void ReadRankResults(std::size_t from, const std::string& text, const WorkSplit& split, std::vector<BatchLogResult>* results,
                     std::vector<bool>* have, std::vector<std::size_t>* arrived) {
  const std::size_t total = results->size();
  try {
    BatchMessageReader reader(text);
    while (!reader.AtEnd()) {
      const std::int64_t i = reader.Integer();
      if (i < 0 || static_cast<std::size_t>(i) >= total || split.owner[static_cast<std::size_t>(i)] != static_cast<int>(from) ||
          (*have)[static_cast<std::size_t>(i)]) {
        throw Error(fmt::format("rank {} sent a result for log #{}: not one of its logs, or sent twice", from, i));
      }
      BatchLogResult& r = (*results)[static_cast<std::size_t>(i)];
      r.status = FindEnum<BatchStatus>(reader.Field()).value_or(BatchStatus::kFailed);
      r.message = std::string(reader.Field());
      r.active_terms = static_cast<int>(reader.Integer());
      r.residual = reader.Real();
      r.validation_error = reader.Real();
      r.seconds = reader.Real();
      (*have)[static_cast<std::size_t>(i)] = true;
      arrived->push_back(static_cast<std::size_t>(i));
    }
  } catch (const std::exception& e) {
    for (const std::size_t i : split.items[from]) {
      if (!(*have)[i]) MarkRankFailure(fmt::format("no result from rank {}: {}", from, InCommandLineTerms(e.what())), &(*results)[i]);
    }
  }
  for (const std::size_t i : split.items[from]) {
    if ((*have)[i]) continue;
    if ((*results)[i].message.empty()) MarkRankFailure(fmt::format("no result from rank {}", from), &(*results)[i]);
    (*have)[i] = true;
    arrived->push_back(i);
  }
}

}  // namespace

std::vector<BatchLogResult> RunBatchOverRanks(const BatchWork& work, const BatchOptions& options,
                                              const BatchProgress& progress) {
  const int rank = MpiContext::Rank();
  const std::size_t total = work.logs.size();
  const WorkSplit split = SplitByWeight(work.bytes, MpiContext::Size());
  const std::vector<std::size_t>& mine = split.items[static_cast<std::size_t>(rank)];
  std::vector<std::string> my_logs;
  my_logs.reserve(mine.size());
  for (const std::size_t i : mine) my_logs.push_back(work.logs[i]);
  const std::vector<BatchLogResult> my_results = RunMyLogs(my_logs, options, progress, total);
  const std::vector<std::string> gathered = MpiContext::GatherToRoot(ResultsMessage(mine, my_results));
  if (rank != 0) return {};

  std::vector<BatchLogResult> results(total);
  std::vector<bool> have(total, false);
  for (std::size_t i = 0; i < total; ++i) {
    results[i].log = work.logs[i];
    results[i].model = BatchModelPath(options.out_dir, work.logs[i]);
  }
  for (std::size_t k = 0; k < my_results.size(); ++k) {
    results[mine[k]] = my_results[k];
    have[mine[k]] = true;
  }
  std::size_t done = my_results.size();
  for (std::size_t from = 1; from < gathered.size(); ++from) {
    std::vector<std::size_t> arrived;
    ReadRankResults(from, gathered[from], split, &results, &have, &arrived);
    std::sort(arrived.begin(), arrived.end());
    for (const std::size_t i : arrived) {
      ++done;
      if (!progress) continue;
      try {
        progress(results[i], done, total);
      } catch (...) {
        // As in RunBatch: a failing progress display does not take the batch down.
      }
    }
  }
  return results;
}

int ShareExitCode(int code) {
  return static_cast<int>(std::stoi(MpiContext::Broadcast(MpiContext::Rank() == 0 ? std::to_string(code) : std::string())));
}

}  // namespace mfdc::cli

#endif  // MFDC_HAVE_MPI
