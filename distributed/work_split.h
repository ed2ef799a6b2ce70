#pragma once
// Static work split over ranks: items of known cost (for example logs, costed by their size in
// bytes) assigned to P ranks so that the ranks' total costs are close, the same way on every rank.

#include <cstddef>
#include <cstdint>
#include <vector>

namespace mfdc {

struct WorkSplit {
  /// owner[i]: the rank item i is assigned to, in [0, P). One entry per item.
  std::vector<int> owner;
  /// items[r]: the items of rank r, in increasing index order. P entries, some possibly empty.
  std::vector<std::vector<std::size_t>> items;
  /// load[r]: the sum of the weights of items[r].
  std::vector<std::uint64_t> load;
};

/// Longest-processing-time-first split of weighted items over `ranks` ranks: the items are taken
/// by decreasing weight (equal weights by increasing index) and each goes to the rank with the
/// smallest load so far (equal loads: the lowest rank). Deterministic, so every rank computes the
/// same split from the same weights; every item goes to exactly one rank. The resulting loads
/// differ by at most the largest weight, and the largest load is at most 4/3 of the best possible
/// (Graham's bound for this greedy rule). Throws InputError when ranks < 1.
WorkSplit SplitByWeight(const std::vector<std::uint64_t>& weights, int ranks);

}  // namespace mfdc
