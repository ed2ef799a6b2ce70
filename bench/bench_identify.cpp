// Identification benchmarks: one paper agent end to end from memory (500,001 samples, library
// eq. (23), SG window 11 + central differences + STLSQ), and its parts.
#include <benchmark/benchmark.h>

#include "core/candidate_library.h"
#include "core/savitzky_golay.h"
#include "core/scenario.h"
#include "solvers/least_squares.h"
#include "solvers/sindy.h"

namespace {

const mfdc::IdentificationData& PaperAgent() {
  static const mfdc::IdentificationData data = [] {
    const mfdc::Scenario sc = mfdc::Scenario::Load(std::string(MFDC_DATA_DIR) + "/paper/scenario.json");
    const Eigen::MatrixXd log = mfdc::SimulateAgent(sc, 0);
    const Eigen::Index m = 500001;
    return mfdc::IdentificationData{"osc1", sc.sample_time, log.block(0, 1, m, 2), log.block(0, 3, m, 1), {"x1", "x2"}, {"u"}};
  }();
  return data;
}

void BM_IdentifyPaperAgent(benchmark::State& state) {
  const auto& data = PaperAgent();
  mfdc::IdentifyOptions options;
  options.stlsq.backend = static_cast<mfdc::LeastSquaresBackend>(state.range(0));
  mfdc::IdentifySummary summary;
  for (auto _ : state) {
    mfdc::SparseModel model;
    if (!mfdc::Identify(options, data, &model, &summary)) state.SkipWithError(summary.message.c_str());
    benchmark::DoNotOptimize(model);
  }
  state.counters["smoothing_s"] = summary.seconds_smoothing;
  state.counters["library_qr_s"] = summary.seconds_library;
  state.counters["stlsq_s"] = summary.seconds_regression;
  state.SetLabel(std::string(mfdc::NameOf(options.stlsq.backend)));
  state.SetItemsProcessed(state.iterations() * data.X.rows());
}
BENCHMARK(BM_IdentifyPaperAgent)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_IdentifyPaperAgent)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(2);

// The reduction of [Theta | Xdot] (500,000 x 15) to its triangular factor, the dominant step.
void BM_StreamingQrPaperSize(benchmark::State& state) {
  const Eigen::Index m = 500000, c = 15, b = state.range(0);
  const Eigen::MatrixXd A = Eigen::MatrixXd::Random(m, c);
  Eigen::MatrixXd block(b, c);
  for (auto _ : state) {
    mfdc::StreamingQr qr(static_cast<int>(c));
    for (Eigen::Index r = 0; r < m; r += b) {
      const Eigen::Index nb = std::min(b, m - r);
      block.topRows(nb) = A.middleRows(r, nb);
      qr.AddRowsInPlace(block.topRows(nb));
    }
    benchmark::DoNotOptimize(qr.R().data());
  }
  // Householder QR of an m x c matrix: 2 m c^2 flops.
  state.counters["GFlops"] = benchmark::Counter(2.0 * m * c * c * state.iterations() / 1e9, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_StreamingQrPaperSize)->Arg(128)->Arg(512)->Arg(2048)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_PaperLibraryRows(benchmark::State& state) {
  const auto& data = PaperAgent();
  const auto lib = mfdc::CandidateLibrary::FromSpec("paper", data.states, data.inputs);
  Eigen::MatrixXd block(512, lib.size());
  for (auto _ : state) {
    for (Eigen::Index r = 0; r + 512 <= data.X.rows(); r += 512) lib.EvaluateRows(data.X, data.U, r, block);
    benchmark::DoNotOptimize(block.data());
  }
  state.SetItemsProcessed(state.iterations() * data.X.rows());
}
BENCHMARK(BM_PaperLibraryRows)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_LibraryDenseVsSparse(benchmark::State& state) {
  const auto& data = PaperAgent();
  const auto lib = mfdc::CandidateLibrary::FromSpec("paper", data.states, data.inputs);
  for (auto _ : state) {
    if (state.range(0) == 0) {
      benchmark::DoNotOptimize(lib.EvaluateDense(data.X, data.U).data());
    } else {
      benchmark::DoNotOptimize(lib.EvaluateSparse(data.X, data.U).nonZeros());
    }
  }
  state.SetLabel(state.range(0) == 0 ? "dense" : "sparse");
}
BENCHMARK(BM_LibraryDenseVsSparse)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
