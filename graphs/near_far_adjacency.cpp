#include "graphs/near_far_adjacency.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cassert>
#include <limits>
#include <map>

#include "core/error.h"

namespace mfdc {

namespace {
// The costs that choose the width, in bytes moved per evaluation (see the header).
constexpr double kSlotCost = 4;
constexpr double kFarCost = 4 + 4 + 2 + 8 + 8 + 16;
}  // namespace

bool NearFarAdjacency::Applicable(const Graph::Adjacency& adj) {
  const double* w = adj.valuePtr();
  for (Eigen::Index p = 0; p < adj.nonZeros(); ++p) {
    if (w[p] != 1.0) return false;
  }
  const int* outer = adj.outerIndexPtr();
  for (Eigen::Index i = 0; i < adj.rows(); ++i) {
    if (outer[i + 1] - outer[i] + kMaxWidth > 255) return false;
  }
  return adj.nonZeros() < std::numeric_limits<std::int32_t>::max();
}

NearFarAdjacency::NearFarAdjacency(const Graph::Adjacency& adj, std::int64_t block) : N_(adj.rows()), block_(block) {
  if (block < 1 || block > 65536) throw InputError(fmt::format("near/far adjacency: block = {}: expected 1..65536", block));
  if (!Applicable(adj)) throw InputError("near/far adjacency: expected unit weights and degrees below 248");
  assert(adj.isCompressed());
  const int* outer = adj.outerIndexPtr();
  const int* inner = adj.innerIndexPtr();
  auto near = [&](std::int64_t i, std::int64_t j) { return std::abs(j - i) <= kNearReach; };

  // Width: the fewest bytes over the rows' near counts.
  std::vector<std::int64_t> rows_with(65, 0);  // rows_with[c]: rows with c near entries (c capped at 64)
  for (std::int64_t i = 0; i < N_; ++i) {
    int c = 0;
    for (int p = outer[i]; p < outer[i + 1]; ++p) c += near(i, inner[p]);
    ++rows_with[static_cast<size_t>(std::min(c, 64))];
  }
  double best = std::numeric_limits<double>::infinity();
  for (int w = 1; w <= kMaxWidth; ++w) {
    double overflow = 0;
    for (int c = w + 1; c <= 64; ++c) overflow += static_cast<double>(rows_with[static_cast<size_t>(c)]) * (c - w);
    const double cost = kSlotCost * static_cast<double>(N_) * w + kFarCost * overflow;
    if (cost < best) best = cost, width_ = w;
  }

  // A row's near slots, its pattern: its `width` nearest entries within reach (in column order).
  using Pattern = std::array<std::int16_t, kMaxWidth>;
  auto pattern_of = [&](std::int64_t i) {
    std::array<std::int64_t, 64> near_offsets;
    int count = 0;
    for (int p = outer[i]; p < outer[i + 1] && count < 64; ++p) {
      if (near(i, inner[p])) near_offsets[static_cast<size_t>(count++)] = inner[p] - i;
    }
    const int used = std::min(count, width_);
    std::partial_sort(near_offsets.begin(), near_offsets.begin() + used, near_offsets.begin() + count,
                      [](std::int64_t a, std::int64_t b) { return std::abs(a) != std::abs(b) ? std::abs(a) < std::abs(b) : a < b; });
    std::sort(near_offsets.begin(), near_offsets.begin() + used);
    Pattern slots{};
    for (int s = 0; s < used; ++s) slots[static_cast<size_t>(s)] = static_cast<std::int16_t>(near_offsets[static_cast<size_t>(s)]);
    return slots;
  };
  // Each row's pattern, computed once (the map's nodes stay put: a row keeps a pointer to its
  // own). The kMaxPatterns - 1 commonest patterns (ties by the pattern's values) get ids after
  // the empty one, id 0; the others keep id -1.
  struct Entry {
    std::int64_t count = 0;
    int id = -1;
  };
  std::map<Pattern, Entry> seen{{Pattern{}, Entry{0, 0}}};
  std::vector<const std::pair<const Pattern, Entry>*> row_entry(static_cast<size_t>(N_));
  for (std::int64_t i = 0; i < N_; ++i) {
    auto& node = *seen.try_emplace(pattern_of(i)).first;
    ++node.second.count;
    row_entry[static_cast<size_t>(i)] = &node;
  }
  std::vector<std::pair<std::int64_t, Pattern>> by_count;
  for (const auto& [slots, entry] : seen) {
    if (slots != Pattern{}) by_count.emplace_back(-entry.count, slots);
  }
  std::sort(by_count.begin(), by_count.end());
  if (static_cast<int>(by_count.size()) > kMaxPatterns - 1) by_count.resize(kMaxPatterns - 1);
  patterns_.assign(static_cast<size_t>(width_), 0);
  std::vector<int> slots_used{0};  // per pattern id: its non-zero slots
  for (const auto& [minus_count, slots] : by_count) {
    seen[slots].id = static_cast<int>(slots_used.size());
    patterns_.insert(patterns_.end(), slots.begin(), slots.begin() + width_);
    slots_used.push_back(static_cast<int>(std::count_if(slots.begin(), slots.end(), [](std::int16_t o) { return o != 0; })));
  }

  // A row whose pattern is not in the dictionary takes the one with the most slots among those
  // whose offsets are all its own (at worst the empty one).
  auto contained = [&](std::int64_t i, const std::int16_t* slots) {
    int used = 0;
    for (int p = outer[i]; p < outer[i + 1] && used < width_ && slots[used] != 0; ++p) used += inner[p] - i == slots[used];
    return used == width_ || slots[used] == 0;
  };

  // Each row's pattern id and self weight, and the far entries in row order: the entries outside
  // the row's pattern (all of a row whose pattern is not in the dictionary).
  row_pattern_.resize(static_cast<size_t>(N_));
  self_weight_.resize(static_cast<size_t>(N_));
  std::vector<std::int32_t> row_source, row_target;
  for (std::int64_t i = 0; i < N_; ++i) {
    int id = row_entry[static_cast<size_t>(i)]->second.id;
    if (id < 0) {
      id = 0;
      for (int c = 1; c < num_patterns(); ++c) {
        if (slots_used[static_cast<size_t>(c)] > slots_used[static_cast<size_t>(id)] &&
            contained(i, patterns_.data() + static_cast<std::int64_t>(c) * width_)) {
          id = c;
        }
      }
    }
    const std::int16_t* slots = patterns_.data() + static_cast<std::int64_t>(id) * width_;
    int used = 0;
    for (int p = outer[i]; p < outer[i + 1]; ++p) {
      const std::int64_t j = inner[p];
      if (used < width_ && slots[used] != 0 && j - i == slots[used]) {
        ++used;
      } else {
        row_source.push_back(static_cast<std::int32_t>(j));
        row_target.push_back(static_cast<std::int32_t>(i));
      }
    }
    assert(used == width_ || slots[used] == 0);
    row_pattern_[static_cast<size_t>(i)] = static_cast<std::uint8_t>(id);
    self_weight_[static_cast<size_t>(i)] = static_cast<std::uint8_t>(outer[i + 1] - outer[i] + width_ - used);
  }

  // Source order by a counting sort (stable: one source's entries keep their row order).
  const std::int64_t M = static_cast<std::int64_t>(row_source.size());
  std::vector<std::int64_t> start(static_cast<size_t>(N_ + 1), 0);
  for (std::int32_t j : row_source) ++start[static_cast<size_t>(j) + 1];
  for (std::int64_t j = 0; j < N_; ++j) start[static_cast<size_t>(j + 1)] += start[static_cast<size_t>(j)];
  far_source_.resize(static_cast<size_t>(M));
  std::vector<std::int32_t> source_order_target(static_cast<size_t>(M));
  for (std::int64_t q = 0; q < M; ++q) {
    const std::int64_t at = start[static_cast<size_t>(row_source[static_cast<size_t>(q)])]++;
    far_source_[static_cast<size_t>(at)] = row_source[static_cast<size_t>(q)];
    source_order_target[static_cast<size_t>(at)] = row_target[static_cast<size_t>(q)];
  }
  // Slots: grouped by the destination's block, in source order within a block (stable again).
  const std::int64_t blocks = (N_ + block_ - 1) / block_;
  block_start_.assign(static_cast<size_t>(blocks + 1), 0);
  for (std::int32_t i : source_order_target) ++block_start_[static_cast<size_t>(i / block_ + 1)];
  for (std::int64_t b = 0; b < blocks; ++b) block_start_[static_cast<size_t>(b + 1)] += block_start_[static_cast<size_t>(b)];
  std::vector<std::int64_t> next(block_start_.begin(), block_start_.end() - 1);
  far_slot_.resize(static_cast<size_t>(M));
  far_target_.resize(static_cast<size_t>(M));
  for (std::int64_t q = 0; q < M; ++q) {
    const std::int64_t i = source_order_target[static_cast<size_t>(q)], b = i / block_;
    const std::int64_t slot = next[static_cast<size_t>(b)]++;
    far_slot_[static_cast<size_t>(q)] = static_cast<std::int32_t>(slot);
    far_target_[static_cast<size_t>(slot)] = static_cast<std::uint16_t>(i - b * block_);
  }
}

double NearFarAdjacency::IndexBytes() const {
  return 2.0 * static_cast<double>(N_) + static_cast<double>(far_entries()) * (4 + 4 + 2) +
         8.0 * static_cast<double>(block_start_.size());
}

}  // namespace mfdc
