#include "distributed/work_split.h"

#include <fmt/format.h>

#include <algorithm>
#include <functional>
#include <numeric>
#include <queue>
#include <utility>

#include "core/error.h"

namespace mfdc {

WorkSplit SplitByWeight(const std::vector<std::uint64_t>& weights, int ranks) {
  if (ranks < 1) throw InputError(fmt::format("ranks = {}: expected at least one rank to split the work over", ranks));
  const std::size_t n = weights.size();
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  // stable_sort keeps equal weights in index order.
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return weights[a] > weights[b]; });

  WorkSplit split;
  split.owner.assign(n, 0);
  split.items.assign(static_cast<std::size_t>(ranks), {});
  split.load.assign(static_cast<std::size_t>(ranks), 0);
  // Min-heap of (load, rank): the top is the least loaded rank, the lowest rank among equals.
  using Slot = std::pair<std::uint64_t, int>;
  std::priority_queue<Slot, std::vector<Slot>, std::greater<Slot>> least_loaded;
  for (int r = 0; r < ranks; ++r) least_loaded.emplace(0, r);
  for (const std::size_t i : order) {
    const auto [load, r] = least_loaded.top();
    least_loaded.pop();
    split.owner[i] = r;
    split.items[static_cast<std::size_t>(r)].push_back(i);
    split.load[static_cast<std::size_t>(r)] = load + weights[i];
    least_loaded.emplace(load + weights[i], r);
  }
  for (auto& items : split.items) std::sort(items.begin(), items.end());
  return split;
}

}  // namespace mfdc
