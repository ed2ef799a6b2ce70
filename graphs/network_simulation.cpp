#include "graphs/network_simulation.h"

#include <fmt/format.h>

#include <cassert>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>

#include "core/error.h"
#include "core/integrators.h"
#include "core/large_buffer.h"
#include "core/parallel_for.h"
#include "core/progress.h"
#include "core/trapezoid_error.h"
#include "graphs/internal/linear_network_kernels.h"

namespace mfdc {

bool NetworkSimulationOptions::IsValid(std::string* error) const {
  if (!(t_end > 0 && std::isfinite(t_end)))
    return Refuse(error, fmt::format("NetworkSimulationOptions::t_end = {}: expected a finite number > 0", t_end));
  if (!(step > 0 && step <= t_end))
    return Refuse(error, fmt::format("NetworkSimulationOptions::step = {}: expected 0 < step <= t_end ({})", step, t_end));
  if (record_every < 1) return Refuse(error, fmt::format("NetworkSimulationOptions::record_every = {}: expected >= 1", record_every));
  if (!(rtol > 0 && rtol < 1)) return Refuse(error, fmt::format("NetworkSimulationOptions::rtol = {}: expected a number in (0, 1)", rtol));
  if (!(atol > 0 && std::isfinite(atol))) return Refuse(error, fmt::format("NetworkSimulationOptions::atol = {}: expected a finite number > 0", atol));
  if (!(max_step >= 0 && std::isfinite(max_step))) return Refuse(error, fmt::format("NetworkSimulationOptions::max_step = {}: expected a finite number >= 0 (0: no bound)", max_step));
  return true;
}

Dp45Settings Dp45SettingsFor(const NetworkSimulationOptions& o, double global_size) {
  return Dp45Settings{o.t_end, o.rtol, o.atol, global_size, o.max_step > 0 ? o.max_step : HUGE_VAL};
}

TaylorSettings TaylorSettingsFor(const NetworkSimulationOptions& o, double global_size, double norm_bound) {
  TaylorSettings s;
  s.t_end = o.t_end;
  s.rtol = o.rtol;
  s.atol = o.atol;
  s.global_size = global_size;
  s.norm_bound = norm_bound;
  if (o.max_step > 0) s.max_step = o.max_step;
  std::string error;
  if (!s.IsValid(&error)) throw InputError(error);
  return s;
}

namespace {

// Below this many agents a pass is cheaper than waking the threads (a pass over 10^4 agents is
// tens of microseconds; on a loaded machine a parallel region's barrier can cost more).
constexpr std::int64_t kSerialBelow = 32768;

struct NetworkRhs {
  const NetworkSystem& s;
  Eigen::Index N, n, k, q, stride;
  bool coupled, tracking, ff, integral;
  // Flat copies of what the inner loop reads, so one agent's input is a few contiguous loads:
  // the adjacency in CSR arrays, degrees + pinning, gains (k x n row-major), steady states.
  const int* outer = nullptr;
  const int* inner = nullptr;
  const double* weight = nullptr;
  std::vector<double> diagonal, gains, x_star, u_star;
  const MultisineTable* excitation = nullptr;  // the external input e_i(t), or null

  explicit NetworkRhs(const NetworkSystem& sys)
      : s(sys),
        N(sys.graph->num_nodes()),
        n(sys.n),
        k(sys.k),
        q(sys.protocol.integral && sys.protocol.protocol != Protocol::kNone ? static_cast<Eigen::Index>(sys.controlled.size())
                                                                            : 0),
        stride(n + q),
        coupled(sys.protocol.protocol != Protocol::kNone),
        tracking(sys.protocol.protocol == Protocol::kTracking),
        ff(!sys.x_star.empty()),
        integral(q > 0) {
    const auto& adj = sys.graph->adjacency();
    assert(adj.isCompressed());
    outer = adj.outerIndexPtr();
    inner = adj.innerIndexPtr();
    weight = adj.valuePtr();
    const Eigen::VectorXd degree = sys.graph->InDegrees();
    diagonal.resize(static_cast<size_t>(N));
    for (Eigen::Index i = 0; i < N; ++i) diagonal[static_cast<size_t>(i)] = degree[i] + (tracking ? sys.pinning[i] : 0.0);
    if (coupled) {
      gains.resize(static_cast<size_t>(N * k * n));
      for (Eigen::Index i = 0; i < N; ++i)
        for (Eigen::Index r = 0; r < k; ++r)
          for (Eigen::Index c = 0; c < n; ++c) gains[static_cast<size_t>((i * k + r) * n + c)] = sys.design.K[static_cast<size_t>(i)](r, c);
    }
    if (ff) {
      x_star.resize(static_cast<size_t>(N * n));
      u_star.resize(static_cast<size_t>(N * k));
      for (Eigen::Index i = 0; i < N; ++i) {
        for (Eigen::Index c = 0; c < n; ++c) x_star[static_cast<size_t>(i * n + c)] = sys.x_star[static_cast<size_t>(i)][c];
        for (Eigen::Index c = 0; c < k; ++c) u_star[static_cast<size_t>(i * k + c)] = sys.u_star[static_cast<size_t>(i)][c];
      }
    }
  }

