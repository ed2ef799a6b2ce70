// Throughput of the CSV log reader on a typical measured log: 500,001 samples of t, x1, x2, u,
// every value written with 17 significant digits (as WriteCsvLog and most loggers write them).
// Parsing from memory on one and two threads, and reading the same log from a file (mapped).

#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "core/csv_log.h"
#include "core/parallel_for.h"

namespace {

constexpr int kRows = 500001;

const std::string& TypicalLog() {
  static const std::string text = [] {
    constexpr double kStep = 1e-3;
    std::mt19937_64 rng(7);
    std::normal_distribution<double> noise(0.0, 1.0);
    std::string out = "t,x1,x2,u\n";
    out.reserve(static_cast<std::size_t>(kRows) * 90);
    char line[160];
    for (int k = 0; k < kRows; ++k) {
      const double t = kStep * k;
      const double x1 = std::sin(3.0 * t) + 1e-3 * noise(rng);
      const double x2 = 3.0 * std::cos(3.0 * t) * 1e-2 + 1e-5 * noise(rng);
      const double u = 1e-4 * noise(rng);  // small inputs print in scientific notation
      const int n = std::snprintf(line, sizeof line, "%.17g,%.17g,%.17g,%.17g\n", t, x1, x2, u);
      out.append(line, static_cast<std::size_t>(n));
    }
    return out;
  }();
  return text;
}

// The typical log written once to the temporary folder, removed at exit.
class TypicalLogFile {
 public:
  TypicalLogFile()
      : path_((std::filesystem::temp_directory_path() / ("mfdc_bench_csv_" + std::to_string(::getpid()) + ".csv"))
                  .string()) {
    std::ofstream out(path_, std::ios::binary);
    out << TypicalLog();
  }
  ~TypicalLogFile() {
    std::error_code ec;
    std::filesystem::remove(path_, ec);
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

const std::string& TypicalLogPath() {
  static const TypicalLogFile file;
  return file.path();
}

void SetCounters(benchmark::State& state, std::size_t bytes) {
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(bytes));
  state.counters["rows"] = kRows;
  state.counters["bytes_per_row"] = static_cast<double>(bytes) / (kRows + 1.0);
}

// state.range(0) threads; the default is restored after. Rates are per wall-clock second; the CPU
// column is that of the whole process (all threads), so on a loaded machine CPU / threads is the
// time an idle machine would take.
void BM_ParseCsvLog(benchmark::State& state) {
  const std::string& text = TypicalLog();
  mfdc::SetThreadCount(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    mfdc::Log log = mfdc::ParseCsvLog(text, "bench.csv");
    benchmark::DoNotOptimize(log.values.data());
    benchmark::ClobberMemory();
  }
  mfdc::SetThreadCount(0);
  SetCounters(state, text.size());
}
BENCHMARK(BM_ParseCsvLog)->ArgName("threads")->Arg(1)->Arg(2)->MeasureProcessCPUTime()->UseRealTime()->Unit(benchmark::kMillisecond)->MinTime(2.0);

// From the file (in the page cache after the first iteration), as `mfdc identify` reads a log.
void BM_ReadCsvLog(benchmark::State& state) {
  const std::string& path = TypicalLogPath();
  mfdc::SetThreadCount(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    mfdc::Log log = mfdc::ReadCsvLog(path);
    benchmark::DoNotOptimize(log.values.data());
    benchmark::ClobberMemory();
  }
  mfdc::SetThreadCount(0);
  SetCounters(state, TypicalLog().size());
}
BENCHMARK(BM_ReadCsvLog)->ArgName("threads")->Arg(1)->Arg(2)->MeasureProcessCPUTime()->UseRealTime()->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace
