// Throughput of identification reading a log in blocks (IdentifyCsvLogStreaming: two passes
// over the file through a bounded buffer) against reading it whole (ReadCsvLog + Identify), on
// one paper agent's simulated log of 1,000,001 samples (50 s at h = 5e-5, about 78 MB) written
// to a temporary file once.

#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "core/csv_log.h"
#include "core/scenario.h"
#include "solvers/sindy.h"
#include "solvers/streaming_identify.h"

namespace {

// The log file, written on first use and removed at exit.
class PaperLogFile {
 public:
  PaperLogFile() {
    path_ = (std::filesystem::temp_directory_path() / ("mfdc_bench_stream_" + std::to_string(::getpid()) + ".csv")).string();
    const mfdc::Scenario sc = mfdc::Scenario::Load(std::string(MFDC_DATA_DIR) + "/paper/scenario.json");
    mfdc::WriteCsvLog(path_, mfdc::AgentLogColumns(sc.agents[0]), mfdc::SimulateAgent(sc, 0));
    bytes_ = std::filesystem::file_size(path_);
  }
  ~PaperLogFile() {
    std::error_code ec;
    std::filesystem::remove(path_, ec);
  }
  const std::string& path() const { return path_; }
  std::uintmax_t bytes() const { return bytes_; }

 private:
  std::string path_;
  std::uintmax_t bytes_ = 0;
};

const PaperLogFile& LogFile() {
  static const PaperLogFile file;
  return file;
}

void Report(benchmark::State& state, const mfdc::IdentifySummary& summary) {
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * LogFile().bytes()));
  state.SetItemsProcessed(state.iterations() * summary.samples);  // rows
  state.counters["reading_s"] = summary.seconds_reading;
}

// Arg: block size in MiB.
void BM_IdentifyStreamingFromFile(benchmark::State& state) {
  const auto& file = LogFile();
  mfdc::CsvBlockOptions blocks;
  blocks.block_bytes = static_cast<std::size_t>(state.range(0)) << 20;
  mfdc::IdentifySummary summary;
  mfdc::StreamingStats stats;
  for (auto _ : state) {
    mfdc::SparseModel model;
    if (!mfdc::IdentifyCsvLogStreaming({}, file.path(), {}, {}, blocks, &model, &summary, &stats)) {
      state.SkipWithError(summary.message.c_str());
    }
    benchmark::DoNotOptimize(model);
  }
  Report(state, summary);
  state.counters["blocks"] = static_cast<double>(stats.blocks);
  state.counters["held_samples"] = static_cast<double>(stats.max_held_samples);
}
BENCHMARK(BM_IdentifyStreamingFromFile)->Arg(1)->Arg(2)->Arg(8)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_IdentifyInMemoryFromFile(benchmark::State& state) {
  const auto& file = LogFile();
  mfdc::IdentifySummary summary;
  for (auto _ : state) {
    const mfdc::Log log = mfdc::ReadCsvLog(file.path());
    const mfdc::IdentificationData data = mfdc::SelectIdentificationData(log, {}, {});
    mfdc::SparseModel model;
    if (!mfdc::Identify({}, data, &model, &summary)) state.SkipWithError(summary.message.c_str());
    benchmark::DoNotOptimize(model);
  }
  Report(state, summary);
}
BENCHMARK(BM_IdentifyInMemoryFromFile)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