  // u_i at state y (all agents), into u (k); e is scratch of size n.
  void Input(const double* y, Eigen::Index i, double* u, double* e) const {
    for (Eigen::Index c = 0; c < k; ++c) u[c] = 0;
    if (!coupled) return;
    const double* xi = y + i * stride;
    const double gi = tracking ? s.pinning[i] : 0.0;
    // e = sum_j a_ij (xt_j - xt_i) + g_i (ref - xt_i), xt = x - x* with feedforward.
    for (Eigen::Index c = 0; c < n; ++c) e[c] = 0;
    for (int p = outer[i]; p < outer[i + 1]; ++p) {
      const Eigen::Index j = inner[p];
      const double* xj = y + j * stride;
      const double w = weight[p];
      if (ff) {
        for (Eigen::Index c = 0; c < n; ++c) e[c] += w * (xj[c] - x_star[static_cast<size_t>(j * n + c)]);
      } else {
        for (Eigen::Index c = 0; c < n; ++c) e[c] += w * xj[c];
      }
    }
    const double di = diagonal[static_cast<size_t>(i)];
    for (Eigen::Index c = 0; c < n; ++c) e[c] -= di * (xi[c] - (ff ? x_star[static_cast<size_t>(i * n + c)] : 0.0));
    if (tracking && !ff) {
      for (int c : s.controlled) e[c] += gi * s.protocol.reference;
    }
    const double* K = gains.data() + i * k * n;
    for (Eigen::Index r = 0; r < k; ++r) {
      double v = ff ? u_star[static_cast<size_t>(i * k + r)] : 0.0;
      for (Eigen::Index c = 0; c < n; ++c) v += K[r * n + c] * e[c];
      u[r] = v;
    }
    if (integral) {
      for (Eigen::Index c = 0; c < q; ++c) u[0] += s.design.integral_gain[i] * xi[n + c];
    }
  }

