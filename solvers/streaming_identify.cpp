#include "solvers/streaming_identify.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>

#include "core/candidate_library.h"
#include "core/error.h"
#include "core/progress.h"
#include "solvers/model_record.h"

namespace mfdc {

bool IdentifyCsvLogStreaming(const IdentifyOptions& options, const std::string& path, const CsvReadOptions& csv,
                             const LogSelection& selection, const CsvBlockOptions& blocks, SparseModel* model,
                             IdentifySummary* summary, StreamingStats* stats) {
  using Clock = std::chrono::steady_clock;
  *summary = IdentifySummary{};
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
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
  CsvBlockReader reader(path, csv, blocks.block_bytes);
  const auto columns = static_cast<Eigen::Index>(reader.names().size());
  const Eigen::Index time_index = reader.time_index();
  const bool cut_at_t_end = selection.t_end > 0 && time_index >= 0;

  // First pass: the rows under t_end (a prefix) and the largest magnitude of every column over
  // them; which columns are the inputs is known only once the log has passed its checks, as the
  // in-memory path selects its columns after reading.
  Eigen::Index rows_used = 0;
  bool past_t_end = false;
  Eigen::VectorXd max_abs = Eigen::VectorXd::Zero(columns);
  // The automatic Savitzky-Golay choice is made on the log's first kSelectionRows rows (bounded
  // memory; the noise of a sensor does not change along its log).
  constexpr Eigen::Index kSelectionRows = Eigen::Index{1} << 19;
  Eigen::MatrixXd prefix(0, columns);
  BeginProgressStage("reading the log (pass 1 of 2)");
  const CsvLogScan scan = ScanCsvLog(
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
        max_abs = max_abs.cwiseMax(block.topRows(rows).cwiseAbs().colwise().maxCoeff().transpose());
        if (options.sg_window == 0 && prefix.rows() < kSelectionRows) {
          const Eigen::Index take = std::min(rows, kSelectionRows - prefix.rows());
          prefix.conservativeResize(prefix.rows() + take, Eigen::NoChange);
          prefix.bottomRows(take) = block.topRows(take);
        }
        rows_used += rows;
      },
      blocks);
  double seconds_reading = std::chrono::duration<double>(Clock::now() - start).count();

  // The stretches between gaps (irregular time) inside the rows used, cut as the in-memory path
  // cuts them (IdentificationData::stretch_starts).
  std::vector<Eigen::Index> stretch_starts;
  for (const Eigen::Index g : scan.gaps)
    if (g < rows_used) stretch_starts.push_back(g);
  const IdentificationColumns selected = SelectIdentificationColumns(
      path, scan.names, time_index, selection.states, selection.inputs, selection.default_inputs);
  if (stats) stats->columns = selected;
  const auto k = static_cast<Eigen::Index>(selected.inputs.size());
  const auto n = static_cast<Eigen::Index>(selected.states.size());
  // The checks of the in-memory path in its order: the samples, then the library against the rows
  // before smoothing or streaming (a wide log has no model, and the work to find that out would
  // grow with p^2 per row).
  if (rows_used < 3) throw InputError(fmt::format("{}: {} samples, too few to choose a Savitzky-Golay window", path, rows_used));
  CheckIdentificationData(options, path, rows_used, scan.step, k);
  {
    const bool dynamics = options.target == RegressionTarget::kStateDerivatives;
    int p = 0;
    try {
      p = CandidateLibrary::FromSpec(options.library, selected.states, dynamics ? selected.inputs : std::vector<std::string>{}).size();
    } catch (const InputError& e) {
      throw InputError(fmt::format("{}: {}", path, e.what()));
    }
    if (rows_used < p) {
      summary->message = fmt::format("{}: only {} usable samples for {} library terms", path, rows_used, p);
      if (stats) {  // refused after the first pass: the log was never streamed into a factor
        stats->file_bytes = reader.file_bytes();
        stats->blocks = scan.blocks;
        stats->passes = scan.passes;
      }
      return false;
    }
  }
  IdentifyOptions resolved = options;
  SavitzkyGolaySelection sg_choice;
  if (options.sg_window == 0) {
    if (prefix.rows() < 3) throw InputError(fmt::format("{}: {} samples, too few to choose a Savitzky-Golay window", path, prefix.rows()));
    Eigen::MatrixXd xs(prefix.rows(), n), us(prefix.rows(), k);
    for (Eigen::Index c = 0; c < n; ++c) xs.col(c) = prefix.col(selected.state_columns[static_cast<size_t>(c)]);
    for (Eigen::Index c = 0; c < k; ++c) us.col(c) = prefix.col(selected.input_columns[static_cast<size_t>(c)]);
    prefix.resize(0, 0);
    std::vector<Eigen::Index> prefix_starts;
    for (const Eigen::Index g : stretch_starts)
      if (g < xs.rows()) prefix_starts.push_back(g);
    ResolveSavitzkyGolay(&resolved, xs, us, &sg_choice, prefix_starts);
  }
  CheckIdentificationData(resolved, path, rows_used, scan.step, k);
  Eigen::VectorXd input_max_abs(k);
  for (Eigen::Index c = 0; c < k; ++c) input_max_abs[c] = max_abs[selected.input_columns[static_cast<size_t>(c)]];
  IdentificationStream stream(resolved, path, scan.step, selected.states, selected.inputs, input_max_abs);
  stream.ExpectSamples(rows_used);

