#pragma once
// A unit-weight adjacency laid out for the neighbour sums s_i = sum_j a_ij x_j of a large network,
// where compressed rows are slow for two reasons. The rows have uneven lengths (3 to 11 on a
// Watts-Strogatz graph, k = 6, p = 0.1), so the end of each row's loop is a mispredicted branch;
// and the rewired edges point anywhere, so each of them is a load that waits out a memory latency.
//
// Near entries are those at one of a few offsets o_s = j - i shared by the whole graph, its
// stencil: the commonest offsets within kNearReach (a ring lattice's -k/2..k/2, a grid's -1, 1 and
// -W, W; a Watts-Strogatz graph keeps its lattice's). A row stores which of them it has, one bit per
// offset in one byte, and its degree d_i in another:
//   sum_j a_ij x_j - d_i x_i = sum_s m_is x_{i + o_s} - d_i x_i + (the far part),  m_is in {0, 1}.
// The sum has no branch and every row the same length, and a group of consecutive agents shares
// its loads: for each offset, the states of agents i + o_s .. i + o_s + 3 are one contiguous
// load, which the mask bits select lane by lane (LinearNetwork's kernel, graphs/internal/linear_network_kernels.h,
// takes eight agents' z_j = K x_j per 512-bit vector where the stencil lies within 8 agents, else
// four two-state agents; the Laplacian product eight agents). The graph
// then costs two bytes per agent plus its far entries, and a large network's right-hand side
// takes markedly less time than by rows (bench: --benchmark_filter=NetworkEvaluation).
//
// Far entries (the rest) have slots grouped by the evaluation block of their destination i
// (`block` agents, the block of the integrators' passes) and, within a block, in source order.
// Gather(v, far) writes v(j) into every far entry's slot source block by source block: a source
// block's entries for one destination block have consecutive slots, so the block writes one run
// front to back for each destination block (N / block runs), its state in cache, and an entry
// costs a 2-byte source index. A block's evaluation then adds its far values into a table local
// to the block (far_target: i minus the block's first agent, 2 bytes). The far values' sum is in
// slot order, fixed by the graph: the same for any thread count.
//
// Stencil: an offset is kept when the entries it serves, each saving a far entry's 2 + 2 index
// bytes and its value written and read, outweigh what it costs every agent (a quarter of a vector
// load and a mask test), at most kMaxOffsets of them, the commonest first.

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <utility>
#include <vector>

#include "core/parallel_for.h"
#include "graphs/graph.h"

namespace mfdc {

/// Agents from which the kernels take this layout by default. It is faster than the rows even
/// when they fit in cache, for want of the rows' mispredicted loop ends (bench: NetworkRk4Step at
/// 10^3 to 10^5 agents); below, a step is microseconds either way and the small networks of the
/// paper's examples keep the rows' order of the sums.
inline constexpr std::int64_t kNearFarMinAgents = 4096;

class NearFarAdjacency {
 public:
  static constexpr int kMaxOffsets = 8;
  /// Offsets up to this distance may be near: the states the stencil reads are then a window of
  /// 2 x 8192 agents (256 KiB for two states) around agent i's, in cache while the pass moves on.
  static constexpr std::int64_t kNearReach = 8192;

  /// Whether `adjacency` can be laid out so: every weight is 1 and every degree at most 255 (the
  /// degrees are one byte).
  static bool Applicable(const Graph::Adjacency& adjacency);

  /// The layout of `adjacency` (Applicable must hold) for evaluation blocks of `block` agents
  /// (1..65536: far_target is 16 bits).
  NearFarAdjacency(const Graph::Adjacency& adjacency, std::int64_t block);

