// The network step at scale, next to the memory bandwidth that bounds it.
//
//   BM_Triad/threads       STREAM-like triad a = b + s c on three 128 MiB arrays: the machine's
//                          sustainable bandwidth (bytes counted STREAM's way, 24 per element).
//   BM_PassStreams/N       the RK4 pass's streams alone (80 bytes an agent), no graph: what its
//                          bytes can move.
//   BM_NetworkRk4Step/N    one fixed RK4 step of N heterogeneous oscillators (A_i = paper
//                          oscillator 1 with each entry scaled by 1 + 0.3 U(-1, 1), B = [1 0]^T,
//                          common gain K = [0.5 0.2]) on a Watts-Strogatz graph (k = 6, p = 0.1):
//                          the scipy.sparse baseline's system. Counters: ns per state-step, the
//                          bytes the fused formulation must move per step (model_bytes, see
//                          graphs/linear_network.h) and, from 10^5 agents on, the triad's
//                          bandwidth measured between the runs (triad_bytes_per_second), so
//                          scripts/bench can set the time against the bandwidth of the same
//                          minutes.
//   BM_RingLatticeRk4Step/N   the same step on the ring lattice (p = 0, no far entries): with
//                          BM_NetworkRk4Step, what the rewired tenth of the entries costs.
//   BM_NetworkDp45         30 s of the N = 1e6 network, Dormand-Prince 5(4), rtol 1e-6, atol 1e-9.
//   BM_NetworkTaylor       the same 30 s with the adaptive Taylor series (core/taylor_integrator.h).
//   BM_NetworkFinalStateError   both final states against Dormand-Prince at rtol 1e-10.
//   BM_NetworkEvaluation   one right-hand side of 10^6 agents, on the ring lattice or the small
//                          world, with the graph read by rows or in the near/far layout.
//   BM_NeighbourGather/k   the row layout's neighbour sums alone: of x_j (k = 0) or of z_j = K x_j
//                          (k = 1), the latency-bound gathers that the near/far layout avoids.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

#include "core/large_buffer.h"
#include "core/parallel_for.h"
#include "core/simd.h"
#include "core/scenario.h"
#include "graphs/graph_generators.h"
#include "graphs/linear_network.h"
#include "graphs/network_simulation.h"

namespace {

// The triad a = b + 3 c on three arrays of 2^24 values (128 MiB each), first touched by the
// threads that run it.
struct Triad {
  static constexpr std::int64_t kSize = std::int64_t{1} << 24, kChunk = 1 << 16;
  mfdc::LargeBuffer a{kSize}, b{kSize}, c{kSize};
  Triad() {
    mfdc::parallel_for(0, kSize / kChunk, [&](std::int64_t k) {
      for (std::int64_t i = k * kChunk; i < (k + 1) * kChunk; ++i) a[i] = 0, b[i] = 1, c[i] = 2;
    });
  }
  void Run() {
    mfdc::parallel_for(0, kSize / kChunk, [&](std::int64_t k) {
      double* pa = a.data();
      const double* pb = b.data();
      const double* pc = c.data();
      for (std::int64_t i = k * kChunk; i < (k + 1) * kChunk; ++i) pa[i] = pb[i] + 3.0 * pc[i];
    });
    benchmark::ClobberMemory();
  }
  static constexpr double kBytes = 24.0 * kSize;  // STREAM's count
};

void BM_Triad(benchmark::State& state) {
  mfdc::SetThreadCount(static_cast<int>(state.range(0)));
  Triad triad;
  for (auto _ : state) triad.Run();
  state.SetBytesProcessed(static_cast<std::int64_t>(static_cast<double>(state.iterations()) * Triad::kBytes));
  mfdc::SetThreadCount(0);
}
BENCHMARK(BM_Triad)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// The RK4 pass's streams alone, N = state.range(0) agents: A_i (32 bytes an agent), y and the
// input read, the output written (80 bytes an agent, counted as the triad counts), w_out = y +
// h A_i w_in with no stencil and no far part, input and output changing places each pass. What
// a pass of these bytes can move here: at 10^6 agents part of its 80 MB stays in the last-level
// cache, at 10^7 none does (bench/results/HISTORY.md).
void BM_PassStreams(benchmark::State& state) {
  const std::int64_t N = state.range(0), kChunk = 1 << 14;
  mfdc::LargeBuffer A = mfdc::LargeBuffer::Filled(static_cast<size_t>(4 * N), 0.5);
  mfdc::LargeBuffer y = mfdc::LargeBuffer::Filled(static_cast<size_t>(2 * N), 1.0);
  mfdc::LargeBuffer u = mfdc::LargeBuffer::Filled(static_cast<size_t>(2 * N), 2.0, 1);
  mfdc::LargeBuffer v = mfdc::LargeBuffer::Filled(static_cast<size_t>(2 * N), 0.0, 2);
  double* in = u.data();
  double* out = v.data();
  for (auto _ : state) {
    mfdc::parallel_for(0, (N + kChunk - 1) / kChunk, [&](std::int64_t c) {
      const double* a = A.data();
      const double* yy = y.data();
      for (std::int64_t i = c * kChunk; i < std::min(N, (c + 1) * kChunk); ++i) {
        const double x0 = in[2 * i], x1 = in[2 * i + 1];
        out[2 * i] = yy[2 * i] + 0.01 * (a[4 * i] * x0 + a[4 * i + 1] * x1);
        out[2 * i + 1] = yy[2 * i + 1] + 0.01 * (a[4 * i + 2] * x0 + a[4 * i + 3] * x1);
      }
    });
    std::swap(in, out);
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(static_cast<double>(state.iterations()) * 80.0 * static_cast<double>(N)));
}
BENCHMARK(BM_PassStreams)->Arg(1'000'000)->Arg(10'000'000)->Unit(benchmark::kMillisecond)->UseRealTime();

// The baseline's network of N agents.
struct BaselineNetwork {
  mfdc::Graph graph;
  mfdc::LinearNetwork net;
  Eigen::VectorXd x0;
  mfdc::NetworkSystem system;

