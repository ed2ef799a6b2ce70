#pragma once
// identify's options, shared by the commands that identify (identify, paper, batch), and the
// command line's other helpers: sizes, lists, typo suggestions, the data folder.

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/csv_log.h"
#include "core/sparse_model.h"
#include "solvers/experiment_logs.h"
#include "solvers/sindy.h"

namespace mfdc::cli {

/// Thresholds on the path of --threshold auto (StlsqOptions::threshold_path).
constexpr int kThresholdPath = 24;

/// IdentifyOptions as the command line starts from them: the derivative chosen from the data,
/// coefficients thresholded at any units (so the same at any units) and the t test on dropped
/// terms (kSignificantT). The threshold and the window, auto by default, are set by Resolve().
IdentifyOptions CommandLineIdentifyOptions();

/// identify's options as parsed. Most flags set a field of `options` directly (the enum ones
/// through their EnumNames tables); the few whose text needs another flag to be read, or chooses
/// between a word and a number, are kept as text until Resolve().
struct IdentifyCliOptions {
  IdentifyOptions options = CommandLineIdentifyOptions();
  std::string threshold = "auto";  // "auto" (a path of kThresholdPath) or a number
  std::string sg_window = "auto";  // "auto" or 2M+1
  std::string sg_order = "auto";   // "auto" (3 with a given window) or N
  std::string formulation = "auto";  // strong, weak, or auto: weak when refining, else strong
  std::string refine = "none";     // none or trajectory
  // The log's columns and rows, outside IdentifyOptions.
  std::string time;  // empty: t, time or timestamp, in any case
  std::string states, inputs;  // comma-separated; empty: defaults
  double t_end = 0;
  double time_tolerance = CsvReadOptions{}.time_step_tolerance;

  std::vector<std::string> States() const;
  std::vector<std::string> Inputs() const;
  CsvReadOptions CsvOptions() const;
  /// Every option as one canonical line, so that two runs with the same options (and only they)
  /// give the same text: what batch keeps in a model to tell whether it is still current.
  std::string Canonical() const;
  /// `options` with the text options read, validated; throws InputError naming the option.
  IdentifyOptions Resolve() const;
};

void AddIdentifyOptions(CLI::App* sub, IdentifyCliOptions* o);

/// Records a log's column roles in the model (fit["roles"]: time, states, inputs, guessed) and
/// appends their warnings (IdentificationColumns::Warnings) to fit["warnings"].
void RecordRoles(const IdentificationColumns& columns, SparseModel* model);

/// The model's warnings (fit["warnings"]), empty when it has none.
std::vector<std::string> ModelWarnings(const SparseModel& model);

/// Prints identify's notes on stderr: the roles when any was guessed, the threshold path's choice,
/// and every warning of the model, each line prefixed "mfdc: note: " or "mfdc: warning: ".
void PrintIdentifyNotes(const std::string& log, const IdentificationColumns& columns, const SparseModel& model);

/// What a model records of how it was made (its options' "made_from"): the program that made it
/// (ProgramName(): another build of mfdc may identify the same log differently), a digest of the
/// options' Canonical() text (FNV-1a, 64 bits, hex) and the log's size and modification time.
/// identify and batch write it; batch skips a log only when its model's record equals the one it
/// would write.
nlohmann::json ModelProvenance(const IdentifyCliOptions& options, const std::string& log);
/// "mfdc VERSION (commit C)", as `mfdc --version` begins.
std::string ProgramName();
/// The same for a model made from several logs (one agent's experiments): for one log the record
/// above; for more, the sum of their sizes and a digest (FNV-1a) of each one's path, size and
/// modification time, in order, so that a change to any of them makes the record differ.
nlohmann::json ModelProvenance(const IdentifyCliOptions& options, const std::vector<std::string>& logs);

/// Records in a model how its logs were read (options "units": column -> unit, from the headers;
/// fit "time": logs, stretches, gaps, jittered stretches resampled and the largest step deviation,
/// when there is more than one log, a gap or jitter).
void RecordExperiments(const ExperimentData& experiments, SparseModel* model);
/// fit "time" alone, for logs read in blocks (their gaps; no jitter: it is refused there), when
/// there is more than one log or a gap.
void RecordStreamedTime(Eigen::Index logs, Eigen::Index stretches, Eigen::Index gaps, SparseModel* model);
/// " (3 logs, 2 gaps, 1 jittered stretch resampled onto h)" for the summary line, or "".
std::string ExperimentsNote(const ExperimentData& experiments);
/// "2 gaps in the time", as the summary line says it.
std::string GapsPhrase(Eigen::Index gaps);

/// How identify reads a log: whole, or in blocks (IdentifyCsvLogStreaming) when --stream is given
/// or the file is larger than --memory-budget.
struct StreamCliOptions {
  bool stream = false;
  std::string memory_budget = "1G";
  std::string block_size = "1M";

  /// Bytes, validated; throw InputError naming the option and its value.
  std::uint64_t MemoryBudget() const;
  std::uint64_t BlockSize() const;
  /// Whether to stream the logs at `paths`: --stream, or regular files larger than the budget
  /// together (a pipe cannot be read twice, so a log with one is read whole).
  bool ShouldStream(const std::vector<std::string>& paths) const;
};

void AddStreamOptions(CLI::App* sub, StreamCliOptions* o);

/// A size in bytes: a number with an optional suffix K, M, G or T (powers of 1024, optionally
/// followed by "iB" or "B", any case), e.g. 512M, 2G, 1.5GiB, 4096. Throws InputError naming
/// `option` and the value for anything else, zero, or more than 2^62 bytes.
std::uint64_t ParseByteSize(const std::string& option, const std::string& value);

/// Comma-separated items, blanks trimmed, empty items dropped.
std::vector<std::string> SplitList(const std::string& s);

/// The process's peak resident set so far, in MiB (getrusage's ru_maxrss, KiB on Linux).
double PeakResidentMib();

/// Comma-separated finite numbers (SplitList's items); throws InputError naming `option`, the
/// value and the offending item.
std::vector<double> ParseNumberList(const std::string& s, const std::string& option);

/// Edit distance between a and b (optimal string alignment: insertions, deletions, substitutions
/// and transpositions of adjacent characters, each 1), as a typo measures it.
int EditDistance(const std::string& a, const std::string& b);

/// "; did you mean '<prefix><name>'?" for the candidates nearest to `typed` (all of them, joined by
/// " or ", when tied), or for the one candidate that `typed` begins when it is at least three
/// characters long; "" when none is close: within a third of the typed length, at least 1 and at
/// most 3 edits.
std::string DidYouMean(const std::string& typed, const std::vector<std::string>& candidates, const std::string& prefix);

/// Makes every integer and floating-point option of `app`'s commands refuse an empty value, which
/// CLI11 would read as 0. Call after the commands are added.
void RefuseEmptyNumbers(CLI::App& app);

/// The folder of mfdc's data (the paper's scenario and table, the tutorial's scenario), found
/// from where the program is: <prefix>/share/mfdc beside an installed <prefix>/bin/mfdc; the
/// source tree's data/ for the program in the build tree it was built in. The command-line
/// defaults that name data files start here, so a moved or packaged installation finds them.
std::string DataDir();

/// Wall-clock seconds since t0 (the steady clock): the phases commands report under "seconds".
inline double SecondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace mfdc::cli
