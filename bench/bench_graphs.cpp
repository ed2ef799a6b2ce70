// Graph generation and Laplacian spectra at scale: Watts-Strogatz (k = 6, p = 0.1) generation and
// its lambda_2 / lambda_max (matrix-free Lanczos) at N = 1e4, 1e5, 1e6; Erdos-Renyi (mean degree
// 6) and Barabasi-Albert (m = 3) generation at the same sizes.

#include <benchmark/benchmark.h>

#include "graphs/graph_generators.h"
#include "graphs/laplacian_spectrum.h"

namespace {

void BM_WattsStrogatzGenerate(benchmark::State& state) {
  const Eigen::Index n = state.range(0);
  for (auto _ : state) {
    mfdc::Graph g = mfdc::WattsStrogatzGraph(n, 6, 0.1, 42);
    benchmark::DoNotOptimize(g);
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_WattsStrogatzGenerate)
    ->Arg(10'000)
    ->Arg(100'000)
    ->Arg(1'000'000)
    ->Unit(benchmark::kMillisecond);

void BM_ErdosRenyiGenerate(benchmark::State& state) {
  const Eigen::Index n = state.range(0);
  for (auto _ : state) {
    mfdc::Graph g = mfdc::ErdosRenyiGraph(n, 6.0 / static_cast<double>(n - 1), 42);
    benchmark::DoNotOptimize(g);
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_ErdosRenyiGenerate)
    ->Arg(10'000)
    ->Arg(100'000)
    ->Arg(1'000'000)
    ->Unit(benchmark::kMillisecond);

void BM_BarabasiAlbertGenerate(benchmark::State& state) {
  const Eigen::Index n = state.range(0);
  for (auto _ : state) {
    mfdc::Graph g = mfdc::BarabasiAlbertGraph(n, 3, 42);
    benchmark::DoNotOptimize(g);
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_BarabasiAlbertGenerate)
    ->Arg(10'000)
    ->Arg(100'000)
    ->Arg(1'000'000)
    ->Unit(benchmark::kMillisecond);

void BM_WattsStrogatzSpectrum(benchmark::State& state) {
  const Eigen::Index n = state.range(0);
  const mfdc::Graph g = mfdc::WattsStrogatzGraph(n, 6, 0.1, 42);
  mfdc::LaplacianSpectrum s;
  for (auto _ : state) {
    s = mfdc::ComputeLaplacianSpectrum(g);
    benchmark::DoNotOptimize(s);  // the whole struct: a lone double through "+m,r" came out garbled
  }
  state.SetLabel(s.message);
  state.counters["lambda_2"] = s.lambda_2;
  state.counters["lambda_max"] = s.lambda_max;
  state.counters["operator_products"] = static_cast<double>(s.lanczos_operations);
}
BENCHMARK(BM_WattsStrogatzSpectrum)
    ->Arg(10'000)
    ->Arg(100'000)
    ->Arg(1'000'000)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);

}  // namespace