  std::int64_t num_agents() const { return N_; }
  std::int64_t block() const { return block_; }
  /// The stencil: num_offsets() offsets j - i, ascending (none of them 0).
  int num_offsets() const { return static_cast<int>(offsets_.size()); }
  const std::int16_t* offsets() const { return offsets_.data(); }
  /// Each agent's stencil bits (N): bit s set when a_{i, i + o_s} = 1.
  const std::uint8_t* row_mask() const { return row_mask_.data(); }
  /// Each agent's degree d_i = sum_j a_ij (N).
  const std::uint8_t* degree() const { return degree_.data(); }
  /// The agents [lo, hi) of [begin, end) that groups of `count` consecutive agents, from lo on,
  /// take without a bounds check (0 <= i + o_s and i + o_s < N for each of their agents i and
  /// every s; hi - lo a multiple of count). The vector kernels take the agents before lo and from
  /// hi on one by one.
  std::pair<std::int64_t, std::int64_t> GroupSpan(std::int64_t begin, std::int64_t end, std::int64_t count) const {
    std::int64_t lo = begin, hi = end;
    if (!offsets_.empty()) {
      lo = std::max(begin, -static_cast<std::int64_t>(offsets_.front()));
      hi = std::min(end, N_ - offsets_.back());
    }
    return {lo, lo + std::max<std::int64_t>(0, hi - lo) / count * count};
  }
  std::int64_t far_entries() const { return static_cast<std::int64_t>(far_target_.size()); }
  /// Far entries of block b: slots [block_start(b), block_start(b + 1)).
  std::int64_t block_start(std::int64_t b) const { return block_start_[static_cast<size_t>(b)]; }
  /// Destination of each slot, relative to its block's first agent (far_entries()).
  const std::uint16_t* far_target() const { return far_target_.data(); }
  /// sums[i - b block()] = the sum of far[slot] over block b's slots whose target is agent i, for
  /// the block's agents (sums holds block() values), in slot order.
  void SumFarOfBlock(std::int64_t b, const double* far, double* sums) const {
    const std::int64_t agents = std::min(block_, N_ - b * block_);
    for (std::int64_t i = 0; i < agents; ++i) sums[i] = 0;
    const std::uint16_t* target = far_target_.data();
    // A block's far values are a short stream (about 5,000 entries at 10^6 agents on a
    // Watts-Strogatz graph, p = 0.1) that the hardware prefetchers barely start on, so its loads
    // wait on memory that the passes' streams keep busy. Asked for 256 entries ahead, a line per
    // 8 entries, they are in cache when the sums reach them (bench: NetworkRk4Step/1000000, README).
    const std::int64_t last = block_start(b + 1);
    std::int64_t q = block_start(b);
    for (; q + 8 <= last; q += 8) {
      __builtin_prefetch(far + q + 256);
      for (int l = 0; l < 8; ++l) sums[target[q + l]] += far[q + l];
    }
    for (; q < last; ++q) sums[target[q]] += far[q];
  }
  /// Bytes one evaluation reads of this layout: the masks and degrees, per far entry its source
  /// and target indices, and the runs' and blocks' bounds.
  double IndexBytes() const;

  /// far[slot] = value(j) for every far entry (i, j); far has far_entries() values. In parallel.
  /// `states` is the array value(j) reads, `per_agent` values an agent (null: nothing to ask for).
  /// A source block's runs sweep its states once for each destination block (N / block sweeps of
  /// a few dozen entries each at 10^6 agents), which the hardware prefetchers do not follow: each
  /// entry waited on memory. Asked for a line at a time before the runs, the block's states are in
  /// cache for them, so an evaluation with its own gather (dp45's stages, the Krylov products)
  /// no longer waits on them (bench: NetworkEvaluation/1000000/10/1, README).
  template <typename Value>
  void Gather(Value&& value, const double* states, std::int64_t per_agent, double* far) const {
    parallel_for(0, (N_ + block_ - 1) / block_, [&](std::int64_t b) {
      if (states != nullptr) {
        const std::int64_t end = std::min(N_, (b + 1) * block_) * per_agent;
        for (std::int64_t p = b * block_ * per_agent; p < end; p += 8) __builtin_prefetch(states + p);
      }
      GatherSourcesOfBlock(b, value, far);
    }, false, 4);
  }
  /// Gather restricted to the far entries whose source j is one of evaluation block b's agents:
  /// far[slot] = value(j) for them. Serial; for a pass that has just written that block's values
  /// (each slot has one source, so the blocks may run on different threads). Run by run: the
  /// block's entries for one destination block fill consecutive slots.
  template <typename Value>
  void GatherSourcesOfBlock(std::int64_t b, Value&& value, double* far) const {
    const std::int64_t first = b * block_;
    for (std::int64_t r = source_run_start_[static_cast<size_t>(b)]; r < source_run_start_[static_cast<size_t>(b + 1)]; ++r) {
      double* to = far + run_slot_[static_cast<size_t>(r)];
      const std::int64_t lo = run_entry_[static_cast<size_t>(r)], n = run_entry_[static_cast<size_t>(r + 1)] - lo;
      const std::uint16_t* source = gather_source_.data() + lo;
      for (std::int64_t q = 0; q < n; ++q) to[q] = value(first + source[q]);
    }
  }

