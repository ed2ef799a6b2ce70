#pragma once
// A unit-weight adjacency laid out for the neighbour sums s_i = sum_j a_ij x_j of a large network,
// where compressed rows are slow for two reasons. The rows have uneven lengths (3 to 11 on a
// Watts-Strogatz graph, k = 6, p = 0.1), so the end of each row's loop is a mispredicted branch;
// and the rewired edges point anywhere, so each of them is a load that waits out a memory latency.
// On 10^6 agents the row kernel takes 5-7 ms per evaluation where this layout takes about 2.5.
//
// Near entries, |j - i| <= kNearReach and at most `width` per row, go into a table of `width`
// int16 offsets j - i per agent. A row with fewer fills its other slots with 0, the agent itself,
// and self_weight_i = d_i + (the unused slots) corrects for them:
//   sum_j a_ij x_j - d_i x_i = sum_{slots s} x_{i + o_is} - self_weight_i x_i + (the far part).
// Each slot is one load from a window of the state that is in cache, and every row has the same
// length: the sum is branch-free.
//
// Far entries (the rest) are grouped by the evaluation block of their destination i (`block`
// agents, the block of the integrators' passes) and, within a block, by source j. Gather(v, far)
// writes v(j) for every far entry into its slot in source order: the state is read in order and
// each block's slots are written one after the other, so no load waits on memory. A block's
// evaluation then adds its far values into a table local to the block (far_target: i minus the
// block's first agent). The far values' sum is in slot order, fixed by the graph: the same for
// any thread count.
//
// Width: the one of 1..kMaxWidth with the fewest bytes, a slot costing its 2-byte offset (and its
// load) and an entry that does not fit costing a far entry's 4 + 4 + 2 index bytes and its value
// written and read.

#include <cstdint>
#include <vector>

#include "core/parallel_for.h"
#include "graphs/graph.h"

namespace mfdc {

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
  /// width offsets j - i per agent, agent after agent (N width).
  const std::int16_t* offsets() const { return offsets_.data(); }
  /// d_i plus the agent's unused slots (N).
  const std::uint8_t* self_weight() const { return self_weight_.data(); }
  std::int64_t far_entries() const { return static_cast<std::int64_t>(far_target_.size()); }
  /// Far entries of block b: slots [block_start(b), block_start(b + 1)).
  std::int64_t block_start(std::int64_t b) const { return block_start_[static_cast<size_t>(b)]; }
  /// Destination of each slot, relative to its block's first agent (far_entries()).
  const std::uint16_t* far_target() const { return far_target_.data(); }
  /// Bytes one evaluation reads of this layout: the offsets and self weights, and per far entry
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
  std::vector<std::int16_t> offsets_;
  std::vector<std::uint8_t> self_weight_;
  // In source order: each far entry's source j and its slot.
  std::vector<std::int32_t> far_source_, far_slot_;
  std::vector<std::uint16_t> far_target_;
  std::vector<std::int64_t> block_start_;
};

}  // namespace mfdc