  // f at time t of agents [begin, end) into dx (contiguous, stride values per agent); returns
  // sum |u_i|^2 of the protocol's inputs (the excitation, when there is one, is added after).
  double EvaluateBlock(const double* y, double t, std::int64_t begin, std::int64_t end, double* dx) const {
    // Decided once per block: the unexcited loop has no trace of the excitation.
    return excitation != nullptr ? EvaluateAgents<true>(y, t, begin, end, dx) : EvaluateAgents<false>(y, t, begin, end, dx);
  }
  template <bool kExcited>
  double EvaluateAgents(const double* y, double t, std::int64_t begin, std::int64_t end, double* dx) const {
    double effort = 0;
    const auto& adj = s.graph->adjacency();
    for (std::int64_t i = begin; i < end; ++i) {
      double u[16], e[64];
      Input(y, i, u, e);
      for (Eigen::Index r = 0; r < k; ++r) effort += u[r] * u[r];
      if constexpr (kExcited) {
        double ex[16];
        excitation->Values(i, t, ex);
        for (Eigen::Index r = 0; r < k; ++r) u[r] += ex[r];
      }
      const double* xi = y + i * stride;
      double* dxi = dx + (i - begin) * stride;
      s.f[static_cast<size_t>(i)](xi, u, dxi);
      if (integral) {
        const double gi = tracking ? s.pinning[i] : 0.0;
        for (Eigen::Index c = 0; c < q; ++c) {
          const int v = s.controlled[static_cast<size_t>(c)];
          double z = 0;
          for (Graph::Adjacency::InnerIterator it(adj, i); it; ++it) z += it.value() * (y[it.col() * stride + v] - xi[v]);
          z += gi * (s.protocol.reference - xi[v]);
          dxi[n + c] = z;
        }
      }
    }
    return effort;
  }
  void Inputs(const double* y, double* u) const {
    parallel_for(
        0, N,
        [&](std::int64_t i) {
          double e[64];
          Input(y, i, u + i * k, e);
        },
        false, kSerialBelow);
  }
  void Prepare(const double*) const {}  // nothing is gathered ahead of a pass
  void Written(const double*, std::int64_t) const {}
  void Finish(const double*) const {}
  Eigen::Index num_agents() const { return N; }
  std::int64_t block() const { return NetworkBlockAgents(N); }
  int values_per_agent() const { return static_cast<int>(stride); }
};

// The far values of the next pass's input, gathered by the pass that writes it (Stage's output):
// next_far fills during the pass, then changes places with the current ones; far_of is the
// array they belong to until the next pass starts.
struct InPassGather {
  LargeBuffer next_far;
  const double* far_of = nullptr;
};

// The linear closed loop behind the same interface; the excitation adds B_i e_i(t) to each
// agent's derivative in a second pass over the block (decided per block).
struct LinearRhs {
  const LinearNetwork& net;
  const MultisineTable* excitation = nullptr;
  LargeBuffer* far = nullptr;  // the far neighbours' values of the pass under way (far_values())
  bool linear_part = false;    // evaluate M x alone, without the offsets u0_i (the Taylor terms)
  // With it, a pass that writes the next pass's input gathers that input's far values block by
  // block as it writes them, so the next pass does not read the whole state once more for its
  // gather (one state stream less a pass). Shared by the copies of this struct.
  InPassGather* in_pass = nullptr;
  // Before each pass from y: the near/far layout's gather (graphs/near_far_adjacency.h), unless
  // the last pass gathered y as it wrote it.
  void Prepare(const double* y) const {
    if (net.near_far() && (in_pass == nullptr || y != in_pass->far_of)) net.PrepareEvaluation(y, far->data());
    if (in_pass != nullptr) in_pass->far_of = nullptr;
  }
  // After the pass's op has written the block of output that starts at agent begin.
  void Written(const double* output, std::int64_t begin) const {
    if (output != nullptr && in_pass != nullptr) net.PrepareEvaluationOfBlock(output, begin, in_pass->next_far.data());
  }
  void Finish(const double* output) const {
    if (output == nullptr || in_pass == nullptr) return;
    std::swap(*far, in_pass->next_far);
    in_pass->far_of = output;
  }
  double EvaluateBlock(const double* y, double t, std::int64_t begin, std::int64_t end, double* dx) const {
    if (linear_part) return net.EvaluateLinearBlock(y, net.near_far() ? far->data() : nullptr, begin, end, dx);
    const double effort = net.EvaluateBlock(y, net.near_far() ? far->data() : nullptr, begin, end, dx);
    if (excitation != nullptr) {
      const int n = net.n(), k = net.k();
      double ex[16];
      for (std::int64_t i = begin; i < end; ++i) {
        excitation->Values(i, t, ex);
        const double* B = net.InputMatrix(i);
        double* out = dx + (i - begin) * n;
        for (int r = 0; r < n; ++r) {
          double v = 0;
          for (int q = 0; q < k; ++q) v += B[r * k + q] * ex[q];
          out[r] += v;
        }
      }
    }
    return effort;
  }
  // Whether EvaluateBlockWith serves: the near/far kernel, with the pass's op fused into it (no
  // excitation is added afterwards; without offsets the linear part is all of f).
  bool fused() const { return net.near_far() && excitation == nullptr; }
  template <typename Op>
  StageSums EvaluateBlockWith(const double* y, std::int64_t begin, std::int64_t end, Op& op) const {
    return net.EvaluateNearFarBlockWith(y, far->data(), begin, end, op);
  }
  void Inputs(const double* y, double* u) const { net.Inputs(y, u); }
  Eigen::Index num_agents() const { return net.num_agents(); }
  std::int64_t block() const { return net.block(); }  // the near/far layout's blocks
  int values_per_agent() const { return net.n(); }
};

// Values per parallel chunk of the integrators' reductions and elementwise passes.
constexpr std::int64_t kChunk = 4 * kMinNetworkBlockAgents;

// One pass over the network: f(time, input) block by block (rhs.block() agents each, the near/far
// layout's blocks on that path), then op(index, f at index) on each of
// the block's state values (fused into the evaluation where the Rhs can: rhs.fused()). Returns the
// sums over blocks (in block order, so they do not depend on the thread count) of the
// evaluation's sum |u_i|^2 and of op's values (core/integrators.h). `output`: the array op writes
// when it is the next pass's input (the near/far layout then gathers its far values during this
// pass), else null.
template <typename Rhs, typename Op>
StageSums Stage(const Rhs& rhs, double time, const double* input, const double* output, std::vector<double>& partial,
                Op&& op) {
  const std::int64_t N = rhs.num_agents(), stride = rhs.values_per_agent(), block = rhs.block();
  const std::int64_t blocks = (N + block - 1) / block;
  partial.assign(static_cast<size_t>(2 * blocks), 0.0);
  rhs.Prepare(input);
  auto each_block = [&](auto&& evaluate) {  // evaluate(begin, end) -> the block's StageSums
    parallel_for_balanced(
        0, blocks,
        [&](std::int64_t b) {
          const std::int64_t begin = b * block, end = std::min(N, begin + block);
          const StageSums of_block = evaluate(begin, end);
          partial[static_cast<size_t>(2 * b)] = of_block.effort;
          partial[static_cast<size_t>(2 * b + 1)] = of_block.op;
          rhs.Written(output, begin);
        },
        kSerialBelow / block + 1);
  };
  bool fused = false;
  if constexpr (requires { rhs.fused(); }) {
    fused = rhs.fused();
    if (fused) each_block([&](std::int64_t begin, std::int64_t end) { return rhs.EvaluateBlockWith(input, begin, end, op); });
  }
  if (!fused) {
    each_block([&](std::int64_t begin, std::int64_t end) {
      thread_local std::vector<double> f;
      f.resize(static_cast<size_t>((end - begin) * stride));
      StageSums of_block;
      of_block.effort = rhs.EvaluateBlock(input, time, begin, end, f.data());
      of_block.op = ApplyStageOp(op, begin * stride, f.data(), (end - begin) * stride);
      return of_block;
    });
  }
  rhs.Finish(output);
  StageSums sums;
  for (std::int64_t b = 0; b < blocks; ++b) {
    sums.effort += partial[static_cast<size_t>(2 * b)];
    sums.op += partial[static_cast<size_t>(2 * b + 1)];
  }
  return sums;
}

std::int64_t NumChunks(std::int64_t size) { return (size + kChunk - 1) / kChunk; }
// f(b, begin, end) for each chunk b of kChunk indices of [0, size), [begin, end), in parallel:
// the chunks are fixed by size alone, so what is summed per chunk and then over the chunks in
// order does not depend on the thread count.
template <typename F>
void ForEachChunk(std::int64_t size, F&& f) {
  parallel_for(
      0, NumChunks(size), [&](std::int64_t b) { f(b, b * kChunk, std::min(size, (b + 1) * kChunk)); }, false,
      kSerialBelow / kChunk + 1);
}

// f(begin, end) of each chunk, in parallel, in chunk order (NumChunks(size) values).
template <typename F>
std::vector<double> ChunkValues(std::int64_t size, F&& f) {
  std::vector<double> values(static_cast<size_t>(NumChunks(size)), 0.0);
  ForEachChunk(size, [&](std::int64_t b, std::int64_t begin, std::int64_t end) { values[static_cast<size_t>(b)] = f(begin, end); });
  return values;
}

// sum_p g(p) over [0, size): one chain a chunk, the chunks' sums in order.
template <typename G>
double Sum(std::int64_t size, G&& g) {
  double v = 0;
  for (double x : ChunkValues(size, [&](std::int64_t begin, std::int64_t end) {
         double chunk = 0;
         for (std::int64_t p = begin; p < end; ++p) chunk += g(p);
         return chunk;
       }))
    v += x;
  return v;
}

// g(index) for every index of [0, size), in parallel chunks.
template <typename G>
void ForEach(std::int64_t size, G&& g) {
  ForEachChunk(size, [&](std::int64_t, std::int64_t begin, std::int64_t end) {
    for (std::int64_t p = begin; p < end; ++p) g(p);
  });
}

// max_p |y_p|, a non-finite value as +inf so that one test catches both. Eight maxima at a time
// (a maximum does not depend on the order): one chain of compares was a few per cent of a dp45
// run at 10^6 agents.
double MaxAbs(const double* y, std::int64_t size) {
  auto magnitude = [](auto v) {
    const auto a = AbsLanes(v);
    return simd::Select(a <= std::numeric_limits<double>::max(), a, decltype(a){} + HUGE_VAL);  // NaN and inf fail
  };
  const std::vector<double> maxima = ChunkValues(size, [&](std::int64_t begin, std::int64_t end) {
    StageLanes m{};
    std::int64_t p = begin;
    for (; p + 8 <= end; p += 8) {
      const StageLanes a = magnitude(LoadLanes<StageLanes>(y + p));
      m = simd::Select(m < a, a, m);
    }
    double v = 0;
    for (int l = 0; l < 8; ++l) v = std::max(v, m[l]);
    for (; p < end; ++p) v = std::max(v, magnitude(y[p]));
    return v;
  });
  return maxima.empty() ? 0.0 : *std::max_element(maxima.begin(), maxima.end());
}

// A record's two passes over one chunk of agents [begin, end), on the first n of each agent's
// `stride` values (kStride > 0: stride known when compiled). Agent begin + 4 g + l adds into lane
// l, and the lanes are combined in a fixed order at the chunk's end, so a sum does not depend on
// the thread count. Four chains instead of one: a single dependent chain of adds, 4 cycles each,
// made a large network's record wait on the adds' latency rather than on memory.
constexpr int kRecordLanes = 4;

// Lane l of value c at l * stride + c: a group's values in a row, so that with the stride known
// a group is one vector of each sum (every value of an agent; those past n are dropped at the
// end). Fixed-size Eigen arrays then, as the compiler does not vectorize the loop written out;
// sized at run time otherwise.
template <int kStride>
using RecordLanes = Eigen::Array<double, (kStride > 0 ? kRecordLanes * kStride : Eigen::Dynamic), 1>;

// Pass 1: per state c, out[4 c .. 4 c + 3] = sum, min, max and r-weighted sum of y_ic.
template <int kStride>
void SummaryMomentsOfChunk(const double* y, const double* r, std::int64_t stride_at_run, Eigen::Index n,
                           std::int64_t begin, std::int64_t end, double* out) {
  constexpr int L = kRecordLanes;
  const std::int64_t stride = kStride > 0 ? kStride : stride_at_run;
  using Lanes = RecordLanes<kStride>;
  Lanes sum = Lanes::Zero(L * stride), lo = Lanes::Constant(L * stride, HUGE_VAL),
        hi = Lanes::Constant(L * stride, -HUGE_VAL), weighted = Lanes::Zero(L * stride);
  // Agents i .. i + count - 1 into lanes 0 .. count - 1: value j of the group is y[i stride + j],
  // agent j / stride's.
  auto add = [&](std::int64_t i, std::int64_t count) {
    const double* yi = y + i * stride;
    for (std::int64_t j = 0; j < count * stride; ++j) {
      const double v = yi[j];
      sum[j] += v;
      lo[j] = v < lo[j] ? v : lo[j];
      hi[j] = v > hi[j] ? v : hi[j];
      weighted[j] += r[i + j / stride] * v;
    }
  };
  std::int64_t i = begin;
  for (; i + L <= end; i += L) {
    if constexpr (kStride > 0) {
      const Eigen::Map<const Lanes> v(y + i * kStride);
      // r_i once for each of agent i's values: (r_i, r_i, r_i+1, r_i+1, ...) for stride 2.
      const Lanes ri = Eigen::Map<const Eigen::Array<double, 1, L>>(r + i).template replicate<kStride, 1>().reshaped();
      sum += v;
      lo = lo.min(v);
      hi = hi.max(v);
      weighted += ri * v;
    } else {
      add(i, L);
    }
  }
  if (i < end) add(i, end - i);
  for (Eigen::Index c = 0; c < n; ++c) {
    double* o = out + 4 * c;
    o[0] = 0, o[1] = HUGE_VAL, o[2] = -HUGE_VAL, o[3] = 0;
    for (int l = 0; l < L; ++l) {
      const std::int64_t j = l * stride + c;
      o[0] += sum[j];
      o[1] = std::min(o[1], lo[j]);
      o[2] = std::max(o[2], hi[j]);
      o[3] += weighted[j];
    }
  }
}

// Pass 2: the sum over the chunk's agents of (y_ic - center_c)^2 over the values c with
// counted[c] (center and counted have `stride` entries); the lanes as in pass 1.
template <int kStride>
double SquaredDeviationsOfChunk(const double* y, std::int64_t stride_at_run, const double* center,
                                const unsigned char* counted, std::int64_t begin, std::int64_t end) {
  constexpr int L = kRecordLanes;
  const std::int64_t stride = kStride > 0 ? kStride : stride_at_run;
  using Lanes = RecordLanes<kStride>;
  Lanes squares = Lanes::Zero(L * stride), centers(L * stride), mask(L * stride);
  for (std::int64_t j = 0; j < L * stride; ++j) centers[j] = center[j % stride], mask[j] = counted[j % stride] ? 1.0 : 0.0;
  auto add = [&](std::int64_t i, std::int64_t count) {
    const double* yi = y + i * stride;
    for (std::int64_t j = 0; j < count * stride; ++j) {
      const double d = yi[j] - centers[j];
      squares[j] += mask[j] != 0 ? d * d : 0.0;
    }
  };
  std::int64_t i = begin;
  for (; i + L <= end; i += L) {
    if constexpr (kStride > 0) {
      const Lanes d = Eigen::Map<const Lanes>(y + i * kStride) - centers;
      squares += (mask != 0).select(d.square(), 0.0);
    } else {
      add(i, L);
    }
  }
  if (i < end) add(i, end - i);
  double v = 0;
  for (std::int64_t j = 0; j < L * stride; ++j) v += squares[j];
  return v;
}

// What a record holds: t, ||eta|| (consensus) or the tracking error, mean/min/max of each state
// over the agents, and with record_states every agent's states and inputs.
struct Recorder {
  const NetworkSystem& s;
  const NetworkSimulationOptions& o;
  Eigen::Index N, n, k, stride;
  std::vector<double> t, disagreement, summary, x, u;
  std::vector<double> u_now;

