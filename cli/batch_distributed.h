#pragma once
// mfdc batch over MPI ranks (`mpirun -n P mfdc batch ...`; only built with MPI, MFDC_HAVE_MPI).
//
// Rank 0 lists the folder and gives the list, with each log's size, to every rank, so all ranks
// agree even if the folder changes meanwhile. The logs are split over the ranks by size
// (SplitByWeight, distributed/work_split.h: largest first, each to the least loaded rank); each
// rank identifies its share with RunBatch (--jobs threads per rank) and writes its models into the
// output folder (atomically; the folder is assumed shared by all ranks). The results are gathered
// on rank 0, which writes the one summary in the order of the list, as a single process does.
//
// Every function here is collective: every rank calls it, in the same order.

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "cli/batch.h"

namespace mfdc::cli {

/// The logs of a batch as rank 0 listed them.
struct BatchWork {
  std::vector<std::string> logs;
  /// Each log's size in bytes when it was listed (0 when it could not be read), the split's weight.
  std::vector<std::uint64_t> bytes;
};

/// Calls `list` on rank 0 only and returns its logs, with their sizes as rank 0 sees them, on
/// every rank. When `list` throws on rank 0 the exception propagates there (its message is the
/// run's one message) and every other rank gets std::nullopt, to exit with code 1 silently.
std::optional<BatchWork> ShareBatchWork(const std::function<std::vector<std::string>()>& list);

/// Identifies work.logs over the ranks (see the top of this file). Returns on rank 0 one result
/// per log in the order of work.logs, as RunBatch(work.logs, ...) would; on the other ranks an
/// empty vector. `progress` is called on rank 0 only: as its own logs finish, then, once the
/// results are gathered, for the other ranks' logs in list order (`done` counts over all logs).
/// The options must have passed CheckBatch(work.logs, options) on rank 0. A rank whose RunBatch
/// throws records the error as the result of each of its logs; no rank is left waiting.
std::vector<BatchLogResult> RunBatchOverRanks(const BatchWork& work, const BatchOptions& options,
                                              const BatchProgress& progress = {});

/// Rank 0's `code` on every rank (the batch's exit code, the same on all ranks).
int ShareExitCode(int code);

}  // namespace mfdc::cli
