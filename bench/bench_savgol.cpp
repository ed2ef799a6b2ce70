// Savitzky-Golay filtering and central differences on a long signal: the interior convolution is
// the cost, so time per sample is reported.

#include <benchmark/benchmark.h>

#include <cmath>

#include "core/parallel_for.h"
#include "core/savitzky_golay.h"

namespace {

constexpr int kSamples = 500001;

Eigen::VectorXd Signal() {
  Eigen::VectorXd x(kSamples);
  for (int i = 0; i < kSamples; ++i) x[i] = std::sin(1e-3 * i) + 0.01 * std::cos(0.7 * i);
  return x;
}

void SetPerSampleCounter(benchmark::State& state) {
  state.SetItemsProcessed(state.iterations() * kSamples);
  // Shown as a time per sample (e.g. "571ps").
  state.counters["per_sample"] = benchmark::Counter(
      kSamples, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

// Arguments: window, order, derivative, threads (0: parallel_for's default).
void BM_SavitzkyGolayApply(benchmark::State& state) {
  mfdc::SetThreadCount(static_cast<int>(state.range(3)));
  const mfdc::SavitzkyGolayFilter filter(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)),
                                         static_cast<int>(state.range(2)));
  const Eigen::VectorXd x = Signal();
  Eigen::VectorXd y(kSamples);
  for (auto _ : state) {
    filter.Apply(x, 0.01, y);
    benchmark::DoNotOptimize(y.data());
    benchmark::ClobberMemory();
  }
  SetPerSampleCounter(state);
  mfdc::SetThreadCount(0);
}
BENCHMARK(BM_SavitzkyGolayApply)
    ->ArgNames({"window", "order", "deriv", "threads"})
    ->Args({11, 3, 0, 1})
    ->Args({11, 3, 1, 1})
    ->Args({257, 3, 0, 1})
    ->Args({513, 3, 0, 1})
    ->Args({1025, 3, 0, 1})
    ->Args({2001, 3, 0, 1})
    ->Args({2001, 3, 1, 1})
    ->Args({2001, 3, 0, 0})
    ->Args({4603, 3, 0, 1})
    ->UseRealTime()  // the threaded case would otherwise count the calling thread only
    ->Unit(benchmark::kMillisecond);

void BM_SavitzkyGolayConstruct(benchmark::State& state) {
  for (auto _ : state) {
    const mfdc::SavitzkyGolayFilter filter(static_cast<int>(state.range(0)), 3, 1);
    benchmark::DoNotOptimize(filter.CenterWeights().data());
  }
}
BENCHMARK(BM_SavitzkyGolayConstruct)->ArgName("window")->Arg(11)->Arg(2001)->Arg(4001)->Unit(benchmark::kMicrosecond);

void BM_CentralDifference(benchmark::State& state) {
  const Eigen::VectorXd x = Signal();
  Eigen::VectorXd y(kSamples);
  for (auto _ : state) {
    mfdc::CentralDifference(x, 0.01, y);
    benchmark::DoNotOptimize(y.data());
    benchmark::ClobberMemory();
  }
  SetPerSampleCounter(state);
}
BENCHMARK(BM_CentralDifference)->Unit(benchmark::kMillisecond);

}  // namespace