  template <typename Rhs>
  void Record(double time, const double* y, const Rhs& rhs) {
    t.push_back(time);
    ReportProgress(time / o.t_end);
    // Pass 1, per chunk and state: sum, min, max and the r-weighted sum; pass 2 the squared
    // deviations from the weighted mean (two passes: the one-pass formula cancels badly once the
    // agents agree to many digits).
    const std::int64_t chunks = NumChunks(N);
    std::vector<double> part(static_cast<size_t>(chunks * n * 4));
    const double* r = s.r.data();
    ForEachChunk(N, [&](std::int64_t b, std::int64_t begin, std::int64_t end) {
      double* p = part.data() + b * n * 4;
      if (stride == 2) SummaryMomentsOfChunk<2>(y, r, stride, n, begin, end, p);
      else SummaryMomentsOfChunk<0>(y, r, stride, n, begin, end, p);
    });
    // The center and the values counted: the controlled states around the reference (tracking),
    // else every state around its weighted mean.
    std::vector<double> center(static_cast<size_t>(stride), 0.0);
    std::vector<unsigned char> counted(static_cast<size_t>(stride), 0);
    for (Eigen::Index c = 0; c < n; ++c) {
      double sum = 0, lo = HUGE_VAL, hi = -HUGE_VAL;
      for (std::int64_t b = 0; b < chunks; ++b) {
        const double* p = part.data() + b * n * 4;
        sum += p[4 * c];
        lo = std::min(lo, p[4 * c + 1]);
        hi = std::max(hi, p[4 * c + 2]);
        center[static_cast<size_t>(c)] += p[4 * c + 3];
      }
      summary.push_back(sum / static_cast<double>(N));
      summary.push_back(lo);
      summary.push_back(hi);
      counted[static_cast<size_t>(c)] = 1;
    }
    if (s.protocol.protocol == Protocol::kTracking) {
      std::fill(center.begin(), center.end(), s.protocol.reference);
      std::fill(counted.begin(), counted.end(), 0);
      for (int c : s.controlled) counted[static_cast<size_t>(c)] = 1;
    }
    double sum = 0;
    for (double v : ChunkValues(N, [&](std::int64_t begin, std::int64_t end) {
           return stride == 2 ? SquaredDeviationsOfChunk<2>(y, stride, center.data(), counted.data(), begin, end)
                              : SquaredDeviationsOfChunk<0>(y, stride, center.data(), counted.data(), begin, end);
         }))
      sum += v;
    disagreement.push_back(std::sqrt(sum));
    if (o.record_states) {
      for (Eigen::Index i = 0; i < N; ++i)
        for (Eigen::Index c = 0; c < n; ++c) x.push_back(y[i * stride + c]);
      u_now.resize(static_cast<size_t>(N * k));
      rhs.Inputs(y, u_now.data());
      u.insert(u.end(), u_now.begin(), u_now.end());
    }
  }

