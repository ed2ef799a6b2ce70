// Throughput of the CSV log reader on a typical measured log: 500,001 samples of t, x1, x2, u,
// every value written with 17 significant digits (as WriteCsvLog and most loggers write them).

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include "core/csv_log.h"

namespace {

const std::string& TypicalLog() {
  static const std::string text = [] {
    constexpr int kRows = 500001;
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

void BM_ParseCsvLog(benchmark::State& state) {
  const std::string& text = TypicalLog();
  for (auto _ : state) {
    mfdc::Log log = mfdc::ParseCsvLog(text, "bench.csv");
    benchmark::DoNotOptimize(log.values.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(text.size()));
  state.counters["rows"] = 500001;
  state.counters["bytes_per_row"] = static_cast<double>(text.size()) / 500002.0;
}
BENCHMARK(BM_ParseCsvLog)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace
