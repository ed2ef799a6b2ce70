// Penalized regression on a paper agent's reduced problem: oscillator 1 of data/paper (500,001
// samples), library eq. (23) (13 terms), derivatives from the true dynamics, [Theta | Xdot]
// reduced once to its 15 x 15 triangular factor; then each optimizer on that factor, next to
// Algorithm 1 (StlsqReduced) on the same factor.
#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include "core/candidate_library.h"
#include "core/scenario.h"
#include "solvers/least_squares.h"
#include "solvers/penalized_regression.h"
#include "solvers/stlsq.h"

namespace {

struct ReducedAgent {
  Eigen::MatrixXd R;
  int p = 0;
  Eigen::Index rows = 0;
};

const ReducedAgent& PaperAgentFactor() {
  static const ReducedAgent agent = [] {
    const mfdc::Scenario sc = mfdc::Scenario::Load(std::string(MFDC_DATA_DIR) + "/paper/scenario.json");
    const Eigen::MatrixXd log = mfdc::SimulateAgent(sc, 0);
    const Eigen::Index m = std::min<Eigen::Index>(500001, log.rows());
    const Eigen::MatrixXd X = log.block(0, 1, m, 2), U = log.block(0, 3, m, 1);
    const auto lib = mfdc::CandidateLibrary::FromSpec("paper", {"x1", "x2"}, {"u"});
    const int p = lib.size();
    mfdc::StreamingQr qr(p + 2);
    const Eigen::Index b = 2048;
    Eigen::MatrixXd block(b, p + 2);
    for (Eigen::Index r = 0; r < m; r += b) {
      const Eigen::Index nb = std::min(b, m - r);
      lib.EvaluateRows(X, U, r, block.topRows(nb).leftCols(p));
      for (Eigen::Index i = 0; i < nb; ++i) {
        const double x[2] = {X(r + i, 0), X(r + i, 1)}, u = U(r + i, 0);
        double dx[2];
        sc.agents[0].dynamics.Evaluate(x, &u, dx);
        block(i, p) = dx[0];
        block(i, p + 1) = dx[1];
      }
      qr.AddRowsInPlace(block.topRows(nb));
    }
    return ReducedAgent{qr.R(), p, m};
  }();
  return agent;
}

// Arg: method (PenalizedMethod), solver (PenalizedSolver).
void BM_PenalizedPaperAgent(benchmark::State& state) {
  const auto& a = PaperAgentFactor();
  mfdc::PenalizedOptions o;
  o.method = static_cast<mfdc::PenalizedMethod>(state.range(0));
  o.solver = static_cast<mfdc::PenalizedSolver>(state.range(1));
  o.alpha = 1e-3;
  o.l1_ratio = 0.9;
  mfdc::PenalizedSummary summary;
  Eigen::MatrixXd gamma;
  for (auto _ : state) {
    if (!mfdc::PenalizedRegressionReduced(o, a.R, a.p, a.rows, &gamma, &summary)) state.SkipWithError(summary.message.c_str());
    benchmark::DoNotOptimize(gamma.data());
  }
  state.counters["active"] = static_cast<double>(summary.active_terms[0].size() + summary.active_terms[1].size());
  state.counters["kkt"] = summary.kkt_violation;
  state.counters["iterations"] = summary.iterations;
  state.counters["ceres_iterations"] = summary.smoothing_iterations;
  state.SetLabel(fmt::format("{}/{}", mfdc::NameOf(o.method), mfdc::NameOf(o.solver)));
}
BENCHMARK(BM_PenalizedPaperAgent)
    ->ArgsProduct({{0, 1, 2, 3}, {0, 1}})
    ->Unit(benchmark::kMicrosecond);

// A 20-point regularization path with the BIC pick.
void BM_PenalizedPathPaperAgent(benchmark::State& state) {
  const auto& a = PaperAgentFactor();
  mfdc::PenalizedOptions o;
  o.method = static_cast<mfdc::PenalizedMethod>(state.range(0));
  o.solver = static_cast<mfdc::PenalizedSolver>(state.range(1));
  mfdc::PenalizedPathSummary path;
  for (auto _ : state) {
    if (!mfdc::PenalizedPath(o, a.R, a.p, a.rows, 20, &path)) state.SkipWithError(path.message.c_str());
    benchmark::DoNotOptimize(path.best_gamma.data());
  }
  state.counters["best_active"] = path.points[static_cast<size_t>(path.best)].total_active;
  state.SetLabel(fmt::format("{}/{}", mfdc::NameOf(o.method), mfdc::NameOf(o.solver)));
}
BENCHMARK(BM_PenalizedPathPaperAgent)->ArgsProduct({{0, 3}, {0, 1}})->Unit(benchmark::kMillisecond);

// Algorithm 1 on the same factor.
void BM_StlsqReducedPaperAgent(benchmark::State& state) {
  const auto& a = PaperAgentFactor();
  mfdc::StlsqOptions o;
  mfdc::StlsqSummary summary;
  Eigen::MatrixXd gamma;
  for (auto _ : state) {
    if (!mfdc::StlsqReduced(o, a.R, a.p, a.rows, &gamma, &summary)) state.SkipWithError(summary.message.c_str());
    benchmark::DoNotOptimize(gamma.data());
  }
  state.counters["active"] = static_cast<double>((gamma.array() != 0).count());
}
BENCHMARK(BM_StlsqReducedPaperAgent)->Unit(benchmark::kMicrosecond);

}  // namespace
