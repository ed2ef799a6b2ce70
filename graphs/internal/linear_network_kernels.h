#pragma once
// LinearNetwork's near/far kernel (graphs/linear_network.h, EvaluateNearFarBlockWith), on the
// vectors of core/simd.h. Internal to the graphs layer: included by the translation units that
// instantiate the kernel with their stage ops (graphs/linear_network.cpp,
// graphs/network_simulation.cpp) and by the test that compares the portable build of it with the
// vector one; not installed.

#include <algorithm>
#include <cassert>
#include <cstdint>
#include <cstring>
#include <type_traits>

#include "core/integrators.h"
#include "core/simd.h"
#include "graphs/linear_network.h"
#include "graphs/near_far_adjacency.h"

namespace mfdc {

template <typename Op>
StageSums LinearNetwork::EvaluateNearFarBlockWith(const double* x, const double* far, std::int64_t begin, std::int64_t end,
                                                  Op&& op) const {
  return WithOffsetCount(layout_->num_offsets(),
                         [&](auto count) { return NearFarPairs<decltype(count)::value>(x, far, begin, end, op); });
}

// The plain pairs (two states, one input, common B and K) on the near/far layout. The block's far
// values are summed into a table first; then, with a common gain, u_i = K e_i + (far sum) needs
// only z_j = K x_j of the neighbours:
//   u_i = sum_s m_is z_{i + o_s} - d_i z_i + (far sum),  dx_i = A_i x_i + B u_i,
// with A_i's diagonal and off-diagonal entries as two vectors, four agents to a vector of states.
// Where the stencil lies within 8 agents (a ring lattice's, a Watts-Strogatz graph's), eight
// agents go at a time, one lane each: z of agents i - 8 .. i + 15 sits in three vectors, each
// agent's state is loaded once (for its z and its own A_i x_i), and z_{i + o_s} of the eight is
// one permute of two of them (simd::Permute), selected lane by lane by the agents' mask bits.
// That halves the stencil's work against summing the neighbours' state pairs (the measured gain:
// docs/performance.md, Choices behind the kernels). Other stencils (a grid's +-W) take four agents at a time, each offset
// one load of the four neighbours' states: e = sum_s m_s x_{i + o_s} - d_i x_i, u = K e + (far
// sum). Rows whose stencil would read outside the network, and a block's last agents, go one by
// one.
template <int kS, typename Op>
StageSums LinearNetwork::NearFarPairs(const double* x, const double* far, std::int64_t begin, std::int64_t end, Op& shared_op) const {
  using simd::Double2;
  using simd::Shuffle;
  // Four two-state agents (x_i1, x_i2, x_{i+1}1, ..., x_{i+3}2): the eight values a stage op takes
  // at once (core/integrators.h).
  using FourPairs = StageLanes;
  using FourValues = simd::Double4;
  using FourPairLanes = simd::Int64x8;
  // The kernel's own copy of the op, and the layout's pointers in locals: the op's stores may
  // alias anything the compiler cannot see is local, so what lives behind a reference or in the
  // layout would be loaded again after every store.
  std::remove_cvref_t<Op> op = shared_op;
  const NearFarAdjacency& g = *layout_;
  assert(near_far() && (far != nullptr || g.far_entries() == 0) && begin % block_ == 0 && end - begin <= block_ && end <= N_);
  double far_sum[kMaxNetworkBlockAgents];
  g.SumFarOfBlock(begin / block_, far, far_sum);
  std::int64_t offset[kS > 0 ? kS : 1];
  for (int s = 0; s < kS; ++s) offset[s] = g.offsets()[s];
  const std::uint8_t* mask = g.row_mask();
  const std::uint8_t* degree = g.degree();
  const double k0 = K_[0], k1 = K_[1], b0 = B_[0], b1 = B_[1];
  const double* A = A_.data();
  const FourPairs K = {k0, k1, k0, k1, k0, k1, k0, k1}, B = {b0, b1, b0, b1, b0, b1, b0, b1};
  FourPairs squares{};  // u^2: the eight-agent groups' one lane an agent, the four-agent ones' two
  StageSums sums;
  auto one_agent = [&](std::int64_t i) {
    const Double2* X = reinterpret_cast<const Double2*>(x);
    const Double2 xi = X[i];
    const Double2 e = NearSum<kS>(X, i, g.offsets(), mask[i]) - static_cast<double>(degree[i]) * xi;
    const double u = k0 * e[0] + k1 * e[1] + far_sum[i - begin];
    sums.effort += u * u;
    const double* Ai = A + 4 * i;
    const double values[2] = {Ai[0] * xi[0] + Ai[1] * xi[1] + b0 * u, Ai[2] * xi[0] + Ai[3] * xi[1] + b1 * u};
    sums.op += ApplyStageOp(op, 2 * i, values, 2);
  };
  // dx = A_i x_i + B u_i of the four agents from i (states xi, each agent's u in both its lanes),
  // handed to the op.
  auto four_agents = [&](std::int64_t i, const FourPairs& xi, const FourPairs& u) {
    // A_i is the pass's largest stream (32 bytes an agent), and the hardware prefetchers do not
    // keep ahead of it: the step gains from asking for its two lines 4 KiB ahead here, on huge
    // pages too (bench: NetworkRk4Step/1000000, README).
    simd::Prefetch(A + 4 * i + 512);
    simd::Prefetch(A + 4 * i + 520);
    const FourPairs a01 = simd::LoadWindow<FourPairs>(A + 4 * i), a23 = simd::LoadWindow<FourPairs>(A + 4 * i + 8);
    const FourPairs diagonal = Shuffle<0, 3, 4, 7, 8, 11, 12, 15>(a01, a23);
    const FourPairs off_diagonal = Shuffle<1, 2, 5, 6, 9, 10, 13, 14>(a01, a23);
    const FourPairs dx = diagonal * xi + off_diagonal * Shuffle<1, 0, 3, 2, 5, 4, 7, 6>(xi, xi) + B * u;
    sums.op += ApplyStageOp8(op, 2 * i, dx);
  };
  const bool within_eight = kS > 0 && offset[0] >= -8 && offset[kS > 0 ? kS - 1 : 0] <= 8;  // offsets ascend
  std::int64_t lo, hi;  // the vector groups' agents
  if (within_eight) {
    // z_j = K x_j of the eight agents from j, one lane each; their states into xa and xb.
    auto z_of = [&](std::int64_t j, FourPairs& xa, FourPairs& xb) {
      xa = simd::LoadWindow<FourPairs>(x + 2 * j);
      xb = simd::LoadWindow<FourPairs>(x + 2 * j + 8);
      const FourPairs ta = K * xa, tb = K * xb;
      return Shuffle<0, 2, 4, 6, 8, 10, 12, 14>(ta, tb) + Shuffle<1, 3, 5, 7, 9, 11, 13, 15>(ta, tb);
    };
    // z_{i + l + o_s}, lane l: lane l + o_s of (z_i.., z_{i+8}..) or l + 8 + o_s of (z_{i-8}.., z_i..).
    FourPairLanes pick[kS > 0 ? kS : 1];
    for (int s = 0; s < kS; ++s) {
      for (int l = 0; l < 8; ++l) pick[s][l] = l + (offset[s] >= 0 ? offset[s] : 8 + offset[s]);
    }
    const FourPairLanes agent_byte = {0, 8, 16, 24, 32, 40, 48, 56};  // lane -> its agent's byte of a word
    // Eight agents from i read the states of i - 8 .. i + 15: within the network from 8 to N - 16.
    lo = std::min<std::int64_t>(end, std::max<std::int64_t>(begin, 8));
    hi = lo + std::max<std::int64_t>(0, std::min<std::int64_t>(end, N_ - 16) - lo) / 8 * 8;
    for (std::int64_t i = begin; i < lo; ++i) one_agent(i);
    FourPairs xa{}, xb{}, next_a, next_b, unused_a, unused_b, z_before{}, z{};
    if (hi > lo) z_before = z_of(lo - 8, unused_a, unused_b), z = z_of(lo, xa, xb);
    for (std::int64_t i = lo; i < hi; i += 8) {
      const FourPairs z_after = z_of(i + 8, next_a, next_b);
      FourPairLanes m, d;
      StencilLanes<8>(mask, degree, i, agent_byte, m, d);
      FourPairs u = -simd::Convert<FourPairs>(d) * z;
      for (int s = 0; s < kS; ++s) {
        const FourPairs zs = offset[s] >= 0 ? simd::Permute(z, z_after, pick[s]) : simd::Permute(z_before, z, pick[s]);
        u += simd::Select((m & (std::int64_t{1} << s)) != 0, zs, FourPairs{});
      }
      u += simd::LoadWindow<FourPairs>(far_sum + (i - begin));
      squares += u * u;
      four_agents(i, xa, Shuffle<0, 0, 1, 1, 2, 2, 3, 3>(u, u));
      four_agents(i + 4, xb, Shuffle<4, 4, 5, 5, 6, 6, 7, 7>(u, u));
      z_before = z;
      z = z_after;
      xa = next_a;
      xb = next_b;
    }
  } else {
    const FourPairLanes agent_byte = {0, 0, 8, 8, 16, 16, 24, 24};  // lane -> its agent's byte of a word
    const auto span = g.GroupSpan(begin, end, 4);
    lo = span.first, hi = span.second;
    for (std::int64_t i = begin; i < lo; ++i) one_agent(i);
    for (std::int64_t i = lo; i < hi; i += 4) {
      FourPairLanes m, d;
      StencilLanes<4>(mask, degree, i, agent_byte, m, d);
      const FourPairs xi = simd::LoadWindow<FourPairs>(x + 2 * i);
      FourPairs e = -simd::Convert<FourPairs>(d) * xi;
      for (int s = 0; s < kS; ++s) {
        const FourPairs xs = simd::LoadWindow<FourPairs>(x + 2 * (i + offset[s]));
        e += simd::Select((m & (std::int64_t{1} << s)) != 0, xs, FourPairs{});
      }
      const FourPairs ke = K * e;
      const FourValues f = simd::LoadWindow<FourValues>(far_sum + (i - begin));
      const FourPairs u = ke + Shuffle<1, 0, 3, 2, 5, 4, 7, 6>(ke, ke) + Shuffle<0, 0, 1, 1, 2, 2, 3, 3>(f, f);
      squares += u * u;
      four_agents(i, xi, u);
    }
  }
  for (std::int64_t i = hi; i < end; ++i) one_agent(i);
  double lanes = 0;
  for (int l = 0; l < 8; ++l) lanes += squares[l];
  sums.effort += (within_eight ? 1.0 : 0.5) * lanes;
  return sums;
}

}  // namespace mfdc