  explicit BaselineNetwork(Eigen::Index N, double rewire = 0.1, mfdc::NeighbourLayout layout = mfdc::NeighbourLayout::kAuto)
      : graph(mfdc::WattsStrogatzGraph(N, 6, rewire, 42)), net(graph, 2, 1, graph.InDegrees(), layout), x0(2 * N) {
    mfdc::AgentPopulation pop;
    pop.count = N;
    pop.A = (Eigen::Matrix2d() << -0.1, 2, -2, -0.1).finished();
    pop.B = Eigen::VectorXd::Unit(2, 0);  // [1 0]^T
    pop.spread = 0.3;
    mfdc::parallel_for(0, N, [&](std::int64_t i) { pop.Draw(i, net.A().data() + 4 * i, x0.data() + 2 * i); });
    net.SetInputMatrix(pop.B);
    net.SetGain(Eigen::RowVector2d(0.5, 0.2));
    system.graph = &graph;
    system.r = Eigen::VectorXd::Constant(N, 1.0 / static_cast<double>(N));
    system.n = 2;
    system.k = 1;
    system.protocol.protocol = mfdc::Protocol::kConsensus;
    system.linear = &net;
  }
};

// 100 RK4 steps of the baseline's network of state.range(0) agents, its lattice edges rewired
// with probability `rewire`, a summary record every `record_every` steps (0: at both ends only).
void RunRk4Steps(benchmark::State& state, double rewire, int record_every = 0) {
  const Eigen::Index N = state.range(0);
  const BaselineNetwork b(N, rewire);
  mfdc::NetworkSimulationOptions o;
  // 100 steps a run: a run's set-up (its stage vectors allocated and first touched, the records at
  // both ends, the trapezoid's end evaluation) is then a few per cent of the figure, not a step's
  // worth of it, as it was with 20.
  const int steps = 100;
  o.step = 1e-2;
  o.t_end = steps * o.step;
  o.record_every = record_every > 0 ? record_every : steps;
  o.record_states = false;
  // From 10^5 agents on, three triads (untimed) before each run: the bandwidth of the same
  // minutes as the runs, for scripts/bench's bound (the machine is shared, and its bandwidth
  // moves within minutes; BM_Triad ran earlier).
  std::unique_ptr<Triad> triad = N >= 100'000 ? std::make_unique<Triad>() : nullptr;
  double triad_seconds = 0, triad_bytes = 0;
  for (auto _ : state) {
    if (triad) {
      state.PauseTiming();
      const auto start = std::chrono::steady_clock::now();
      for (int r = 0; r < 3; ++r) triad->Run();
      triad_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      triad_bytes += 3 * Triad::kBytes;
      state.ResumeTiming();
    }
    const mfdc::NetworkTrajectory tr = mfdc::SimulateNetwork(o, b.system, b.x0);
    benchmark::DoNotOptimize(tr.disagreement.data());
    state.counters["records"] = static_cast<double>(tr.t.size());
  }
  if (triad) state.counters["triad_bytes_per_second"] = triad_bytes / triad_seconds;
  const double state_steps = static_cast<double>(state.iterations()) * steps * 2.0 * static_cast<double>(N);
  state.counters["ns_per_state_step"] =
      benchmark::Counter(state_steps * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  // Per step (the Horner form of core/integrators.h, which this linear network takes): 4 passes
  // over the pattern, A_i and the far values (P), and 11 state-vector streams S: pass 1 reads y
  // and writes w1, passes 2-3 read the last w and y and write the next, pass 4 reads w3 and y and
  // writes y in place (the divergence test is part of it). On the near/far layout each pass
  // gathers the far values of what it writes as it writes them, so the state read of a separate
  // gather (one S in BytesPerEvaluation) is not in P.
  const double S = 16.0 * static_cast<double>(N);
  const double P = b.net.BytesPerEvaluation() - 2 * S - (b.net.near_far() ? S : 0.0);
  state.counters["model_bytes_per_step"] = 4 * P + 11 * S;
  state.counters["steps"] = benchmark::Counter(static_cast<double>(state.iterations()) * steps, benchmark::Counter::kIsRate);
}
void BM_NetworkRk4Step(benchmark::State& state) { RunRk4Steps(state, 0.1); }
void BM_RingLatticeRk4Step(benchmark::State& state) { RunRk4Steps(state, 0.0); }
// A summary record after every step, as `mfdc control` does by default for runs below 40,000
// steps: set beside NetworkRk4Step, it gives what a record costs.
void BM_NetworkRk4StepRecorded(benchmark::State& state) { RunRk4Steps(state, 0.1, 1); }
BENCHMARK(BM_RingLatticeRk4Step)->Arg(1'000'000)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_NetworkRk4StepRecorded)->Arg(1'000'000)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_NetworkRk4Step)
    ->Arg(1'000)
    ->Arg(10'000)
    ->Arg(100'000)
    ->Arg(1'000'000)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// 30 s of the network to rtol 1e-6, atol 1e-9 with an adaptive integrator: the time to solution
// set against scipy's solve_ivp (counters: evaluations, steps; label: the run's message).
void ThirtySeconds(benchmark::State& state, mfdc::Integrator integrator) {
  const BaselineNetwork b(state.range(0));
  mfdc::NetworkSimulationOptions o;
  o.integrator = integrator;
  o.t_end = 30;
  o.rtol = 1e-6;
  o.atol = 1e-9;
  o.record_every = 1000000;
  o.record_states = false;
  mfdc::NetworkTrajectory tr;
  for (auto _ : state) {
    tr = mfdc::SimulateNetwork(o, b.system, b.x0);
    benchmark::DoNotOptimize(tr.disagreement.data());
  }
  state.counters["evaluations"] = static_cast<double>(tr.evaluations);
  state.counters["steps"] = static_cast<double>(tr.steps);
  state.SetLabel(tr.message);
}
void BM_NetworkDp45(benchmark::State& state) { ThirtySeconds(state, mfdc::Integrator::kDormandPrince45); }
BENCHMARK(BM_NetworkDp45)->Arg(1'000'000)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);
void BM_NetworkTaylor(benchmark::State& state) { ThirtySeconds(state, mfdc::Integrator::kTaylor); }
BENCHMARK(BM_NetworkTaylor)->Arg(1'000'000)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

// The final states of the two adaptive integrators at rtol 1e-6 (atol 1e-9) after 30 s of the
// N = 1e6 network, against Dormand-Prince at rtol 1e-10 (atol 1e-13): the counters are the
// largest error in units of the tolerance, max_p |y_p - ref_p| / (1e-9 + 1e-6 |ref_p|), and the
// relative 2-norm error |y - ref| / |ref|. Not a timing (one iteration of about two minutes, most
// of it the reference).
void BM_NetworkFinalStateError(benchmark::State& state) {
  const BaselineNetwork b(state.range(0));
  mfdc::NetworkSimulationOptions o;
  o.t_end = 30;
  o.record_every = 1000000;
  o.record_states = true;
  auto final_state = [&](mfdc::Integrator integrator, double rtol, double atol) {
    o.integrator = integrator;
    o.rtol = rtol;
    o.atol = atol;
    const mfdc::NetworkTrajectory tr = mfdc::SimulateNetwork(o, b.system, b.x0);
    return Eigen::VectorXd(tr.x.bottomRows(1).transpose());
  };
  for (auto _ : state) {
    const Eigen::VectorXd ref = final_state(mfdc::Integrator::kDormandPrince45, 1e-10, 1e-13);
    const Eigen::VectorXd dp = final_state(mfdc::Integrator::kDormandPrince45, 1e-6, 1e-9);
    const Eigen::VectorXd ty = final_state(mfdc::Integrator::kTaylor, 1e-6, 1e-9);
    const Eigen::ArrayXd scale = 1e-9 + 1e-6 * ref.array().abs();
    state.counters["dp45_max_in_tol"] = ((dp - ref).array().abs() / scale).maxCoeff();
    state.counters["taylor_max_in_tol"] = ((ty - ref).array().abs() / scale).maxCoeff();
    state.counters["dp45_rel"] = (dp - ref).norm() / ref.norm();
    state.counters["taylor_rel"] = (ty - ref).norm() / ref.norm();
  }
}
BENCHMARK(BM_NetworkFinalStateError)->Arg(1'000'000)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

}  // namespace

namespace {
// One right-hand-side evaluation f(x) of the whole network (the unit the step repeats 4 times).
void BM_NetworkEvaluation(benchmark::State& state) {
  // Second argument: the rewiring probability in percent (0: a ring lattice, every neighbour
  // within three places, so the gathers hit cache; 10: the baseline's graph). Third: the layout
  // (0: by rows, 1: near/far, graphs/near_far_adjacency.h, what the simulator takes at this size).
  const BaselineNetwork b(state.range(0), static_cast<double>(state.range(1)) / 100,
                          state.range(2) == 0 ? mfdc::NeighbourLayout::kRows : mfdc::NeighbourLayout::kNearFar);
  mfdc::LargeBuffer x(static_cast<size_t>(b.x0.size())), dx(static_cast<size_t>(b.x0.size()));
  std::copy(b.x0.data(), b.x0.data() + b.x0.size(), x.data());
  std::vector<double> far;  // the near/far values, kept between evaluations as a solver keeps them
  for (auto _ : state) {
    b.net.Apply(x.data(), dx.data(), &far);
    benchmark::ClobberMemory();
  }
  state.counters["model_bytes"] = b.net.BytesPerEvaluation();
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * b.net.BytesPerEvaluation()));
}
BENCHMARK(BM_NetworkEvaluation)
    ->Args({1'000'000, 0, 0})
    ->Args({1'000'000, 0, 1})
    ->Args({1'000'000, 10, 0})
    ->Args({1'000'000, 10, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
}  // namespace

namespace {
// The neighbour sums of one right-hand side alone, on the baseline's graph (10^6 agents): of the
// states x_j (16 bytes per neighbour, arg 0: what the row kernel gathers) against the
// projections z_j = K x_j (8 bytes, arg 1: what a formulation that keeps z beside x would
// gather; with a common gain u_i = sum_j z_j - d_i z_i). The random gathers of the rewired edges
// dominate both; the difference says what keeping z would gain before the cost of writing it.
void BM_NeighbourGather(benchmark::State& state) {
  const bool projected = state.range(0) == 1;
  const BaselineNetwork b(1'000'000);
  const Eigen::Index N = b.graph.num_nodes();
  const auto& adj = b.graph.adjacency();
  const int* outer = adj.outerIndexPtr();
  const int* inner = adj.innerIndexPtr();
  std::vector<double> z(static_cast<size_t>(N)), e(static_cast<size_t>(2 * N));
  for (Eigen::Index i = 0; i < N; ++i) z[static_cast<size_t>(i)] = 0.5 * b.x0[2 * i] + 0.2 * b.x0[2 * i + 1];
  using Pair = mfdc::simd::Double2;
  const Pair* X = reinterpret_cast<const Pair*>(b.x0.data());
  const int nnz = outer[N];
  for (auto _ : state) {
    mfdc::parallel_for(0, (N + 2047) / 2048, [&](std::int64_t blk) {
      for (std::int64_t i = blk * 2048; i < std::min<std::int64_t>(N, (blk + 1) * 2048); ++i) {
        if (projected) {
          double sum = 0;
          for (int p = outer[i]; p < outer[i + 1]; ++p) {
            if (p + 96 < nnz) __builtin_prefetch(z.data() + inner[p + 96]);
            sum += z[static_cast<size_t>(inner[p])];
          }
          e[static_cast<size_t>(i)] = sum;
        } else {
          Pair sum = {0, 0};
          for (int p = outer[i]; p < outer[i + 1]; ++p) {
            if (p + 96 < nnz) __builtin_prefetch(X + inner[p + 96]);
            sum += X[inner[p]];
          }
          e[static_cast<size_t>(2 * i)] = sum[0];
          e[static_cast<size_t>(2 * i + 1)] = sum[1];
        }
      }
    });
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_NeighbourGather)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
}  // namespace
