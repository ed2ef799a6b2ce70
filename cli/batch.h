#pragma once
// Batch identification: many logs, each identified exactly as `mfdc identify LOG --out X` would
// (same options, same model file byte for byte), in parallel over the logs. A log that cannot be
// identified is recorded with its error and does not stop the others.
//
// The parallelism is over logs only: RunBatch sets the thread count to `jobs` and runs one log per
// iteration of a dynamically scheduled parallel_for; every parallel_for inside the identification
// (CSV parsing, smoothing, the QR reduction) then runs serially on its log's thread. The models
// are those `mfdc identify` writes on as many threads (tests/cli/batch_cli.sh compares them byte
// for byte, on short logs and on one long enough to be reduced in several row ranges).
//
// Under mpirun the logs are also split over the ranks, `jobs` threads each (cli/batch_distributed.h);
// the models and the summary are those of one process.

#include <cstddef>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "cli/options.h"
#include "core/parallel_for.h"

namespace mfdc::cli {

struct BatchOptions {
  /// Identification options, as `mfdc identify` takes them.
  IdentifyCliOptions identify;
  /// Folder receiving one model per log, <log stem>.json. Required.
  std::string out_dir;
  /// Logs identified at once. Default: ThreadCount() when the options are made (the cores, or
  /// OMP_NUM_THREADS).
  int jobs = ThreadCount();
  /// Identify every log again. Default false: a log whose model is newer than the log is skipped.
  bool force = false;

  /// False with a message naming the option and its value when an option is invalid (the
  /// identification options are checked by IdentifyCliOptions::Resolve).
  bool IsValid(std::string* error) const;
};

enum class BatchStatus {
  kOk,       // identified, model written
  kWarning,  // identified, model written, with warnings (the message holds them; so does the model)
  kFailed,   // not identified; the message says why
  kSkipped,  // the model on disk is newer than the log (and loads)
};
}  // namespace mfdc::cli
namespace mfdc {
template <>
struct EnumNames<cli::BatchStatus> {
  using Status = cli::BatchStatus;
  static constexpr EnumName<Status> kTable[] = {
      {Status::kOk, "ok"}, {Status::kWarning, "warning"}, {Status::kFailed, "failed"}, {Status::kSkipped, "skipped"}};
};
}  // namespace mfdc
namespace mfdc::cli {

struct BatchLogResult {
  static constexpr double kNone = std::numeric_limits<double>::quiet_NaN();

  std::string log;    // the path as given
  std::string model;  // out_dir/<log stem>.json
  BatchStatus status = BatchStatus::kFailed;
  std::string message;  // kFailed: the error, naming the log; kSkipped: why
  /// Non-zero coefficients of the model (-1 when there is none).
  int active_terms = -1;
  /// STLSQ residual, max over targets k of sqrt(||Theta g_k - y_k||^2 / m) (IdentifySummary's
  /// stlsq.residual_rms; for a skipped log the model's fit.residual_rms). NaN when unknown.
  double residual = kNone;
  /// Self-simulation error of a dynamics model on the whole log (all rows, --t-end ignored): max
  /// over states of the RMS of x_sim - x as SimulationRmse computes it (the figure `mfdc validate
  /// MODEL LOG` prints), absolute, in the state's units. NaN when the simulation diverges, for a
  /// feedback law, and for skipped or failed logs.
  double validation_error = kNone;
  /// Wall time spent on this log (reading, identifying, validating, writing).
  double seconds = 0;
};

/// Called once per log as it finishes, from the thread that ran it but never concurrently;
/// `done` counts the logs finished so far (this one included) out of `total`.
using BatchProgress = std::function<void(const BatchLogResult& result, std::size_t done, std::size_t total)>;

/// The regular files directly in `dir` whose names match the shell pattern `glob` (fnmatch: `*`,
/// `?`, `[...]`), and the subfolders holding a *.csv file (one agent each, its *.csv files its
/// experiments, fitted as one model named after the folder; hidden folders and the summary's are
/// left out), sorted by name, as dir/name. A file that is the same as `exclude` (e.g. the
/// summary, when the models go into the logs' folder) is left out. Throws InputError when `dir` is
/// not a readable folder or nothing matches.
std::vector<std::string> ListBatchLogs(const std::string& dir, const std::string& glob, const std::string& exclude = "");

/// The model a log's identification writes: out_dir/<log stem>.json (out_dir/<folder name>.json
/// for an agent's folder).
std::string BatchModelPath(const std::string& out_dir, const std::string& log);

/// The checks RunBatch makes before it reads any log: throws InputError on invalid options
/// (BatchOptions::IsValid, IdentifyCliOptions::Resolve) or when two logs share a stem (their
/// models would overwrite each other). Reads no file.
void CheckBatch(const std::vector<std::string>& logs, const BatchOptions& options);

/// Identifies every log (see the top of this file) and returns one result per log, in the order
/// given. Throws InputError, before any log is read, when CheckBatch does; never for a bad log. Models are written with
/// SparseModel::Save (atomically: a temporary in out_dir renamed into place).
std::vector<BatchLogResult> RunBatch(const std::vector<std::string>& logs, const BatchOptions& options,
                                     const BatchProgress& progress = {});

/// The summary as CSV: header log,status,active_terms,residual,validation_error,seconds,message;
/// one row per result; unknown numbers empty; fields quoted as RFC 4180 when they hold a comma,
/// a double quote or a line break (quotes doubled).
std::string BatchSummaryCsv(const std::vector<BatchLogResult>& results);

}  // namespace mfdc::cli