  void Finish(NetworkTrajectory* out) {
    const auto R = static_cast<Eigen::Index>(t.size());
    out->t = Eigen::Map<Eigen::VectorXd>(t.data(), R);
    out->disagreement = Eigen::Map<Eigen::VectorXd>(disagreement.data(), R);
    out->summary = Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(summary.data(), R, 3 * n);
    if (o.record_states) {
      out->x = Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(x.data(), R, N * n);
      out->u = Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(u.data(), R, N * k);
    }
  }
};

bool Diverged(double max_abs, double bound, double t, NetworkTrajectory* out) {
  if (max_abs <= bound) return false;
  out->diverged = true;
  out->message = std::isfinite(max_abs)
                     ? fmt::format("the network diverged at t = {:.6g} s (max |x| {:.3g} > {:.3g})", t, max_abs, bound)
                     : fmt::format("the network diverged at t = {:.6g} s (a state is not finite)", t);
  return true;
}

// Classical RK4, fused: no stage derivative is stored. On the linear closed loop without an
// external input (an autonomous affine f) the step takes the Horner form of core/integrators.h,
// whose last pass also tests for divergence, and the effort takes the trapezoid rule over the
// steps (second order: its stage states are not RK4's). Otherwise the effort takes the stages'
// RK4 weights, ya/yb hold the stage states, acc the running y + h/6 (k1 + 2 k2 + 2 k3) until the
// last stage writes y itself (the stage-4 pass gathers ya only, so y may be overwritten in place).
template <typename Rhs>
void IntegrateRk4(const NetworkSimulationOptions& o, const Rhs& rhs, LargeBuffer& y, Recorder& rec, NetworkTrajectory* out) {
  const auto steps = static_cast<Eigen::Index>(std::llround(o.t_end / o.step));
  const double h = o.t_end / static_cast<double>(steps);
  const auto M = static_cast<Eigen::Index>(y.size());
  const bool horner = std::is_same_v<Rhs, LinearRhs> && rhs.excitation == nullptr;
  // Staggered against y (stagger 0) and each other: each pass reads one while it writes another
  // (core/large_buffer.h).
  LargeBuffer ya(y.size(), 1), yb(y.size(), 2), acc(horner ? 0 : y.size(), 3);
  double* Y = y.data();
  double* A = ya.data();
  double* B = yb.data();
  double* S = acc.data();
  std::vector<double> partial;
  auto stage = [&](double time, const double* input, auto&& op) {
    return Stage(rhs, time, input, nullptr, partial, op);
  };
  auto stage_into = [&](double time, const double* input, const double* output, auto&& op) {
    return Stage(rhs, time, input, output, partial, op);
  };
  const double bound = o.divergence_bound;
  LeftPointTrapezoid horner_effort;  // Horner's effort: the trapezoid rule over the steps
  rec.Record(0.0, Y, rhs);
  for (Eigen::Index step = 0; step < steps; ++step) {
    // Stage times t, t + h/2, t + h/2, t + h (they matter only to a time-dependent excitation).
    const double t0 = static_cast<double>(step) * h, t1 = static_cast<double>(step + 1) * h;
    double effort = 0;
    bool beyond = false;  // some |y_p| > bound or not finite
    if (horner) {
      const StageSums sums = HornerRk4Step(t0, t1, Y, A, B, stage_into, [bound](std::int64_t, auto v) {
        return CountBeyond(v, bound);  // a NaN fails the test too
      });
      effort = sums.effort;
      horner_effort.StepStart(h, effort);
      beyond = sums.op > 0;
    } else {
      effort = FusedRk4Step(t0, t1, Y, A, B, S, stage);
      beyond = MaxAbs(Y, M) > bound;
    }
    out->control_effort += h * effort;
    out->steps = step + 1;
    out->evaluations += 4;
    if (beyond && Diverged(MaxAbs(Y, M), bound, t1, out)) return;
    if ((step + 1) % o.record_every == 0 || step + 1 == steps) rec.Record(t1, Y, rhs);
  }
  if (horner && steps > 0) {
    // The left-point sum h (e_0 + ... + e_{N-1}) becomes the trapezoidal one with e_N, the effort
    // at the end: one more evaluation, its derivative unused.
    const double effort_end = stage_into(o.t_end, Y, nullptr, [](std::int64_t, double) {}).effort;
    out->control_effort += horner_effort.Finish(h, effort_end);
    out->control_effort_error = horner_effort.estimate().Estimate();
    ++out->evaluations;
  }
  out->message = fmt::format("rk4: {} steps of {:g} s", steps, h);
}

// The network in this process behind the fused drivers' operations (core/dormand_prince.h,
// core/taylor_integrator.h).
template <typename Rhs>
struct LocalOps {
  const Rhs& rhs;
  std::vector<double>& partial;
  std::int64_t M;
  const NetworkSimulationOptions& o;
  Recorder& rec;
  NetworkTrajectory* out;
  const Rhs* linear = nullptr;  // the linear part of rhs (Taylor)
  template <typename Op>
  StageSums stage(double t, const double* input, Op&& op) { return Stage(rhs, t, input, nullptr, partial, op); }
  template <typename Op>
  StageSums linear_stage(const double* input, const double* output, Op&& op) {
    return Stage(*linear, 0.0, input, output, partial, op);
  }
  template <typename G>
  void for_each(G&& g) { ForEach(M, g); }
  template <typename G>
  double sum(G&& g) { return Sum(M, g); }
  double global(double v) { return v; }
  bool accept(double t, const double* Y, Eigen::Index accepted) {
    out->steps = accepted;
    if (Diverged(MaxAbs(Y, M), o.divergence_bound, t, out)) return true;
    if (accepted % o.record_every == 0 || t >= o.t_end) rec.Record(t, Y, rhs);
    return false;
  }
};

// Adaptive Dormand-Prince 5(4) (core/dormand_prince.h) on the whole network in this process.
template <typename Rhs>
void IntegrateDp45(const NetworkSimulationOptions& o, const Rhs& rhs, LargeBuffer& y, Recorder& rec, NetworkTrajectory* out) {
  const auto M = static_cast<std::int64_t>(y.size());
  std::vector<LargeBuffer> kv;
  for (int s = 0; s < 7; ++s) kv.emplace_back(y.size(), s + 1);  // staggered (core/large_buffer.h)
  LargeBuffer ya(y.size(), 8), yb(y.size(), 9);
  double* K[7];
  for (int s = 0; s < 7; ++s) K[s] = kv[static_cast<size_t>(s)].data();
  std::vector<double> partial;
  LocalOps<Rhs> ops{rhs, partial, M, o, rec, out};
  rec.Record(0.0, y.data(), rhs);
  const Dp45Settings settings = Dp45SettingsFor(o, static_cast<double>(M));
  const Dp45Summary r = IntegrateDp45Fused(settings, y.data(), K, ya.data(), yb.data(), ops);
  out->evaluations = r.evaluations;
  out->rejected_steps = r.rejected;
  out->control_effort = r.effort;
  switch (r.status) {
    case Dp45Summary::Status::kDone:
      out->message = fmt::format("dp45: {} steps ({} rejected), {} evaluations, rtol {:g}, atol {:g}", r.accepted,
                                 r.rejected, r.evaluations, o.rtol, o.atol);
      break;
    case Dp45Summary::Status::kStopped:  // the record said why
      break;
    case Dp45Summary::Status::kNotFinite:
      Diverged(HUGE_VAL, o.divergence_bound, r.t, out);
      break;
    case Dp45Summary::Status::kStepTooSmall:
      out->diverged = true;
      out->message = Dp45StepTooSmallMessage(r, settings);
      break;
  }
}

// The adaptive Taylor integrator (core/taylor_integrator.h) on the linear closed loop in this
// process: terms after the first are M v, the network's evaluation without its offsets.
void IntegrateTaylor(const NetworkSimulationOptions& o, const LinearRhs& rhs, LargeBuffer& y, Recorder& rec,
                     NetworkTrajectory* out) {
  const auto M = static_cast<std::int64_t>(y.size());
  LargeBuffer sum(y.size(), 1), v0(y.size(), 2), v1(y.size(), 3);  // staggered (core/large_buffer.h)
  LinearRhs linear = rhs;
  linear.linear_part = true;
  std::vector<double> partial;
  LocalOps<LinearRhs> ops{rhs, partial, M, o, rec, out, &linear};
  rec.Record(0.0, y.data(), rhs);
  const TaylorSettings settings = TaylorSettingsFor(o, static_cast<double>(M), rhs.net.InfinityNormBound());
  const TaylorSummary r = IntegrateTaylorFused(settings, y.data(), sum.data(), v0.data(), v1.data(), ops);
  out->evaluations = r.evaluations;
  out->rejected_steps = r.rejected;
  out->control_effort = r.effort;
  out->control_effort_error = TrapezoidErrorEstimate::ErrorOf(r.effort_difference);
  switch (r.status) {
    case TaylorSummary::Status::kDone:
      out->message = fmt::format("taylor: {} steps of up to {:.4g} s ({} rejected), {} evaluations ({}-{} terms a step), "
                                 "rtol {:g}, atol {:g}",
                                 r.accepted, r.h, r.rejected, r.evaluations, r.min_terms, r.max_terms, o.rtol, o.atol);
      break;
    case TaylorSummary::Status::kStopped:  // the record said why
      break;
    case TaylorSummary::Status::kNotFinite:
      Diverged(HUGE_VAL, o.divergence_bound, r.t, out);
      break;
    case TaylorSummary::Status::kStepTooSmall:
      out->diverged = true;
      out->message = TaylorStepTooSmallMessage(r, settings);
      break;
  }
}

template <typename Rhs>
NetworkTrajectory Integrate(const NetworkSimulationOptions& o, const NetworkSystem& system, const Rhs& rhs,
                            const Eigen::Ref<const Eigen::VectorXd>& y0) {
  LargeBuffer y(static_cast<size_t>(y0.size()));
  std::copy(y0.data(), y0.data() + y0.size(), y.data());
  NetworkTrajectory out;
  Recorder rec{system, o, rhs.num_agents(), system.n, system.k, rhs.values_per_agent(), {}, {}, {}, {}, {}, {}};
  if (o.integrator == Integrator::kRk4) {
    IntegrateRk4(o, rhs, y, rec, &out);
  } else if (o.integrator == Integrator::kDormandPrince45) {
    IntegrateDp45(o, rhs, y, rec, &out);
  } else if constexpr (std::is_same_v<Rhs, LinearRhs>) {
    IntegrateTaylor(o, rhs, y, rec, &out);  // SimulateNetwork refused it for other agents
  }
  rec.Finish(&out);
  return out;
}

}  // namespace

NetworkTrajectory SimulateNetwork(const NetworkSimulationOptions& options, const NetworkSystem& system,
                                  const Eigen::Ref<const Eigen::VectorXd>& x0) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  if (system.n > 64 || system.k > 16) throw InputError("network agents are limited to 64 states and 16 inputs");
  const Eigen::Index N = system.graph->num_nodes(), n = system.n;
  if (x0.size() != N * n) {
    throw InputError(fmt::format("{} initial values for {} agents of {} states", x0.size(), N, n));
  }
  if (options.integrator == Integrator::kTaylor) {
    // Its series is that of an autonomous affine system: a linear closed loop, no input in time.
    if (system.linear == nullptr) {
      throw InputError("NetworkSimulationOptions::integrator taylor needs linear agents (the compact linear closed loop); these agents are "
                       "nonlinear or take integral action: use rk4 or dp45");
    }
    if (system.excitation.enabled()) {
      throw InputError(fmt::format("NetworkSimulationOptions::integrator taylor takes no external input (MultisineExcitation::amplitude {:g} is time-dependent): use "
                                   "rk4 or dp45",
                                   system.excitation.amplitude));
    }
  }
  // The excitation's frequencies and phases, drawn once for the run (N k C pairs).
  std::unique_ptr<MultisineTable> excitation;
  if (system.excitation.enabled()) {
    if (!system.excitation.IsValid(&error)) throw InputError(error);
    excitation = std::make_unique<MultisineTable>(system.excitation, N, system.k);
  }
  if (system.linear != nullptr) {
    if (system.linear->num_agents() != N || system.linear->n() != n || system.linear->k() != system.k) {
      throw InputError("the linear network does not match the network system's graph and sizes");
    }
    LargeBuffer far(static_cast<size_t>(system.linear->far_values()));
    // RK4's Horner passes and Taylor's terms write their successor's input (Stage's output).
    const bool gather_in_pass = options.integrator != Integrator::kDormandPrince45 && excitation == nullptr &&
                                system.linear->near_far();
    InPassGather in_pass{LargeBuffer(gather_in_pass ? far.size() : 0)};
    LinearRhs rhs{*system.linear, excitation.get(), &far};
    if (gather_in_pass) rhs.in_pass = &in_pass;
    return Integrate(options, system, rhs, x0);
  }
  if (static_cast<Eigen::Index>(system.f.size()) != N) {
    throw InputError(fmt::format("{} agent models for {} graph nodes", system.f.size(), N));
  }
  NetworkRhs rhs(system);
  rhs.excitation = excitation.get();
  Eigen::VectorXd y = Eigen::VectorXd::Zero(N * rhs.stride);
  for (Eigen::Index i = 0; i < N; ++i) y.segment(i * rhs.stride, n) = x0.segment(i * n, n);
  return Integrate(options, system, rhs, y);
}

