#include "graphs/near_far_adjacency.h"

#include <fmt/format.h>

#include <algorithm>
#include <cassert>
#include <cstdlib>
#include <limits>

#include "core/error.h"

namespace mfdc {

namespace {
// The costs that choose the stencil, in bytes moved (or their equivalent in work) per evaluation:
// an entry left far, its indices and its value written and read; an offset, a quarter of a vector
// load and a mask test for every agent.
constexpr double kFarCost = 2 + 2 + 8 + 8 + 16;
constexpr double kOffsetCost = 1;
}  // namespace

bool NearFarAdjacency::Applicable(const Graph::Adjacency& adj) {
  const double* w = adj.valuePtr();
  for (Eigen::Index p = 0; p < adj.nonZeros(); ++p) {
    if (w[p] != 1.0) return false;
  }
  const int* outer = adj.outerIndexPtr();
  for (Eigen::Index i = 0; i < adj.rows(); ++i) {
    if (outer[i + 1] - outer[i] > 255) return false;
  }
  return adj.nonZeros() < std::numeric_limits<std::int32_t>::max();
}

NearFarAdjacency::NearFarAdjacency(const Graph::Adjacency& adj, std::int64_t block) : N_(adj.rows()), block_(block) {
  if (block < 1 || block > 65536) throw InputError(fmt::format("near/far adjacency: block = {}: expected 1..65536", block));
  if (!Applicable(adj)) throw InputError("near/far adjacency: expected unit weights and degrees up to 255");
  assert(adj.isCompressed());
  const int* outer = adj.outerIndexPtr();
  const int* inner = adj.innerIndexPtr();

  // The stencil: the commonest offsets within reach (ties: the nearer, then the lower), each kept
  // while it serves enough entries to pay for itself.
  std::vector<std::int64_t> count(static_cast<size_t>(2 * kNearReach + 1), 0);  // count[o + reach]
  for (std::int64_t i = 0; i < N_; ++i) {
    for (int p = outer[i]; p < outer[i + 1]; ++p) {
      const std::int64_t o = inner[p] - i;
      if (o != 0 && std::abs(o) <= kNearReach) ++count[static_cast<size_t>(o + kNearReach)];
    }
  }
  std::vector<std::int64_t> candidates;
  for (std::int64_t o = -kNearReach; o <= kNearReach; ++o) {
    const double served = static_cast<double>(count[static_cast<size_t>(o + kNearReach)]);
    if (served * kFarCost > kOffsetCost * static_cast<double>(N_)) candidates.push_back(o);
  }
  auto commoner = [&](std::int64_t a, std::int64_t b) {
    const std::int64_t ca = count[static_cast<size_t>(a + kNearReach)], cb = count[static_cast<size_t>(b + kNearReach)];
    if (ca != cb) return ca > cb;
    return std::abs(a) != std::abs(b) ? std::abs(a) < std::abs(b) : a < b;
  };
  std::sort(candidates.begin(), candidates.end(), commoner);
  if (static_cast<int>(candidates.size()) > kMaxOffsets) candidates.resize(kMaxOffsets);
  std::sort(candidates.begin(), candidates.end());
  offsets_.assign(candidates.begin(), candidates.end());

  // Each row's mask and degree, and the far entries in row order: those at no stencil offset.
  row_mask_.resize(static_cast<size_t>(N_));
  degree_.resize(static_cast<size_t>(N_));
  std::vector<std::int32_t> row_source, row_target;
  for (std::int64_t i = 0; i < N_; ++i) {
    unsigned mask = 0;
    for (int p = outer[i]; p < outer[i + 1]; ++p) {
      const std::int64_t j = inner[p];
      const auto at = std::find(offsets_.begin(), offsets_.end(), j - i);
      if (at != offsets_.end()) {
        mask |= 1U << (at - offsets_.begin());
      } else {
        row_source.push_back(static_cast<std::int32_t>(j));
        row_target.push_back(static_cast<std::int32_t>(i));
      }
    }
    row_mask_[static_cast<size_t>(i)] = static_cast<std::uint8_t>(mask);
    degree_[static_cast<size_t>(i)] = static_cast<std::uint8_t>(outer[i + 1] - outer[i]);
  }

  // Source order by a counting sort (stable: one source's entries keep their row order).
  const std::int64_t M = static_cast<std::int64_t>(row_source.size());
  std::vector<std::int64_t> start(static_cast<size_t>(N_ + 1), 0);
  for (std::int32_t j : row_source) ++start[static_cast<size_t>(j) + 1];
  for (std::int64_t j = 0; j < N_; ++j) start[static_cast<size_t>(j + 1)] += start[static_cast<size_t>(j)];
  const std::int64_t blocks = (N_ + block_ - 1) / block_;
  std::vector<std::int64_t> source_block_start(static_cast<size_t>(blocks + 1));
  for (std::int64_t b = 0; b <= blocks; ++b)
    source_block_start[static_cast<size_t>(b)] = start[static_cast<size_t>(std::min(N_, b * block_))];
  std::vector<std::int32_t> source_order_source(static_cast<size_t>(M)), source_order_target(static_cast<size_t>(M));
  for (std::int64_t q = 0; q < M; ++q) {
    const std::int64_t at = start[static_cast<size_t>(row_source[static_cast<size_t>(q)])]++;
    source_order_source[static_cast<size_t>(at)] = row_source[static_cast<size_t>(q)];
    source_order_target[static_cast<size_t>(at)] = row_target[static_cast<size_t>(q)];
  }
  // Slots: grouped by the destination's block, in source order within a block (stable again).
  block_start_.assign(static_cast<size_t>(blocks + 1), 0);
  for (std::int32_t i : source_order_target) ++block_start_[static_cast<size_t>(i / block_ + 1)];
  for (std::int64_t b = 0; b < blocks; ++b) block_start_[static_cast<size_t>(b + 1)] += block_start_[static_cast<size_t>(b)];
  std::vector<std::int64_t> next(block_start_.begin(), block_start_.end() - 1);
  std::vector<std::int32_t> slot_source(static_cast<size_t>(M));
  far_target_.resize(static_cast<size_t>(M));
  for (std::int64_t q = 0; q < M; ++q) {
    const std::int64_t i = source_order_target[static_cast<size_t>(q)], b = i / block_;
    const std::int64_t slot = next[static_cast<size_t>(b)]++;
    slot_source[static_cast<size_t>(slot)] = source_order_source[static_cast<size_t>(q)];
    far_target_[static_cast<size_t>(slot)] = static_cast<std::uint16_t>(i - b * block_);
  }
  // The gather's order: each source block's slots in increasing order (a counting sort of the
  // slots by their source's block, stable). Within a destination block the slots are in source
  // order, so one source block's entries for one destination block are consecutive slots: runs
  // of consecutive slots, each written front to back.
  gather_source_.resize(static_cast<size_t>(M));
  std::vector<std::int64_t> gather_slot(static_cast<size_t>(M));
  std::vector<std::int64_t> next_entry(source_block_start.begin(), source_block_start.end() - 1);
  for (std::int64_t slot = 0; slot < M; ++slot) {
    const std::int64_t j = slot_source[static_cast<size_t>(slot)], sb = j / block_;
    const std::int64_t g = next_entry[static_cast<size_t>(sb)]++;
    gather_slot[static_cast<size_t>(g)] = slot;
    gather_source_[static_cast<size_t>(g)] = static_cast<std::uint16_t>(j - sb * block_);
  }
  source_run_start_.assign(1, 0);
  run_entry_.clear();
  run_slot_.clear();
  for (std::int64_t sb = 0; sb < blocks; ++sb) {
    const std::int64_t first = source_block_start[static_cast<size_t>(sb)], last = source_block_start[static_cast<size_t>(sb + 1)];
    for (std::int64_t g = first; g < last; ++g) {
      const std::int64_t slot = gather_slot[static_cast<size_t>(g)];
      if (g == first || slot != gather_slot[static_cast<size_t>(g - 1)] + 1) {  // a new run
        run_entry_.push_back(g);
        run_slot_.push_back(slot);
      }
    }
    source_run_start_.push_back(static_cast<std::int64_t>(run_slot_.size()));
  }
  run_entry_.push_back(M);
}

double NearFarAdjacency::IndexBytes() const {
  return 2.0 * static_cast<double>(N_) + static_cast<double>(far_entries()) * (2 + 2) +
         16.0 * static_cast<double>(run_slot_.size()) + 8.0 * static_cast<double>(block_start_.size() + source_run_start_.size());
}

}  // namespace mfdc
