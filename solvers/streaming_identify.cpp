#include "solvers/streaming_identify.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>

#include "core/candidate_library.h"
#include "core/error.h"
#include "core/progress.h"
#include "solvers/experiment_logs.h"
#include "solvers/model_record.h"

namespace mfdc {

namespace {

// The automatic Savitzky-Golay choice is made on the first kSelectionRows rows of the logs (bounded
// memory; the noise of a sensor does not change along its log).
constexpr Eigen::Index kSelectionRows = Eigen::Index{1} << 19;

// What the first pass learns of one log.
struct ScannedLog {
  LogHeader header;
  CsvLogScan scan;
  std::uint64_t file_bytes = 0;
  Eigen::Index rows_used = 0;            // the rows under t_end (a prefix)
  std::vector<Eigen::Index> gaps;        // stretch starts inside the rows used
  Eigen::VectorXd max_abs;               // per column, over the rows used
  Eigen::MatrixXd prefix;                // the first rows used, every column (at most prefix_rows)
  std::vector<Eigen::Index> state_columns, input_columns;  // the selected roles in this log
};

ScannedLog ScanLog(const std::string& path, const CsvReadOptions& csv, const LogSelection& selection,
                   const CsvBlockOptions& blocks, Eigen::Index prefix_rows) {
  CsvBlockReader reader(path, csv, blocks.block_bytes);
  ScannedLog out;
  const auto columns = static_cast<Eigen::Index>(reader.names().size());
  const Eigen::Index time_index = reader.time_index();
  const bool cut_at_t_end = selection.t_end > 0 && time_index >= 0;
  bool past_t_end = false;
  out.max_abs = Eigen::VectorXd::Zero(columns);
  out.prefix.resize(0, columns);
  out.scan = ScanCsvLog(
      reader,
      [&](const Eigen::MatrixXd& block, Eigen::Index) {
        if (past_t_end) return;
        Eigen::Index rows = block.rows();
        if (cut_at_t_end) {
          rows = 0;
          while (rows < block.rows() && WithinTimeEnd(block(rows, time_index), selection.t_end)) ++rows;
          past_t_end = rows < block.rows();
        }
        if (rows == 0) return;
        out.max_abs = out.max_abs.cwiseMax(block.topRows(rows).cwiseAbs().colwise().maxCoeff().transpose());
        if (out.prefix.rows() < prefix_rows) {
          const Eigen::Index take = std::min(rows, prefix_rows - out.prefix.rows());
          out.prefix.conservativeResize(out.prefix.rows() + take, Eigen::NoChange);
          out.prefix.bottomRows(take) = block.topRows(take);
        }
        out.rows_used += rows;
      },
      blocks);
  for (const Eigen::Index g : out.scan.gaps)
    if (g < out.rows_used) out.gaps.push_back(g);
  out.header = {path, reader.names(), reader.units(), time_index, out.scan.step};
  out.file_bytes = reader.file_bytes();
  return out;
}

// The columns of `names` that hold the selected roles, by name (later logs may order them differently).
std::vector<Eigen::Index> ColumnsOf(const std::vector<std::string>& roles, const LogHeader& log) {
  std::vector<Eigen::Index> at;
  for (const std::string& name : roles) at.push_back(FindColumn(log.path, log.names, name));
  return at;
}

}  // namespace

bool IdentifyCsvLogStreaming(const IdentifyOptions& options, const std::vector<std::string>& paths,
                             const CsvReadOptions& csv, const LogSelection& selection, const CsvBlockOptions& blocks,
                             SparseModel* model, IdentifySummary* summary, StreamingStats* stats) {
  using Clock = std::chrono::steady_clock;
  *summary = IdentifySummary{};
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  if (paths.empty()) throw InputError("no CSV log to identify from");
  const std::string& path = paths.front();
  if (options.stlsq.backend != LeastSquaresBackend::kReduced) {
    throw InputError(fmt::format(
        "StlsqOptions::backend {}: a log read in blocks needs StlsqOptions::backend reduced (the {} backend holds the whole library in memory)",
        NameOf(options.stlsq.backend), NameOf(options.stlsq.backend)));
  }
  if (!blocks.IsValid(&error)) throw InputError(error);
  const auto needs_memory = [&](const char* what) {
    return InputError(fmt::format("{}: {} needs the whole log in memory, not read in blocks",
                                  path, what));
  };
  if (options.refine) throw needs_memory("IdentifyOptions::refine");
  if (options.formulation == Formulation::kWeak) throw needs_memory("IdentifyOptions::formulation weak");
  if (options.use_ensemble) throw needs_memory("IdentifyOptions::use_ensemble (its row blocks are cut once the rows are counted)");

  const auto start = Clock::now();
  // First pass, log by log: the rows under t_end and the largest magnitude of every column over
  // them; which columns are the inputs is known only once the first log has passed its checks,
  // as the in-memory path selects its columns after reading.
  BeginProgressStage("reading the log (pass 1 of 2)");
  std::vector<ScannedLog> logs;
  logs.push_back(ScanLog(path, csv, selection, blocks, options.sg_window == 0 ? kSelectionRows : 0));
  const IdentificationColumns selected = SelectIdentificationColumns(
      path, logs[0].header.names, logs[0].header.time_index, selection.states, selection.inputs, selection.default_inputs);
  if (stats) stats->columns = selected;
  const auto k = static_cast<Eigen::Index>(selected.inputs.size());
  const auto n = static_cast<Eigen::Index>(selected.states.size());
  const double h = logs[0].header.step;
  // The states and inputs of every log's prefix, for the Savitzky-Golay choice, each log and
  // each gap starting a stretch.
  Eigen::MatrixXd xs(0, n), us(0, k);
  std::vector<Eigen::Index> prefix_starts;
  Eigen::VectorXd input_max_abs = Eigen::VectorXd::Zero(k);
  Eigen::Index rows_used = 0;
  for (std::size_t i = 0;; ++i) {
    ScannedLog& log = logs[i];
    log.state_columns = ColumnsOf(selected.states, log.header);
    log.input_columns = ColumnsOf(selected.inputs, log.header);
    const std::vector<Eigen::Index>& sc = log.state_columns;
    const std::vector<Eigen::Index>& ic = log.input_columns;
    for (Eigen::Index c = 0; c < k; ++c) input_max_abs[c] = std::max(input_max_abs[c], log.max_abs[ic[static_cast<size_t>(c)]]);
    const Eigen::Index at = xs.rows(), take = log.prefix.rows();
    if (take > 0) {
      if (at > 0) prefix_starts.push_back(at);
      for (const Eigen::Index g : log.gaps)
        if (g < take) prefix_starts.push_back(at + g);
      xs.conservativeResize(at + take, Eigen::NoChange);
      us.conservativeResize(at + take, Eigen::NoChange);
      for (Eigen::Index c = 0; c < n; ++c) xs.col(c).tail(take) = log.prefix.col(sc[static_cast<size_t>(c)]);
      for (Eigen::Index c = 0; c < k; ++c) us.col(c).tail(take) = log.prefix.col(ic[static_cast<size_t>(c)]);
      log.prefix.resize(0, 0);
    }
    rows_used += log.rows_used;
    if (i + 1 == paths.size()) break;
    const Eigen::Index prefix_rows = options.sg_window == 0 ? kSelectionRows - xs.rows() : 0;
    logs.push_back(ScanLog(paths[i + 1], csv, selection, blocks, prefix_rows));
    const LogHeader& next = logs.back().header;
    CheckSameAgentLog(logs[0].header, next);
    // One stream has one sample time: a log on another grid is resampled in memory only.
    if (csv::StepIsNonUniform(next.step, h, csv.time_step_tolerance)) {
      throw InputError(fmt::format("{}: sample time {} s, but {} has {} s: logs read in blocks need the same sample "
                                   "time (within CsvReadOptions::time_step_tolerance {}); read in memory, they are resampled onto the first's",
                                   next.path, next.step, path, h, csv.time_step_tolerance));
    }
  }
  double seconds_reading = std::chrono::duration<double>(Clock::now() - start).count();
  const auto fill_stats = [&](int second_passes) {
    if (!stats) return;
    for (const ScannedLog& log : logs) {
      stats->file_bytes += log.file_bytes;
      stats->blocks += log.scan.blocks;
      stats->passes = std::max(stats->passes, log.scan.passes + second_passes);
      stats->gaps += static_cast<Eigen::Index>(log.gaps.size());
    }
    stats->logs = static_cast<Eigen::Index>(logs.size());
  };
  const std::string source = paths.size() > 1 ? fmt::format("{} (+{} more logs)", path, paths.size() - 1) : path;

  // The checks of the in-memory path in its order: the samples, then the library against the rows
  // before smoothing or streaming (a wide log has no model, and the work to find that out would
  // grow with p^2 per row).
  if (rows_used < 3) throw InputError(fmt::format("{}: {} samples, too few to choose a Savitzky-Golay window", source, rows_used));
  CheckIdentificationData(options, source, rows_used, h, k);
  {
    const bool dynamics = options.target == RegressionTarget::kStateDerivatives;
    int p = 0;
    try {
      p = CandidateLibrary::FromSpec(options.library, selected.states, dynamics ? selected.inputs : std::vector<std::string>{}).size();
    } catch (const InputError& e) {
      throw InputError(fmt::format("{}: {}", path, e.what()));
    }
    if (rows_used < p) {
      summary->message = fmt::format("{}: only {} usable samples for {} library terms", source, rows_used, p);
      fill_stats(0);  // refused after the first pass: the logs were never streamed into a factor
      return false;
    }
  }
  IdentifyOptions resolved = options;
  SavitzkyGolaySelection sg_choice;
  if (options.sg_window == 0) {
    if (xs.rows() < 3) throw InputError(fmt::format("{}: {} samples, too few to choose a Savitzky-Golay window", source, xs.rows()));
    ResolveSavitzkyGolay(&resolved, xs, us, &sg_choice, prefix_starts);
  }
  xs.resize(0, 0);
  us.resize(0, 0);
  CheckIdentificationData(resolved, source, rows_used, h, k);
  IdentificationStream stream(resolved, source, h, selected.states, selected.inputs, input_max_abs);
  stream.ExpectSamples(rows_used);

  // Second pass: the selected columns of the rows used, a block at a time, log by log; a new log
  // and each gap end a stretch of the stream.
  BeginProgressStage("identifying from the log (pass 2 of 2)");
  Eigen::MatrixXd block, X, U;
  Eigen::Index fed_before = 0, stretches = 0;
  for (const ScannedLog& log : logs) {
    if (log.rows_used == 0) continue;
    if (fed_before > 0) stream.EndStretch();
    ++stretches;
    CsvBlockReader reader(log.header.path, csv, blocks.block_bytes);
    const std::vector<Eigen::Index>& sc = log.state_columns;
    const std::vector<Eigen::Index>& ic = log.input_columns;
    Eigen::Index fed = 0;
    std::size_t next_gap = 0;
    for (;;) {
      const auto t0 = Clock::now();
      const bool more = fed < log.rows_used && reader.Next(&block);
      seconds_reading += std::chrono::duration<double>(Clock::now() - t0).count();
      if (!more) break;
      ReportProgress(static_cast<double>(fed_before + fed) / static_cast<double>(rows_used));
      const Eigen::Index rows = std::min(block.rows(), log.rows_used - fed);
      // The block's rows in pieces cut at the gaps, each gap ending a stretch of the stream.
      for (Eigen::Index at = 0; at < rows;) {
        while (next_gap < log.gaps.size() && log.gaps[next_gap] == fed + at) {
          stream.EndStretch();
          ++stretches;
          ++next_gap;
        }
        const Eigen::Index until = next_gap < log.gaps.size() ? std::min(rows, log.gaps[next_gap] - fed) : rows;
        X.resize(until - at, n);
        U.resize(until - at, k);
        for (Eigen::Index c = 0; c < n; ++c) X.col(c) = block.col(sc[static_cast<size_t>(c)]).segment(at, until - at);
        for (Eigen::Index c = 0; c < k; ++c) U.col(c) = block.col(ic[static_cast<size_t>(c)]).segment(at, until - at);
        stream.Append(X, U);
        at = until;
      }
      fed += rows;
    }
    if (fed != log.rows_used) {
      throw InputError(fmt::format("{}: {} rows on the second reading, {} on the first (changed while it was read?)",
                                   log.header.path, fed, log.rows_used));
    }
    fed_before += fed;
  }
  const bool ok = stream.Finish(model, summary);
  summary->seconds_reading = seconds_reading;
  if (ok) {
    if (options.sg_window == 0) {
      summary->sg_automatic = true;
      summary->sg_selection = std::move(sg_choice);
    }
    // Units from the header, as the in-memory path records them (cli RecordExperiments); the
    // later logs have the same (CheckSameAgentLog).
    const LogHeader& first = logs[0].header;
    for (std::size_t c = 0; c < first.units.size(); ++c)
      if (!first.units[c].empty()) summary->units.emplace_back(first.names[c], first.units[c]);
    RecordIdentification(resolved, *summary, model);
  }
  fill_stats(1);
  if (stats) {
    stats->stretches = stretches;
    stats->max_held_samples = stream.max_held_samples();
  }
  return ok;
}

}  // namespace mfdc
