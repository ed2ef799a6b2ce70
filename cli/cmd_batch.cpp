// mfdc batch: every log of a folder identified in parallel, one model per log and a summary; under
// mpirun, over the ranks too (cli/batch_distributed.h).
#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "cli/batch.h"
#include "cli/commands.h"
#include "core/atomic_file.h"
#include "core/error.h"
#ifdef MFDC_HAVE_MPI
#include "cli/batch_distributed.h"
#include "distributed/mpi_context.h"
#endif

namespace mfdc::cli {

namespace {

// Progress on stderr: a bar redrawn in place on a terminal (failures printed above it), one line
// per log otherwise, so a redirected log file stays readable.
class BatchProgressDisplay {
 public:
  BatchProgressDisplay() : terminal_(::isatty(::fileno(stderr)) == 1) {}

  void Report(const BatchLogResult& r, std::size_t done, std::size_t total) {
    if (r.status == BatchStatus::kFailed) ++failed_;
    if (r.status == BatchStatus::kSkipped) ++skipped_;
    if (!terminal_) {
      fmt::print(stderr, "[{}/{}] {}\n", done, total, Describe(r));
      return;
    }
    if (r.status == BatchStatus::kFailed) fmt::print(stderr, "\r\033[K{}\n", Describe(r));
    constexpr std::size_t kWidth = 40;
    const std::size_t filled = done * kWidth / total;
    fmt::print(stderr, "\r\033[K[{}{}] {}/{} logs, {} failed, {} skipped", std::string(filled, '#'),
               std::string(kWidth - filled, '.'), done, total, failed_, skipped_);
    if (done == total) fmt::print(stderr, "\n");
    std::fflush(stderr);
  }

 private:
  static std::string Describe(const BatchLogResult& r) {
    switch (r.status) {
      case BatchStatus::kOk:
        return fmt::format("{}: ok, {} active terms, residual {:.3g}, validation error {}, {:.2f} s", r.log, r.active_terms,
                           r.residual, std::isfinite(r.validation_error) ? fmt::format("{:.3g}", r.validation_error) : "none (diverges)",
                           r.seconds);
      case BatchStatus::kWarning:
        return fmt::format("{}: warning, {} active terms, residual {:.3g}, {:.2f} s: {}", r.log, r.active_terms, r.residual,
                           r.seconds, r.message);
      case BatchStatus::kSkipped:
        return fmt::format("{}: skipped, {} (--force redoes it)", r.log, r.message);
      case BatchStatus::kFailed:
        break;
    }
    return fmt::format("failed: {}", r.message);
  }

  bool terminal_;
  std::size_t failed_ = 0, skipped_ = 0;
};

// Writes the summary, prints the totals; the exit code: 1 when a log failed.
int FinishBatch(const std::vector<BatchLogResult>& results, const std::string& summary_path,
                std::chrono::steady_clock::time_point t0, const std::string& workers) {
  WriteFileAtomically(summary_path, BatchSummaryCsv(results));
  std::size_t ok = 0, warned = 0, failed = 0, skipped = 0;
  for (const auto& r : results) {
    ok += r.status == BatchStatus::kOk;
    warned += r.status == BatchStatus::kWarning;
    failed += r.status == BatchStatus::kFailed;
    skipped += r.status == BatchStatus::kSkipped;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  fmt::print("{} logs: {} ok, {} warning, {} skipped, {} failed; {:.2f} s on {} -> {}\n", results.size(), ok, warned, skipped,
             failed, seconds,
             workers, summary_path);
  if (failed == 0) return 0;
  fmt::print(stderr, "mfdc: error: {} of {} logs failed (see {})\n", failed, results.size(), summary_path);
  return 1;
}

}  // namespace

namespace {

#ifdef MFDC_HAVE_MPI
// Rank 0 lists, reports and writes the summary; a refusal is its one message and exit code 1 on
// every rank (cli/batch_distributed.h).
int RunBatchUnderMpi(const BatchOptions& o, const std::function<std::vector<std::string>()>& list, const std::string& summary_path,
                     std::chrono::steady_clock::time_point t0) {
  const std::optional<BatchWork> work = ShareBatchWork(list);
  if (!work) return 1;
  BatchProgressDisplay display;
  const std::vector<BatchLogResult> results = RunBatchOverRanks(
      *work, o, [&](const BatchLogResult& r, std::size_t done, std::size_t total) { display.Report(r, done, total); });
  int code = 1;
  std::exception_ptr error;
  if (MpiContext::Rank() == 0) {
    try {
      code = FinishBatch(results, summary_path, t0, fmt::format("{} ranks x {} threads", MpiContext::Size(), o.jobs));
    } catch (...) {
      error = std::current_exception();
    }
  }
  code = ShareExitCode(code);
  if (error) std::rethrow_exception(error);
  return code;
}
#endif

}  // namespace

Command AddBatchCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("batch", "Identify every log of a folder in parallel: one model per log and summary.csv");
  sub->footer(
      "Examples:\n"
      "  mfdc batch logs --out models\n"
      "  mfdc batch logs --out models --library poly:1-3 --force\n"
      "  mpirun -n 4 mfdc batch logs --out models");
  auto o = std::make_shared<BatchOptions>();
  auto dir = std::make_shared<std::string>();
  auto glob = std::make_shared<std::string>("*.csv");
  sub->add_option("dir", *dir, "Folder of CSV logs")->required();
  sub->add_option("--glob", *glob, "Which files of the folder are logs (shell pattern)")->capture_default_str();
  AddIdentifyOptions(sub, &o->identify);
  auto* jobs = sub->add_option("--jobs", o->jobs, "Logs identified at once (default: the cores; under MPI the cores / the ranks on the node)")
                   ->capture_default_str();
  sub->add_flag("--force", o->force, "Identify logs again even when their model is newer than the log");
  sub->add_option("--out", o->out_dir, "Folder for <log stem>.json models and summary.csv")->required();
  return [=] {
    const auto t0 = std::chrono::steady_clock::now();
    const std::string summary_path = (std::filesystem::path(o->out_dir) / "summary.csv").string();
    // Everything that can refuse the run before a log is read.
    const auto list = [&] {
      std::string error;
      if (!o->IsValid(&error)) throw InputError(error);
      std::vector<std::string> logs = ListBatchLogs(*dir, *glob, summary_path);
      CheckBatch(logs, *o);
      return logs;
    };
#ifdef MFDC_HAVE_MPI
    if (MpiContext::Active() && MpiContext::Size() > 1) {
      // Ranks sharing a node share its cores: by default each takes its part of them.
      if (jobs->count() == 0) o->jobs = std::max(1, o->jobs / MpiContext::RanksOnThisNode());
      return RunBatchUnderMpi(*o, list, summary_path, t0);
    }
#endif
    const std::vector<std::string> logs = list();
    BatchProgressDisplay display;
    const std::vector<BatchLogResult> results =
        RunBatch(logs, *o, [&](const BatchLogResult& r, std::size_t done, std::size_t total) { display.Report(r, done, total); });
    return FinishBatch(results, summary_path, t0, fmt::format("{} threads", o->jobs));
  };
}

}  // namespace mfdc::cli
