#include "core/progress.h"

#include <algorithm>
#include <atomic>
#include <mutex>

namespace mfdc {

namespace {
std::mutex stage_mutex;
std::string stage_name;                           // guarded by stage_mutex
std::atomic<unsigned long long> stage_serial{0};  // bumped under stage_mutex
std::atomic<double> stage_fraction{-1.0};
}  // namespace

void BeginProgressStage(std::string_view stage) {
  const std::lock_guard<std::mutex> lock(stage_mutex);
  stage_name.assign(stage);
  stage_fraction.store(-1.0, std::memory_order_relaxed);
  stage_serial.fetch_add(1, std::memory_order_relaxed);
}

void ReportProgress(double fraction) {
  stage_fraction.store(fraction < 0 ? -1.0 : std::min(fraction, 1.0), std::memory_order_relaxed);
}

ProgressSnapshot CurrentProgress() {
  ProgressSnapshot s;
  {
    const std::lock_guard<std::mutex> lock(stage_mutex);
    s.stage = stage_name;
    s.stage_serial = stage_serial.load(std::memory_order_relaxed);
  }
  s.fraction = stage_fraction.load(std::memory_order_relaxed);
  return s;
}

}  // namespace mfdc
