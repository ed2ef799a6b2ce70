#pragma once
// How far the current long task is, for the progress line the command line shows on a terminal
// (cli/progress_line.h). The library only reports; it never prints. Reports are cheap (a relaxed
// atomic store for the fraction, a short lock for a new stage name) and safe from any thread, but
// meant for coarse events: a block of a log, a refinement iteration, a batch file.

#include <atomic>
#include <cstdint>
#include <string>
#include <string_view>

namespace mfdc {

/// Starts a stage of the work ("reading", "smoothing", "refinement", ...); its fraction becomes
/// unknown until ReportProgress says otherwise.
void BeginProgressStage(std::string_view stage);

/// The done fraction of the current stage, in [0, 1] (clamped); negative: unknown.
void ReportProgress(double fraction);

/// A stage of `total` like items (agents, files) done in any order, from any thread: each Done()
/// reports the fraction done.
class ProgressCounter {
 public:
  ProgressCounter(std::string_view stage, std::int64_t total) : total_(total) { BeginProgressStage(stage); }
  void Done() {
    const std::int64_t done = done_.fetch_add(1, std::memory_order_relaxed) + 1;
    if (total_ > 0) ReportProgress(static_cast<double>(done) / static_cast<double>(total_));
  }

 private:
  std::int64_t total_;
  std::atomic<std::int64_t> done_{0};
};

/// The last stage and fraction reported, and a counter that changes with every new stage.
struct ProgressSnapshot {
  std::string stage;
  double fraction = -1;
  unsigned long long stage_serial = 0;
};
ProgressSnapshot CurrentProgress();

}  // namespace mfdc
