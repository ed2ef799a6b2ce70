#include "cli/progress_line.h"

#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <thread>

#include "core/echo.h"
#include "core/progress.h"

namespace mfdc::cli {

namespace {
constexpr auto kQuietPeriod = std::chrono::seconds(2);  // runs shorter than this show nothing
constexpr auto kRedraw = std::chrono::milliseconds(200);
}  // namespace

struct ProgressLine::State {
  std::string command;
  std::mutex mutex;
  std::condition_variable wake;
  bool stop = false;
  bool drawn = false;
  std::thread thread;

  void Run() {
    const auto start = std::chrono::steady_clock::now();
    std::unique_lock<std::mutex> lock(mutex);
    if (wake.wait_for(lock, kQuietPeriod, [&] { return stop; })) return;
    while (!stop) {
      const ProgressSnapshot p = CurrentProgress();
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::string line = fmt::format("mfdc {}: {}", command, p.stage.empty() ? std::string("working") : Echo(p.stage, 70));
      if (p.fraction >= 0) line += fmt::format(" {:3.0f}%", 100 * p.fraction);
      line += fmt::format(" {:.0f} s", seconds);
      // Erase the line, draw, and return to its start: the next draw, or whatever the command
      // prints meanwhile, starts at column 0.
      std::fprintf(stderr, "\r\033[K%s\r", line.c_str());
      std::fflush(stderr);
      drawn = true;
      wake.wait_for(lock, kRedraw, [&] { return stop; });
    }
  }
};

bool ProgressLine::TerminalWantsProgress() {
  if (isatty(STDERR_FILENO) == 0) return false;
  const char* term = std::getenv("TERM");
  if (term != nullptr && std::strcmp(term, "dumb") == 0) return false;
  return std::getenv("MFDC_QUIET") == nullptr;
}

ProgressLine::ProgressLine(std::string command, bool enabled) {
  if (!enabled || !TerminalWantsProgress()) return;
  s_ = std::make_unique<State>();
  s_->command = std::move(command);
  s_->thread = std::thread([state = s_.get()] { state->Run(); });
}

ProgressLine::~ProgressLine() {
  if (!s_) return;
  {
    const std::lock_guard<std::mutex> lock(s_->mutex);
    s_->stop = true;
  }
  s_->wake.notify_all();
  s_->thread.join();
  if (s_->drawn) {
    std::fprintf(stderr, "\r\033[K");
    std::fflush(stderr);
  }
}

}  // namespace mfdc::cli
