#include "distributed/partition.h"

#include <fmt/format.h>

#include <algorithm>

#include "core/error.h"

namespace mfdc {

int Partition::RankOf(std::int64_t i) const {
  // The last block start <= i.
  const auto it = std::upper_bound(offsets.begin(), offsets.end() - 1, i);
  return static_cast<int>(it - offsets.begin()) - 1;
}

Partition PartitionContiguous(const Graph& graph, int num_ranks) {
  const std::int64_t N = graph.num_nodes();
  if (num_ranks < 1) throw InputError(fmt::format("{} ranks: expected at least 1", num_ranks));
  if (num_ranks > N) {
    throw InputError(fmt::format("{} ranks for {} agents: every rank needs at least one agent (run with at most {} ranks)",
                                 num_ranks, N, N));
  }
  const auto& adj = graph.adjacency();
  const int* outer = adj.outerIndexPtr();
  // Prefix cost of agents [0, i): i + outer[i] (one per agent, one per adjacency entry).
  auto prefix = [&](std::int64_t i) { return static_cast<double>(i) + static_cast<double>(outer[i] - outer[0]); };
  const double total = prefix(N);
  Partition p;
  p.offsets.assign(static_cast<size_t>(num_ranks) + 1, 0);
  p.offsets.back() = N;
  std::int64_t i = 0;
  for (int r = 1; r < num_ranks; ++r) {
    const double target = total * static_cast<double>(r) / static_cast<double>(num_ranks);
    while (i < N && prefix(i) < target) ++i;
    // Of the two split points around the target, the nearer one.
    std::int64_t split = (i > 0 && target - prefix(i - 1) < prefix(i) - target) ? i - 1 : i;
    // At least one agent per block: after the previous block, and room for the ranks to come.
    split = std::clamp<std::int64_t>(split, p.offsets[static_cast<size_t>(r) - 1] + 1, N - (num_ranks - r));
    p.offsets[static_cast<size_t>(r)] = split;
    i = std::max(i, split);
  }
  return p;
}

std::int64_t CutEdges(const Graph& graph, const Partition& partition) {
  const auto& adj = graph.adjacency();
  const int* outer = adj.outerIndexPtr();
  const int* inner = adj.innerIndexPtr();
  std::int64_t cut = 0;
  for (int r = 0; r < partition.num_ranks(); ++r) {
    const std::int64_t begin = partition.Begin(r), end = partition.End(r);
    for (std::int64_t i = begin; i < end; ++i)
      for (int q = outer[i]; q < outer[i + 1]; ++q) cut += inner[q] < begin || inner[q] >= end;
  }
  // An undirected edge is stored in both rows, each on its own side of the cut.
  return graph.directed() ? cut : cut / 2;
}

}  // namespace mfdc
