#pragma once
// The progress line of a long run on a terminal: after two seconds, "mfdc <command>: <stage>
// [45%] 12 s" on stderr, redrawn in place five times a second from what the work reports
// (core/progress.h), erased when the run ends. Nothing at all when stderr is not a terminal,
// TERM is "dumb", or the user asked for quiet (--quiet, or MFDC_QUIET set in the environment).

#include <memory>
#include <string>

namespace mfdc::cli {

class ProgressLine {
 public:
  /// Shows progress for `command` when `enabled` and stderr is a terminal.
  ProgressLine(std::string command, bool enabled);
  ~ProgressLine();  // stops the redraws and erases the line
  ProgressLine(const ProgressLine&) = delete;
  ProgressLine& operator=(const ProgressLine&) = delete;

  /// Whether progress lines are shown at all in this process (terminal, TERM, MFDC_QUIET).
  static bool TerminalWantsProgress();

 private:
  struct State;
  std::unique_ptr<State> s_;
};

}  // namespace mfdc::cli