NetworkTrajectory SimulateNetwork(const NetworkSimulationOptions& options, const NetworkSystem& system,
                                  const std::vector<Eigen::VectorXd>& x0) {
  const Eigen::Index n = system.n;
  Eigen::VectorXd flat(static_cast<Eigen::Index>(x0.size()) * n);
  for (size_t i = 0; i < x0.size(); ++i) {
    if (x0[i].size() != n) throw InputError(fmt::format("agent {}: {} initial values, expected {}", i, x0[i].size(), n));
    flat.segment(static_cast<Eigen::Index>(i) * n, n) = x0[i];
  }
  return SimulateNetwork(options, system, flat);
}

TrajectoryMetrics ComputeMetrics(const NetworkTrajectory& tr, const NetworkSystem& s) {
  TrajectoryMetrics m;
  const Eigen::Index R = tr.t.size();
  if (R < 2) return m;
  const double d0 = tr.disagreement[0];
  m.disagreement_ratio = d0 > 0 ? tr.disagreement[R - 1] / d0 : 0.0;
  // Least-squares slope of log ||eta|| over the second half of the run in time (early beats between
  // modes make the start a poor guide to the asymptotic rate; adaptive steps are not uniform).
  const double t_half = 0.5 * (tr.t[0] + tr.t[R - 1]);
  double st = 0, sl = 0, stt = 0, stl = 0;
  Eigen::Index cnt = 0;
  for (Eigen::Index r = 0; r < R; ++r) {
    if (tr.t[r] < t_half || !(tr.disagreement[r] > 0)) continue;
    const double t = tr.t[r], l = std::log(tr.disagreement[r]);
    st += t;
    sl += l;
    stt += t * t;
    stl += t * l;
    ++cnt;
  }
  const double denom = cnt * stt - st * st;
  m.decay_rate_fit = (cnt >= 2 && denom > 0) ? -(cnt * stl - st * sl) / denom : 0.0;
  m.settling_time = std::numeric_limits<double>::infinity();
  for (Eigen::Index r = R - 1; r >= 0; --r) {
    if (tr.disagreement[r] > 0.02 * d0) {
      m.settling_time = r + 1 < R ? tr.t[r + 1] : std::numeric_limits<double>::infinity();
      break;
    }
    if (r == 0) m.settling_time = 0;
  }
  if (s.protocol.protocol == Protocol::kTracking) {
    const Eigen::Index N = s.graph->num_nodes(), tail = std::max<Eigen::Index>(1, R / 10);
    if (tr.x.rows() == R) {
      for (Eigen::Index i = 0; i < N; ++i)
        for (int c : s.controlled) {
          const Eigen::Index col = i * s.n + c;
          m.tracking_error = std::max(m.tracking_error, std::abs(tr.x(R - 1, col) - s.protocol.reference));
          m.offset = std::max(m.offset, std::abs(tr.x.col(col).tail(tail).mean() - s.protocol.reference));
        }
    } else {
      // Without per-agent records: the extremes over agents bound both (the offset from above).
      for (int c : s.controlled) {
        const auto lo = tr.summary.col(3 * c + 1), hi = tr.summary.col(3 * c + 2);
        const double x0 = s.protocol.reference;
        m.tracking_error = std::max({m.tracking_error, std::abs(lo[R - 1] - x0), std::abs(hi[R - 1] - x0)});
        m.offset = std::max({m.offset, std::abs(lo.tail(tail).mean() - x0), std::abs(hi.tail(tail).mean() - x0)});
      }
    }
  }
  return m;
}

}  // namespace mfdc