  // Second pass: the selected columns of the rows used, a block at a time.
  reader.Rewind();
  BeginProgressStage("identifying from the log (pass 2 of 2)");
  Eigen::MatrixXd block, X, U;
  Eigen::Index fed = 0;
  std::size_t next_gap = 0;
  for (;;) {
    const auto t0 = Clock::now();
    const bool more = fed < rows_used && reader.Next(&block);
    seconds_reading += std::chrono::duration<double>(Clock::now() - t0).count();
    if (!more) break;
    ReportProgress(static_cast<double>(fed) / static_cast<double>(std::max<Eigen::Index>(rows_used, 1)));
    const Eigen::Index rows = std::min(block.rows(), rows_used - fed);
    // The block's rows in pieces cut at the gaps, each gap ending a stretch of the stream.
    for (Eigen::Index at = 0; at < rows;) {
      while (next_gap < stretch_starts.size() && stretch_starts[next_gap] == fed + at) {
        stream.EndStretch();
        ++next_gap;
      }
      const Eigen::Index until =
          next_gap < stretch_starts.size() ? std::min(rows, stretch_starts[next_gap] - fed) : rows;
      X.resize(until - at, n);
      U.resize(until - at, k);
      for (Eigen::Index c = 0; c < n; ++c) X.col(c) = block.col(selected.state_columns[static_cast<size_t>(c)]).segment(at, until - at);
      for (Eigen::Index c = 0; c < k; ++c) U.col(c) = block.col(selected.input_columns[static_cast<size_t>(c)]).segment(at, until - at);
      stream.Append(X, U);
      at = until;
    }
    fed += rows;
  }
  if (fed != rows_used) {
    throw InputError(fmt::format("{}: {} rows on the second reading, {} on the first (changed while it was read?)",
                                 path, fed, rows_used));
  }
  const bool ok = stream.Finish(model, summary);
  summary->seconds_reading = seconds_reading;
  if (ok) {
    if (options.sg_window == 0) {
      summary->sg_automatic = true;
      summary->sg_selection = std::move(sg_choice);
    }
    // Units from the header, as the in-memory path records them (cli RecordExperiments).
    for (std::size_t c = 0; c < reader.units().size(); ++c)
      if (!reader.units()[c].empty()) summary->units.emplace_back(reader.names()[c], reader.units()[c]);
    RecordIdentification(resolved, *summary, model);
  }
  if (stats) {
    stats->file_bytes = reader.file_bytes();
    stats->blocks = scan.blocks;
    stats->passes = scan.passes + 1;
    stats->max_held_samples = stream.max_held_samples();
    stats->gaps = static_cast<Eigen::Index>(stretch_starts.size());
  }
  return ok;
}

}  // namespace mfdc
