#pragma once
// Identification of a CSV log larger than memory (a 20 kHz log of one hour is 72 million rows),
// or of several such logs of one agent: each log is read twice in blocks through a bounded
// buffer and never held. The first pass runs
// every check ReadCsvLog runs and learns what the pipeline needs before its first row: the sample
// time h (from the first and last times), the rows under --t-end, and each input's largest
// magnitude over them (the input-jump floor of FindInputJumps uses it). The second pass feeds the
// rows to IdentificationStream (solvers/sindy.h), the same implementation Identify runs from
// memory, so the model is the in-memory one up to the order in which the rows are folded into the
// QR factor (agreement to about 1e-13 on the paper's data). Peak memory: a block of text and its
// values, the samples of the window margins, and the (p + n)^2 factor, whatever the log's length.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "core/csv_block_reader.h"
#include "core/csv_log.h"
#include "core/sparse_model.h"
#include "solvers/sindy.h"

namespace mfdc {

/// The columns and rows of a log to identify: SelectIdentificationData's arguments.
struct LogSelection {
  std::vector<std::string> states, inputs;  // empty: the defaults of SelectIdentificationColumns
  bool default_inputs = true;
  double t_end = 0;  // WithinTimeEnd
};

/// How a streamed identification went, beyond IdentifySummary.
struct StreamingStats {
  std::uint64_t file_bytes = 0;
  Eigen::Index blocks = 0;            // blocks of the first pass
  int passes = 0;                     // reads of the file: 2, more when the median step needed them
  Eigen::Index max_held_samples = 0;  // IdentificationStream::max_held_samples
  Eigen::Index gaps = 0;              // gaps in the time of the rows used (CsvReadOptions::irregular_time)
  Eigen::Index logs = 0;              // logs read
  Eigen::Index stretches = 0;         // runs of rows without a gap or a new log (0 when refused)
  IdentificationColumns columns;      // the roles of the log's columns
};

/// Identify(options, SelectIdentificationData(ReadCsvLog(path, csv), selection...)) without
/// holding the log: the same checks in the same order, refused with the same messages (the log's
/// errors with file:line:column, then the columns, then the data), and the same model to rounding.
/// Needs the reduced backend (the others hold the whole library: InputError naming StlsqOptions::backend) and
/// a regular file (read twice). With csv.irregular_time, gaps in the time cut the log into
/// stretches as in memory; jitter is refused (resampling it needs the whole log).
///
/// Several logs of one agent are fitted as one model, as GatherExperimentLogs fits them: the
/// roles are chosen on the first, every later log is checked against it (CheckSameAgentLog, and
/// its sample time within csv.time_step_tolerance of the first's, as one stream has one h), the
/// t_end cut applies to each, each log (as each gap) ends a stretch of the stream, and the
/// Savitzky-Golay choice sees the first 2^19 rows over the logs in order.
bool IdentifyCsvLogStreaming(const IdentifyOptions& options, const std::vector<std::string>& paths,
                             const CsvReadOptions& csv, const LogSelection& selection, const CsvBlockOptions& blocks,
                             SparseModel* model, IdentifySummary* summary, StreamingStats* stats = nullptr);

/// One log.
inline bool IdentifyCsvLogStreaming(const IdentifyOptions& options, const std::string& path, const CsvReadOptions& csv,
                                    const LogSelection& selection, const CsvBlockOptions& blocks, SparseModel* model,
                                    IdentifySummary* summary, StreamingStats* stats = nullptr) {
  return IdentifyCsvLogStreaming(options, std::vector<std::string>{path}, csv, selection, blocks, model, summary, stats);
}

}  // namespace mfdc