 private:
  std::int64_t N_, block_;
  std::vector<std::int16_t> offsets_;
  std::vector<std::uint8_t> row_mask_;
  std::vector<std::uint8_t> degree_;
  std::vector<std::uint16_t> far_target_;
  std::vector<std::int64_t> block_start_;
  // The gather's order (by source block, then slot): each entry's source j minus its block's
  // first agent. Runs of one source block's entries with consecutive slots: run r is entries
  // [run_entry_[r], run_entry_[r + 1]), its slots from run_slot_[r] on; source block b's runs are
  // [source_run_start_[b], source_run_start_[b + 1]).
  std::vector<std::uint16_t> gather_source_;
  std::vector<std::int64_t> run_entry_, run_slot_, source_run_start_;
};

/// The near sum of agent i, sum_s m_is x[i + o_s] (x points at agent 0's value; T: a double, or a
/// vector type holding one agent's values), for kS stencil offsets, one agent at a time: for the
/// rows a vector kernel cannot take (near the network's ends, a block's last few agents).
template <int kS, typename T>
inline T NearSum(const T* x, std::int64_t i, const std::int16_t* o, unsigned mask) {
  T sum{};
  for (int s = 0; s < kS; ++s) {
    // Read only where the bit is set: i + o_s may lie outside the network otherwise.
    if (mask >> s & 1U) sum += x[i + o[s]];
  }
  return sum;
}

/// The stencil bits and degrees (NearFarAdjacency::row_mask() and degree()) of kAgents (4 or 8)
/// consecutive agents from i, spread over the lanes of a vector of 64-bit integers for the vector
/// kernels: lane l belongs to the agent whose byte of a word agent_byte[l] selects (0, 8, ...).
/// `mask` holds that agent's bits in its low 8 (the next agents' above them: test bits below 8
/// only), `degree` its degree. The kernels pass the arrays' pointers, held in locals.
template <int kAgents, typename Lanes>
inline void StencilLanes(const std::uint8_t* row_mask, const std::uint8_t* row_degree, std::int64_t i, const Lanes& agent_byte,
                         Lanes& mask, Lanes& degree) {
  static_assert(kAgents == 4 || kAgents == 8);
  using Word = std::conditional_t<kAgents == 4, std::uint32_t, std::uint64_t>;
  Word m, d;
  std::memcpy(&m, row_mask + i, sizeof m);
  std::memcpy(&d, row_degree + i, sizeof d);
  mask = (Lanes{} + static_cast<std::int64_t>(m)) >> agent_byte;
  degree = ((Lanes{} + static_cast<std::int64_t>(d)) >> agent_byte) & 0xff;
}

/// f(std::integral_constant<int, S>{}) for S in 0..kMaxOffsets: kernels with the stencil's size
/// fixed at compile time.
template <typename F>
decltype(auto) WithOffsetCount(int count, F&& f) {
  static_assert(NearFarAdjacency::kMaxOffsets == 8);
  switch (count) {
    case 0: return f(std::integral_constant<int, 0>{});
    case 1: return f(std::integral_constant<int, 1>{});
    case 2: return f(std::integral_constant<int, 2>{});
    case 3: return f(std::integral_constant<int, 3>{});
    case 4: return f(std::integral_constant<int, 4>{});
    case 5: return f(std::integral_constant<int, 5>{});
    case 6: return f(std::integral_constant<int, 6>{});
    case 7: return f(std::integral_constant<int, 7>{});
    default: return f(std::integral_constant<int, 8>{});
  }
}

}  // namespace mfdc
