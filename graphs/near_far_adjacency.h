#pragma once
// A unit-weight adjacency laid out for the neighbour sums s_i = sum_j a_ij x_j of a large network,
// where compressed rows are slow for two reasons. The rows have uneven lengths (3 to 11 on a
// Watts-Strogatz graph, k = 6, p = 0.1), so the end of each row's loop is a mispredicted branch;
// and the rewired edges point anywhere, so each of them is a load that waits out a memory latency.
// On 10^6 agents one right-hand side takes 5-7 ms by rows and about 2.5-2.8 ms in this layout
// (bench: --benchmark_filter=NetworkEvaluation).
//
// Near entries, |j - i| <= kNearReach and at most `width` per row, are a row's pattern: its
// `width` offsets j - i in column order, a row with fewer filling its other slots with 0, the
// agent itself; self_weight_i = d_i + (the unused slots) corrects for them:
//   sum_j a_ij x_j - d_i x_i = sum_{slots s} x_{i + o_s} - self_weight_i x_i + (the far part).
// The rows of a lattice, a grid or a small world share few patterns (a ring lattice one, a
// Watts-Strogatz graph the subsets of its lattice's), so a row stores a one-byte id into a
// dictionary of the kMaxPatterns commonest (id 0 is the empty pattern: a row whose pattern is not
// in the dictionary has all its entries far). Each slot is one load from a window of the state
// that is in cache, and every row has the same length: the sum is branch-free, and the graph
// costs two bytes per agent plus its far entries.
//
// Far entries (the rest) are grouped by the evaluation block of their destination i (`block`
// agents, the block of the integrators' passes) and, within a block, by source j. Gather(v, far)
// writes v(j) for every far entry into its slot in source order: the state is read in order and
// each block's slots are written one after the other, so no load waits on memory. A block's
// evaluation then adds its far values into a table local to the block (far_target: i minus the
// block's first agent). The far values' sum is in slot order, fixed by the graph: the same for
// any thread count.
//
// Width: the one of 1..kMaxWidth with the fewest bytes, a slot costing about a load and an entry that does not fit costing a far entry's 4 + 4 + 2 index bytes and its value
// written and read.

#include <cstdint>
#include <type_traits>
#include <vector>

#include "core/parallel_for.h"
#include "graphs/graph.h"

namespace mfdc {

/// Agents from which the kernels take this layout by default: below, the rows fit in cache.
inline constexpr std::int64_t kNearFarMinAgents = 65536;

class NearFarAdjacency {
 public:
  static constexpr int kMaxWidth = 8;
  /// Agents within this distance of i are near: their states are a window of 2 x 8192 agents
  /// (256 KiB for two states) around agent i's, in cache while the pass moves along.
  static constexpr std::int64_t kNearReach = 8192;

  /// Whether `adjacency` can be laid out so: every weight is 1 and d_i + kMaxWidth <= 255 (the
  /// self weights are one byte).
  static bool Applicable(const Graph::Adjacency& adjacency);

  /// The layout of `adjacency` (Applicable must hold) for evaluation blocks of `block` agents
  /// (1..65536: far_target is 16 bits).
  NearFarAdjacency(const Graph::Adjacency& adjacency, std::int64_t block);

  std::int64_t num_agents() const { return N_; }
  int width() const { return width_; }
  std::int64_t block() const { return block_; }
  static constexpr int kMaxPatterns = 256;
  /// The dictionary of row patterns: width offsets j - i each, pattern after pattern (pattern 0
  /// all zero).
  const std::int16_t* patterns() const { return patterns_.data(); }
  int num_patterns() const { return static_cast<int>(patterns_.size()) / width_; }
  /// Each agent's pattern id (N).
  const std::uint8_t* row_pattern() const { return row_pattern_.data(); }
  /// Agent i's width offsets.
  const std::int16_t* offsets(std::int64_t i) const { return patterns_.data() + row_pattern_[static_cast<size_t>(i)] * width_; }
  /// d_i plus the agent's unused slots (N).
  const std::uint8_t* self_weight() const { return self_weight_.data(); }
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
    for (std::int64_t q = block_start(b); q < block_start(b + 1); ++q) sums[target[q]] += far[q];
  }
  /// Bytes one evaluation reads of this layout: the pattern ids and self weights, and per far entry
  /// its source, slot and target indices.
  double IndexBytes() const;

  /// far[slot] = value(j) for every far entry (i, j); far has far_entries() values. In parallel.
  template <typename Value>
  void Gather(Value&& value, double* far) const {
    const std::int64_t M = far_entries(), chunk = 1 << 15;
    parallel_for(0, (M + chunk - 1) / chunk, [&](std::int64_t c) {
      const std::int64_t end = std::min(M, (c + 1) * chunk);
      for (std::int64_t q = c * chunk; q < end; ++q) far[far_slot_[static_cast<size_t>(q)]] = value(far_source_[static_cast<size_t>(q)]);
    }, false, 4);
  }

 private:
  std::int64_t N_, block_;
  int width_ = 1;
  std::vector<std::int16_t> patterns_;
  std::vector<std::uint8_t> row_pattern_;
  std::vector<std::uint8_t> self_weight_;
  // In source order: each far entry's source j and its slot.
  std::vector<std::int32_t> far_source_, far_slot_;
  std::vector<std::uint16_t> far_target_;
  std::vector<std::int64_t> block_start_;
};

/// The sum of agent i's kW slots, sum_s xi[o_s] (xi points at agent i's value), as a balanced
/// tree: no chain of kW dependent additions. T: a double, or a vector type holding one agent's
/// values.
template <int kW, typename T>
inline T SumSlots(const T* xi, const std::int16_t* o) {
  if constexpr (kW == 1) {
    return xi[o[0]];
  } else {
    return SumSlots<kW / 2>(xi, o) + SumSlots<kW - kW / 2>(xi, o + kW / 2);
  }
}

/// f(std::integral_constant<int, width>{}) for width in 1..kMaxWidth: kernels with the width
/// fixed at compile time.
template <typename F>
decltype(auto) WithWidth(int width, F&& f) {
  switch (width) {
    case 1: return f(std::integral_constant<int, 1>{});
    case 2: return f(std::integral_constant<int, 2>{});
    case 3: return f(std::integral_constant<int, 3>{});
    case 4: return f(std::integral_constant<int, 4>{});
    case 5: return f(std::integral_constant<int, 5>{});
    case 6: return f(std::integral_constant<int, 6>{});
    case 7: return f(std::integral_constant<int, 7>{});
    default: static_assert(NearFarAdjacency::kMaxWidth == 8); return f(std::integral_constant<int, 8>{});
  }
}

}  // namespace mfdc
