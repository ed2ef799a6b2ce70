// One sweep of the joint network regression (solvers/joint_regression.h): the stacked compressed
// system of N agents assembled and solved, by SuiteSparseQR and by a dense Householder QR of the
// same matrix, on the shape network-identify makes with --candidates knn:K --symmetric (K = 20 but
// for the smallest networks): per agent 26 own unknowns (13 library terms x 2 equations) and K
// weights, each shared with the neighbour at the other end; every block a dense (26 + K + 1)^2
// triangular factor.
#include <benchmark/benchmark.h>

#include <random>

#include "solvers/joint_regression.h"

namespace {

struct JointShape {
  std::vector<mfdc::JointBlock> blocks;
  Eigen::Index unknowns = 0;
};

JointShape MakeShape(Eigen::Index N, int K) {
  constexpr int kOwn = 26;
  JointShape s;
  std::mt19937 rng(1);
  std::normal_distribution<double> normal;
  const Eigen::Index weights_begin = N * kOwn;
  // Undirected pair (i, i + d), d = 1..K/2 (cyclic), numbered i * K/2 + d - 1.
  const int half = K / 2;
  auto pair_unknown = [&](Eigen::Index i, int d) { return weights_begin + i * half + d - 1; };
  s.unknowns = weights_begin + N * half;
  for (Eigen::Index i = 0; i < N; ++i) {
    mfdc::JointBlock b;
    for (int k = 0; k < kOwn; ++k) b.columns.push_back(i * kOwn + k);
    for (int d = 1; d <= half; ++d) {
      b.columns.push_back(pair_unknown(i, d));                   // edge i <-> i + d
      b.columns.push_back(pair_unknown(((i - d) % N + N) % N, d));  // edge i - d <-> i
    }
    const auto c = static_cast<Eigen::Index>(b.columns.size());
    b.R = Eigen::MatrixXd::Zero(c + 1, c + 1);
    for (Eigen::Index col = 0; col <= c; ++col)
      for (Eigen::Index row = 0; row <= col; ++row) b.R(row, col) = normal(rng) + (row == col ? 10.0 : 0.0);
    b.rows = 4000;
    s.blocks.push_back(std::move(b));
  }
  return s;
}

void Sweep(benchmark::State& state, mfdc::JointSolver solver) {
  const Eigen::Index N = state.range(0);
  const JointShape shape = MakeShape(N, static_cast<int>(state.range(1)));
  Eigen::SparseMatrix<double> A;
  Eigen::VectorXd b;
  for (auto _ : state) {
    mfdc::AssembleJointSystem(shape.blocks, shape.unknowns, {}, &A, &b);
    Eigen::Index rank = 0;
    const Eigen::VectorXd x = mfdc::SolveJointLeastSquares(solver, A, b, &rank);
    benchmark::DoNotOptimize(x.data());
    if (rank != shape.unknowns) state.SkipWithError("rank deficient");
  }
  state.counters["agents"] = static_cast<double>(N);
  state.counters["K"] = static_cast<double>(state.range(1));
  state.counters["unknowns"] = static_cast<double>(shape.unknowns);
  state.counters["rows"] = static_cast<double>(A.rows());
  state.counters["nonzeros"] = static_cast<double>(A.nonZeros());
}

void BM_JointSweepSparseQr(benchmark::State& state) { Sweep(state, mfdc::JointSolver::kSparseQr); }
void BM_JointSweepDenseQr(benchmark::State& state) { Sweep(state, mfdc::JointSolver::kDenseQr); }

}  // namespace

BENCHMARK(BM_JointSweepSparseQr)
    ->Args({5, 4})->Args({10, 8})->Args({25, 20})->Args({50, 20})->Args({100, 20})->Args({1000, 20})->Args({10000, 20})
    ->Unit(benchmark::kMillisecond)->UseRealTime();
// Dense: the matrix is (26 + K) N x (26 + K/2) N doubles (N = 100: 130 MB), the work grows as N^3.
BENCHMARK(BM_JointSweepDenseQr)
    ->Args({5, 4})->Args({10, 8})->Args({25, 20})->Args({50, 20})->Args({100, 20})
    ->Unit(benchmark::kMillisecond)->UseRealTime();
