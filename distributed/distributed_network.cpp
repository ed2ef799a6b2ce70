#include "distributed/distributed_network.h"

#include <fmt/format.h>
#include <mpi.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>

#include "core/error.h"
#include "core/integrators.h"
#include "core/large_buffer.h"
#include "core/parallel_for.h"
#include "core/simd.h"
#include "core/trapezoid_error.h"
#include "distributed/mpi_context.h"

namespace mfdc {

namespace {

// Agents per parallel block of a stage (the single-process integrators' smallest), and blocks of
// interior work between two looks at the halo transfers in flight.
constexpr std::int64_t kStageBlock = kMinNetworkBlockAgents;
constexpr std::int64_t kBlocksPerProgress = 8;
// Below this many blocks a range runs on the calling thread.
constexpr std::int64_t kSerialBlocks = 17;

double SecondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// f of local agents [begin, end) block by block, then op(value index, f at it) on each value
// of the block while it is in cache. Returns sum |u_i|^2 and the sum of op's values (block order).
template <typename Op>
StageSums EvaluateRange(const DistributedNetwork& net, const double* x, std::int64_t begin, std::int64_t end, Op& op) {
  const int n = net.n();
  const std::int64_t blocks = (end - begin + kStageBlock - 1) / kStageBlock;
  if (blocks <= 0) return {};
  std::vector<double> partial(static_cast<size_t>(2 * blocks), 0.0);
  parallel_for(
      0, blocks,
      [&](std::int64_t b) {
        thread_local std::vector<double> f;
        const std::int64_t lo = begin + b * kStageBlock, hi = std::min(end, lo + kStageBlock);
        f.resize(static_cast<size_t>((hi - lo) * n));
        partial[static_cast<size_t>(2 * b)] = net.EvaluateAgents(x, lo, hi, f.data());
        partial[static_cast<size_t>(2 * b + 1)] = ApplyStageOp(op, lo * n, f.data(), (hi - lo) * n);
      },
      false, kSerialBlocks);
  StageSums sums;
  for (std::int64_t b = 0; b < blocks; ++b) {
    sums.effort += partial[static_cast<size_t>(2 * b)];
    sums.op += partial[static_cast<size_t>(2 * b + 1)];
  }
  return sums;
}

// One stage (of RK4 or DP45) on the stage state x (local numbering): exchange x's halo while
// the interior agents are evaluated, then the boundary agents.
template <typename Op>
StageSums DistributedStage(const DistributedNetwork& net, double* x, Op&& op, double* seconds_wait) {
  HaloExchange& halo = net.halo();
  halo.Start(x);
  const std::int64_t interior = halo.num_interior(), chunk = kStageBlock * kBlocksPerProgress;
  StageSums sums;
  auto add = [&sums](const StageSums& s) {
    sums.effort += s.effort;
    sums.op += s.op;
  };
  for (std::int64_t lo = 0; lo < interior; lo += chunk) {
    add(EvaluateRange(net, x, lo, std::min(interior, lo + chunk), op));
    halo.Progress();
  }
  const auto t0 = std::chrono::steady_clock::now();
  halo.Finish();
  *seconds_wait += SecondsSince(t0);
  add(EvaluateRange(net, x, interior, halo.num_owned(), op));
  return sums;
}

// The summary record over all ranks: per state mean, min, max; the disagreement around the mean.
// Returns max |x| over all agents (HUGE_VAL when a value is not finite).
double RecordSummary(double t, const double* y, std::int64_t owned, int n, std::int64_t N, NetworkTrajectory* out,
                     std::vector<double>* summary) {
  std::vector<double> sum(static_cast<size_t>(n), 0.0), extremes(static_cast<size_t>(2 * n + 1), HUGE_VAL);
  double max_abs = 0;
  for (std::int64_t i = 0; i < owned; ++i)
    for (int c = 0; c < n; ++c) {
      const double v = y[i * n + c];
      sum[static_cast<size_t>(c)] += v;
      extremes[static_cast<size_t>(c)] = std::min(extremes[static_cast<size_t>(c)], v);
      extremes[static_cast<size_t>(n + c)] = std::min(extremes[static_cast<size_t>(n + c)], -v);
      max_abs = std::isfinite(v) ? std::max(max_abs, std::abs(v)) : HUGE_VAL;
    }
  extremes[static_cast<size_t>(2 * n)] = -max_abs;
  MpiContext::AllreduceSum(&sum);
  MpiContext::AllreduceMin(&extremes);
  double squares = 0;
  for (std::int64_t i = 0; i < owned; ++i)
    for (int c = 0; c < n; ++c) {
      const double d = y[i * n + c] - sum[static_cast<size_t>(c)] / static_cast<double>(N);
      squares += d * d;
    }
  squares = MpiContext::AllreduceSum(squares);
  for (int c = 0; c < n; ++c) {
    summary->push_back(sum[static_cast<size_t>(c)] / static_cast<double>(N));
    summary->push_back(extremes[static_cast<size_t>(c)]);
    summary->push_back(-extremes[static_cast<size_t>(n + c)]);
  }
  const auto R = out->t.size();
  out->t.conservativeResize(R + 1);
  out->t[R] = t;
  out->disagreement.conservativeResize(R + 1);
  out->disagreement[R] = std::sqrt(squares);
  return -extremes[static_cast<size_t>(2 * n)];
}

// The distributed network behind the adaptive drivers' operations (core/dormand_prince.h,
// core/taylor_integrator.h): stages exchange halos, sums run over the owned values and are then
// summed over the ranks (one allreduce each).
struct DistributedOps {
  const DistributedNetwork& net;
  std::int64_t owned_values;
  double* seconds_wait;
  std::function<bool(double, const double*, Eigen::Index)> on_accept;
  template <typename Op>
  StageSums stage(double, double* input, Op&& op) { return DistributedStage(net, input, op, seconds_wait); }
  // The Taylor terms after the first: the distributed run has no offsets (consensus or none, no
  // feedforward), so the linear part is the stage itself.
  template <typename Op>
  StageSums linear_stage(double* input, double*, Op&& op) { return DistributedStage(net, input, op, seconds_wait); }
  template <typename G>
  void for_each(G&& g) {
    parallel_for(0, owned_values, [&](std::int64_t p) { g(p); }, false, kStageBlock * kSerialBlocks * net.n());
  }
  template <typename G>
  double sum(G&& g) {
    double local = 0;  // serial: the order, hence the value, does not depend on the thread count
    for (std::int64_t p = 0; p < owned_values; ++p) local += g(p);
    return global(local);
  }
  double global(double v) { return MpiContext::AllreduceSum(v); }
  bool accept(double t, const double* y, Eigen::Index accepted) { return on_accept(t, y, accepted); }
};

}  // namespace

DistributedNetwork::DistributedNetwork(const Graph& graph, const Partition& partition, const AgentPopulation& pop,
                                       const Eigen::Ref<const Eigen::MatrixXd>& K, HaloContent halo)
    : partition_(partition) {
  const Eigen::MatrixXd common = K;
  Build(graph, pop, &common, nullptr, halo);
}

DistributedNetwork::DistributedNetwork(const Graph& graph, const Partition& partition, const AgentPopulation& pop,
                                       const PerAgentGains& gains)
    : partition_(partition) {
  Build(graph, pop, nullptr, &gains.gain_of, HaloContent::kStates);
}

void DistributedNetwork::Build(const Graph& graph, const AgentPopulation& pop, const Eigen::MatrixXd* common_K,
                               const AgentGainFunction* gain_of, HaloContent halo) {
  const Partition& partition = partition_;
  const Eigen::MatrixXd K = common_K != nullptr ? *common_K : Eigen::MatrixXd::Zero(pop.B.cols(), pop.A.rows());
  const std::int64_t N = graph.num_nodes();
  const int n = static_cast<int>(pop.A.rows()), k = static_cast<int>(pop.B.cols());
  if (pop.count != N) throw InputError(fmt::format("the graph has {} nodes but the population {} agents", N, pop.count));
  if (graph.directed()) {
    throw InputError("a directed graph: the distributed run measures the disagreement around the plain mean (r = 1/N), "
                     "which holds for undirected graphs only");
  }
  if (K.rows() != k || K.cols() != n) {
    throw InputError(fmt::format("the gain is {} x {}, expected {} x {} (inputs x states)", K.rows(), K.cols(), k, n));
  }
  // Neighbours on other ranks send K x_j when that is fewer values than x_j (one common gain).
  projected_ = common_K != nullptr && halo == HaloContent::kProjected && k < n;
  halo_ = std::make_unique<HaloExchange>(graph, partition, n, projected_ ? Eigen::MatrixXd(K) : Eigen::MatrixXd());
  const Graph& local = halo_->local_graph();
  degree_ = local.InDegrees();
  // By rows: the boundary kernels read the same rows, and the near/far gather knows no halo.
  network_ = std::make_unique<LinearNetwork>(local, n, k, degree_, NeighbourLayout::kRows);
  network_->SetInputMatrix(pop.B);
  network_->SetGain(K);
  // Boundary rows: owned neighbours first, then halo ones (columns sorted, halo numbered last);
  // where the halo ones start, so the projected halo's kernel runs two loops without a test per
  // neighbour.
  if (projected_) {
    const auto& adj = local.adjacency();
    const int* outer = adj.outerIndexPtr();
    const int* inner = adj.innerIndexPtr();
    const std::int64_t interior = halo_->num_interior(), owned_agents = halo_->num_owned();
    halo_start_.resize(static_cast<size_t>(owned_agents - interior));
    for (std::int64_t i = interior; i < owned_agents; ++i)
      halo_start_[static_cast<size_t>(i - interior)] =
          static_cast<int>(std::lower_bound(inner + outer[i], inner + outer[i + 1], static_cast<int>(owned_agents)) - inner);
  }
  // The owned agents' draws, in parallel straight into the local arrays (the halo's stay zero).
  const std::int64_t owned = halo_->num_owned();
  x0_ = Eigen::VectorXd::Zero(halo_->local_size());
  const auto& l2g = halo_->local_to_global();
  // Per-agent gains: owned rows from gain_of right after each draw, the halo rows zero.
  std::vector<double> gains(gain_of != nullptr ? static_cast<size_t>(halo_->num_local() * k * n) : 0, 0.0);
  std::string error;
  try {
    parallel_for_rethrowing(0, owned, [&](std::int64_t l) {
      const std::int64_t agent = partition.Original(l2g[static_cast<size_t>(l)]);
      double* A = network_->A().data() + l * n * n;
      pop.Draw(agent, A, x0_.data() + l * n);
      if (gain_of == nullptr) return;
      const Eigen::MatrixXd Ki = (*gain_of)(agent, Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(A, n, n));
      if (Ki.rows() != k || Ki.cols() != n) {
        throw InputError(fmt::format("agent {}: a gain of {} x {}, expected {} x {}", agent, Ki.rows(), Ki.cols(), k, n));
      }
      for (int r = 0; r < k; ++r)
        for (int c = 0; c < n; ++c) gains[static_cast<size_t>((l * k + r) * n + c)] = Ki(r, c);
    }, false, gain_of != nullptr ? 256 : 4096);
  } catch (const std::exception& e) {
    error = e.what();
  }
  if (gain_of != nullptr) network_->SetGains(std::move(gains));
  error = FirstErrorOnAnyRank(error);
  if (!error.empty()) throw NumericalError(error);
}

DistributedNetwork::~DistributedNetwork() = default;

std::int64_t DistributedNetwork::HaloBytesPerExchange() const { return halo_->TotalBytesPerExchange(); }

double DistributedNetwork::EvaluateAgents(const double* x, std::int64_t begin, std::int64_t end, double* dx) const {
  if (!projected_ || begin < halo_->num_interior()) return network_->EvaluateBlock(x, begin, end, dx);
  // The paper's oscillators with sizes known at compile time: the loops unroll.
  if (network_->n() == 2 && network_->k() == 1) {
    return network_->unit_weights() ? EvaluateBoundaryPairs(x, begin, end, dx) : EvaluateBoundary<2, 1>(x, begin, end, dx);
  }
  return EvaluateBoundary<0, 0>(x, begin, end, dx);
}

// The paper's oscillators (two states, one input, unit weights, B and K common) at the boundary:
// as LinearNetwork's pair kernel, each owned neighbour's states one 16-byte load, then the halo
// neighbours' K x_j; d_i the row length. Entries kPrefetchEntries ahead are requested early.
double DistributedNetwork::EvaluateBoundaryPairs(const double* x, std::int64_t begin, std::int64_t end, double* dx) const {
  using Pair = simd::Double2;
  const Pair* X = reinterpret_cast<const Pair*>(x);
  const auto& adj = halo_->local_graph().adjacency();
  const int* outer = adj.outerIndexPtr();
  const int* inner = adj.innerIndexPtr();
  const std::int64_t owned = halo_->num_owned(), interior = halo_->num_interior();
  const double* z = x + halo_->halo_offset() - owned;  // z[j]: K x_j of halo agent j (k = 1)
  const double* K = network_->GainMatrix(0);
  const double* B = network_->InputMatrix(0);
  const double k0 = K[0], k1 = K[1], b0 = B[0], b1 = B[1];
  const double* A = network_->A().data();
  constexpr int kPrefetchEntries = 96;
  const int last = outer[end];
  double effort = 0;
  int p = outer[begin];
  for (std::int64_t i = begin; i < end; ++i) {
    const int split = halo_start_[static_cast<size_t>(i - interior)], p_end = outer[i + 1];
    const double d = static_cast<double>(p_end - p);
    Pair sum = {0, 0};
    for (; p < split; ++p) {
      // Halo entries ahead are not requested: their K x_j is in the small, cached halo part.
      if (p + kPrefetchEntries < last && inner[p + kPrefetchEntries] < owned) __builtin_prefetch(X + inner[p + kPrefetchEntries]);
      sum += X[inner[p]];
    }
    double u = 0;
    for (; p < p_end; ++p) u += z[inner[p]];
    const Pair xi = X[i];
    const Pair e = sum - d * xi;
    u += k0 * e[0] + k1 * e[1];
    effort += u * u;
    const double* Ai = A + 4 * i;
    dx[2 * (i - begin)] = Ai[0] * xi[0] + Ai[1] * xi[1] + b0 * u;
    dx[2 * (i - begin) + 1] = Ai[2] * xi[0] + Ai[3] * xi[1] + b1 * u;
  }
  return effort;
}

template <int kN, int kK>
double DistributedNetwork::EvaluateBoundary(const double* x, std::int64_t begin, std::int64_t end, double* dx) const {
  const int n = kN > 0 ? kN : network_->n(), k = kK > 0 ? kK : network_->k();
  const auto& adj = halo_->local_graph().adjacency();
  const int* outer = adj.outerIndexPtr();
  const int* inner = adj.innerIndexPtr();
  const double* weight = adj.valuePtr();
  const std::int64_t owned = halo_->num_owned(), interior = halo_->num_interior();
  const double* z = x + halo_->halo_offset();  // K x_j of the halo agents, k values each
  const double* A = network_->A().data();
  const double* K = network_->GainMatrix(0);  // common: the halo is projected only then
  const double* B = network_->InputMatrix(0);
  double effort = 0;
  // As LinearNetwork's kernels: the neighbours of the agent 16 ahead are requested now (the
  // rewired edges point anywhere; without this each such load waits out a memory latency).
  constexpr std::int64_t kAhead = 16;
  for (std::int64_t i = begin; i < end; ++i) {
    if (i + kAhead < end) {
      for (int p = outer[i + kAhead]; p < outer[i + kAhead + 1]; ++p) {
        const std::int64_t j = inner[p];
        __builtin_prefetch(j < owned ? x + j * n : z + (j - owned) * k);
      }
    }
    const double* xi = x + i * n;
    double e[kN > 0 ? kN : 64], u[kK > 0 ? kK : 16];
    for (int c = 0; c < n; ++c) e[c] = -degree_[i] * xi[c];
    for (int r = 0; r < k; ++r) u[r] = 0;
    const int split = halo_start_[static_cast<size_t>(i - interior)];
    for (int p = outer[i]; p < split; ++p) {
      const double* xj = x + static_cast<std::int64_t>(inner[p]) * n;
      const double w = weight[p];
      for (int c = 0; c < n; ++c) e[c] += w * xj[c];
    }
    for (int p = split; p < outer[i + 1]; ++p) {
      const double* zj = z + (static_cast<std::int64_t>(inner[p]) - owned) * k;
      const double w = weight[p];
      for (int r = 0; r < k; ++r) u[r] += w * zj[r];
    }
    for (int r = 0; r < k; ++r) {
      for (int c = 0; c < n; ++c) u[r] += K[r * n + c] * e[c];
      effort += u[r] * u[r];
    }
    const double* Ai = A + i * n * n;
    double* out = dx + (i - begin) * n;
    for (int r = 0; r < n; ++r) {
      double v = 0;
      for (int c = 0; c < n; ++c) v += Ai[r * n + c] * xi[c];
      for (int q = 0; q < k; ++q) v += B[r * k + q] * u[q];
      out[r] = v;
    }
  }
  return effort;
}

DistributedRun SimulateDistributed(const NetworkSimulationOptions& o, const DistributedNetwork& network) {
  std::string error;
  if (!o.IsValid(&error)) throw InputError("--" + error);
  if (o.record_states) throw InputError("the distributed run records summary statistics only, not every agent's states");
  const auto t_start = std::chrono::steady_clock::now();
  const HaloExchange& halo = network.halo();
  const int n = network.n();
  const std::int64_t owned = halo.num_owned(), N = network.num_agents();
  const auto size = static_cast<size_t>(halo.local_size());
  // Stage states hold the halo too; the other buffers only the owned values. Each buffer a pass
  // reads beside another it writes takes its own stagger (core/large_buffer.h).
  LargeBuffer y(size), ya = LargeBuffer::Filled(size, 0.0, 1), yb = LargeBuffer::Filled(size, 0.0, 2);
  std::copy(network.initial_state().data(), network.initial_state().data() + size, y.data());
  DistributedRun run;
  NetworkTrajectory& out = run.trajectory;
  std::vector<double> summary;
  auto record = [&](double t, const double* Y) {
    const double max_abs = RecordSummary(t, Y, owned, n, N, &out, &summary);
    if (max_abs <= o.divergence_bound) return false;
    out.diverged = true;
    out.message = std::isfinite(max_abs)
                      ? fmt::format("the network diverged by t = {:.6g} s (max |x| {:.3g} > {:.3g})", t, max_abs, o.divergence_bound)
                      : fmt::format("the network diverged by t = {:.6g} s (a state is not finite)", t);
    return true;
  };

  const double* final_state = y.data();
  double effort_local = 0;
  // T_2h - T_h of the effort's trapezoid rule over this rank's agents (Horner RK4, taylor; NaN
  // for dp45, which integrates the effort, and for runs stopped early).
  double effort_difference_local = std::numeric_limits<double>::quiet_NaN();
  // The adaptive drivers' operations: a record every record_every accepted steps and at the end.
  DistributedOps ops{network, owned * n, &run.seconds_wait, [&](double t, const double* Y, Eigen::Index accepted) {
                       out.steps = accepted;
                       return (accepted % o.record_every == 0 || t >= o.t_end) && record(t, Y);
                     }};
  if (o.integrator == Integrator::kRk4) {
    // The Horner RK4 step of core/integrators.h (the distributed closed loop is autonomous and
    // linear), each stage a distributed one; the effort by the trapezoid rule over the steps, as
    // in one process.
    double* Y = y.data();
    const auto steps = static_cast<Eigen::Index>(std::llround(o.t_end / o.step));
    const double h = o.t_end / static_cast<double>(steps);
    auto stage = [&](double, double* input, double*, auto&& op) {
      return DistributedStage(network, input, op, &run.seconds_wait);
    };
    bool stopped = record(0.0, Y);
    LeftPointTrapezoid trapezoid;
    for (Eigen::Index step = 0; step < steps && !stopped; ++step) {
      const double t1 = static_cast<double>(step + 1) * h;
      const StageSums sums = HornerRk4Step(static_cast<double>(step) * h, t1, Y, ya.data(), yb.data(), stage,
                                           [](std::int64_t, auto) {});  // records test divergence
      effort_local += h * sums.effort;
      trapezoid.StepStart(h, sums.effort);
      out.steps = step + 1;
      out.evaluations += 4;
      if ((step + 1) % o.record_every == 0 || step + 1 == steps) stopped = record(t1, Y);
    }
    if (!stopped && steps > 0) {
      const double effort_end = stage(o.t_end, Y, nullptr, [](std::int64_t, double) {}).effort;
      effort_local += trapezoid.Finish(h, effort_end);
      effort_difference_local = trapezoid.estimate().Difference();
      ++out.evaluations;
    }
    if (!out.diverged) out.message = fmt::format("rk4: {} steps of {:g} s over {} ranks", steps, h, MpiContext::Size());
  } else if (o.integrator == Integrator::kTaylor) {
    // The Taylor series of core/taylor_integrator.h: each term a distributed stage, the stopping
    // norm over all N n values (one allreduce per term), so every rank takes the same terms; the
    // step from the largest row sum over the ranks.
    LargeBuffer sum = LargeBuffer::Filled(size, 0.0, 1), v0 = LargeBuffer::Filled(size, 0.0, 2),
                v1 = LargeBuffer::Filled(size, 0.0, 3);
    record(0.0, y.data());
    const TaylorSettings settings = TaylorSettingsFor(o, static_cast<double>(N) * n,
                                                      MpiContext::AllreduceMax(network.local_network().InfinityNormBound()));
    const TaylorSummary r = IntegrateTaylorFused(settings, y.data(), sum.data(), v0.data(), v1.data(), ops);
    // The solution may end in `sum`, which this block frees: back into y.
    if (r.y != y.data()) std::copy(r.y, r.y + owned * n, y.data());
    effort_local = r.effort;
    effort_difference_local = r.effort_difference;
    out.evaluations = r.evaluations;
    out.rejected_steps = r.rejected;
    if (r.status == TaylorSummary::Status::kDone) {
      out.message = fmt::format("taylor: {} steps of up to {:.4g} s ({} rejected), {} evaluations ({}-{} terms a step), rtol "
                                "{:g}, atol {:g} over {} ranks",
                                r.accepted, r.h, r.rejected, r.evaluations, r.min_terms, r.max_terms, o.rtol, o.atol,
                                MpiContext::Size());
    } else if (r.status == TaylorSummary::Status::kNotFinite) {
      out.diverged = true;
      out.message = fmt::format("the network diverged by t = {:.6g} s (a Taylor term is not finite)", r.t);
    } else if (r.status == TaylorSummary::Status::kStepTooSmall) {
      out.diverged = true;
      out.message = TaylorStepTooSmallMessage(r, settings);
    }
  } else {
    // Dormand-Prince 5(4) with the error norm over all N n values (one allreduce per attempt);
    // every rank computes the same norm, hence the same steps. Divergence is checked at the
    // records (and a non-finite error norm at every attempt).
    std::vector<LargeBuffer> kv;
    for (int s = 0; s < 7; ++s) kv.push_back(LargeBuffer::Filled(static_cast<size_t>(owned * n), 0.0, s + 3));
    double* K[7];
    for (int s = 0; s < 7; ++s) K[s] = kv[static_cast<size_t>(s)].data();
    record(0.0, y.data());
    const Dp45Settings settings = Dp45SettingsFor(o, static_cast<double>(N) * n);
    const Dp45Summary r = IntegrateDp45Fused(settings, y.data(), K, ya.data(), yb.data(), ops);
    final_state = r.y;
    effort_local = r.effort;
    out.evaluations = r.evaluations;
    out.rejected_steps = r.rejected;
    if (r.status == Dp45Summary::Status::kDone) {
      out.message = fmt::format("dp45: {} steps ({} rejected), {} evaluations, rtol {:g}, atol {:g} over {} ranks",
                                r.accepted, r.rejected, r.evaluations, o.rtol, o.atol, MpiContext::Size());
    } else if (r.status == Dp45Summary::Status::kNotFinite) {
      out.diverged = true;
      out.message = fmt::format("the network diverged by t = {:.6g} s (the error estimate is not finite)", r.t);
    } else if (r.status == Dp45Summary::Status::kStepTooSmall) {
      out.diverged = true;
      out.message = Dp45StepTooSmallMessage(r, settings);
    }
  }
  out.control_effort = MpiContext::AllreduceSum(effort_local);
  // Every rank takes the same steps, so the ranks' differences are all NaN or all finite, and
  // their sum is the whole network's (core/trapezoid_error.h).
  out.control_effort_error = TrapezoidErrorEstimate::ErrorOf(MpiContext::AllreduceSum(effort_difference_local));
  const auto R = out.t.size();
  out.summary = Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(summary.data(), R, 3 * n);
  const std::int64_t begin = network.partition().Begin(MpiContext::Rank());
  run.final_owned.resize(owned * n);
  const auto& l2g = halo.local_to_global();
  for (std::int64_t l = 0; l < owned; ++l)
    for (int c = 0; c < n; ++c) run.final_owned[(l2g[static_cast<size_t>(l)] - begin) * n + c] = final_state[l * n + c];
  run.seconds = SecondsSince(t_start);
  return run;
}

Eigen::VectorXd GatherToRoot(const Eigen::VectorXd& owned) {
  if (!MpiContext::Active()) return owned;
  const int P = MpiContext::Size();
  const int count = static_cast<int>(owned.size());
  std::vector<int> counts(static_cast<size_t>(P)), offsets(static_cast<size_t>(P), 0);
  MPI_Gather(&count, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
  Eigen::VectorXd all;
  if (MpiContext::Rank() == 0) {
    for (int r = 1; r < P; ++r) offsets[static_cast<size_t>(r)] = offsets[static_cast<size_t>(r) - 1] + counts[static_cast<size_t>(r) - 1];
    all.resize(offsets.back() + counts.back());
  }
  MPI_Gatherv(owned.data(), count, MPI_DOUBLE, all.data(), counts.data(), offsets.data(), MPI_DOUBLE, 0, MPI_COMM_WORLD);
  return all;
}

std::string FirstErrorOnAnyRank(const std::string& mine) {
  if (!MpiContext::Active()) return mine;
  // A flag first: the common case (no error anywhere) moves no strings.
  if (MpiContext::AllreduceMax(static_cast<std::int64_t>(!mine.empty())) == 0) return "";
  std::string first;
  for (const auto& m : MpiContext::GatherToRoot(mine)) {
    if (!m.empty()) {
      first = m;
      break;
    }
  }
  return MpiContext::Broadcast(first);
}

}  // namespace mfdc
