// Riccati and (16)-LMI solve times. Baseline for the paper oscillator: scipy 1.10's
// solve_continuous_are takes about 214 us per call on the reference machine. Also the dense
// eigenvalues of the closed-loop check (LAPACK against Eigen).

#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "solvers/dense_eigenvalues.h"
#include "solvers/lmi.h"
#include "solvers/riccati.h"

namespace {

using Eigen::MatrixXd;

void SolveOrSkip(benchmark::State& state, const MatrixXd& A, const MatrixXd& B, const MatrixXd& Q, const MatrixXd& R) {
  const mfdc::RiccatiOptions options;
  MatrixXd P;
  mfdc::RiccatiSummary summary;
  for (auto _ : state) {
    const bool ok = mfdc::SolveContinuousRiccati(options, A, B, Q, R, &P, &summary);
    if (!ok) {
      state.SkipWithError(summary.message.c_str());
      break;
    }
    benchmark::DoNotOptimize(P.data());
  }
  state.counters["refinement_steps"] = summary.refinement_steps;
  state.counters["relative_residual"] = summary.relative_residual;
}

void BM_RiccatiDoubleIntegrator(benchmark::State& state) {
  MatrixXd A(2, 2), B(2, 1);
  A << 0, 1, 0, 0;
  B << 0, 1;
  SolveOrSkip(state, A, B, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1));
}
BENCHMARK(BM_RiccatiDoubleIntegrator)->Unit(benchmark::kMicrosecond);

// Oscillator (20) of the paper with Q = I, R = 1 (the scipy baseline case).
void BM_RiccatiPaperOscillator(benchmark::State& state) {
  MatrixXd A(2, 2), B(2, 1);
  A << -0.1, 2, -2, -0.1;
  B << 1, 0;
  SolveOrSkip(state, A, B, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1));
}
BENCHMARK(BM_RiccatiPaperOscillator)->Unit(benchmark::kMicrosecond);

void BM_RiccatiRandom(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  std::mt19937 rng(11);
  std::normal_distribution<double> normal;
  // Spectral radius about 1 and one input per five states keep P well conditioned.
  const int k = std::max(2, n / 5);
  MatrixXd A(n, n), B(n, k);
  for (double* p = A.data(); p != A.data() + A.size(); ++p) *p = normal(rng) / std::sqrt(double(n));
  for (double* p = B.data(); p != B.data() + B.size(); ++p) *p = normal(rng);
  SolveOrSkip(state, A, B, MatrixXd::Identity(n, n), MatrixXd::Identity(k, k));
}
BENCHMARK(BM_RiccatiRandom)->Arg(10)->Arg(50)->Unit(benchmark::kMicrosecond);

// Both SDPs of condition (16) for the paper's three oscillators (20)-(22), B = [1 0]^T.
void BM_Paper16LmiOscillators(benchmark::State& state) {
  MatrixXd A1(2, 2), A2(2, 2), A3(2, 2), B(2, 1);
  A1 << -0.1, 2, -2, -0.1;
  A2 << -0.2, 3, -2, -0.41;
  A3 << -0.15, 1, -1, -0.21;
  B << 1, 0;
  const std::vector<MatrixXd> agents{A1, A2, A3};
  const mfdc::Paper16Options options;
  for (auto _ : state) {
    const mfdc::Paper16Summary result = mfdc::SolvePaper16Lmi(options, agents, B, 1.0, 0.5);
    if (!result.feasible) {
      state.SkipWithError(result.message.c_str());
      break;
    }
    benchmark::DoNotOptimize(result.margin);
  }
}
BENCHMARK(BM_Paper16LmiOscillators)->Unit(benchmark::kMillisecond);

}  // namespace

namespace {
// All eigenvalues of a dense n x n matrix, the closed-loop check of small networks
// (graphs/consensus_design.h): LAPACK dgeev (arg 0, solvers/dense_eigenvalues.h) against Eigen's
// EigenSolver (arg 1), which the check used before.
void BM_DenseEigenvalues(benchmark::State& state) {
  const bool eigen = state.range(0) == 1;
  const Eigen::Index n = state.range(1);
  const Eigen::MatrixXd A = Eigen::MatrixXd::Random(n, n);
  for (auto _ : state) {
    if (eigen) {
      Eigen::EigenSolver<Eigen::MatrixXd> es(A, false);
      benchmark::DoNotOptimize(es.eigenvalues().data());
    } else {
      const Eigen::VectorXcd lambda = mfdc::DenseEigenvalues(A);
      benchmark::DoNotOptimize(lambda.data());
    }
  }
}
BENCHMARK(BM_DenseEigenvalues)
    ->Args({0, 800})->Args({0, 1600})->Args({0, 2400})->Args({1, 800})->Args({1, 1600})
    ->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);
}  // namespace
