#include "distributed/partition.h"

#include <fmt/format.h>
#include <metis.h>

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

Partition PartitionMetis(const Graph& graph, int num_ranks) {
  Partition contiguous = PartitionContiguous(graph, num_ranks);  // checks the numbers
  const std::int64_t N = graph.num_nodes();
  if (num_ranks == 1) return contiguous;
  // The symmetric pattern without self loops, in METIS's 32-bit indices (Graph keeps < 2^31
  // entries, and the symmetric pattern of a directed one at most twice that).
  const auto& adj = graph.adjacency();
  const int* outer = adj.outerIndexPtr();
  const int* inner = adj.innerIndexPtr();
  std::vector<idx_t> xadj(static_cast<size_t>(N) + 1, 0), adjncy, vwgt(static_cast<size_t>(N));
  if (graph.directed()) {
    std::vector<std::vector<idx_t>> rows(static_cast<size_t>(N));
    for (std::int64_t i = 0; i < N; ++i)
      for (int p = outer[i]; p < outer[i + 1]; ++p) {
        rows[static_cast<size_t>(i)].push_back(inner[p]);
        rows[static_cast<size_t>(inner[p])].push_back(static_cast<idx_t>(i));
      }
    for (std::int64_t i = 0; i < N; ++i) {
      auto& r = rows[static_cast<size_t>(i)];
      std::sort(r.begin(), r.end());
      r.erase(std::unique(r.begin(), r.end()), r.end());
      adjncy.insert(adjncy.end(), r.begin(), r.end());
      xadj[static_cast<size_t>(i) + 1] = static_cast<idx_t>(adjncy.size());
    }
  } else {
    adjncy.assign(inner + outer[0], inner + outer[N]);
    for (std::int64_t i = 0; i <= N; ++i) xadj[static_cast<size_t>(i)] = outer[i] - outer[0];
  }
  // The cost of agent i in a right-hand side: itself plus one gathered neighbour per entry.
  for (std::int64_t i = 0; i < N; ++i) vwgt[static_cast<size_t>(i)] = 1 + (outer[i + 1] - outer[i]);
  idx_t nvtxs = static_cast<idx_t>(N), ncon = 1, nparts = num_ranks, objval = 0;
  idx_t options[METIS_NOPTIONS];
  METIS_SetDefaultOptions(options);
  options[METIS_OPTION_SEED] = 1;
  options[METIS_OPTION_NUMBERING] = 0;
  std::vector<idx_t> part(static_cast<size_t>(N), 0);
  const int status = METIS_PartGraphKway(&nvtxs, &ncon, xadj.data(), adjncy.data(), vwgt.data(), nullptr, nullptr, &nparts,
                                         nullptr, nullptr, options, &objval, part.data());
  if (status != METIS_OK) {
    throw NumericalError(fmt::format("METIS could not partition {} agents into {} parts (status {})", N, num_ranks, status));
  }
  // Renumber rank by rank, each rank's agents in their original order (a stable counting sort).
  Partition p;
  p.offsets.assign(static_cast<size_t>(num_ranks) + 1, 0);
  for (idx_t r : part) ++p.offsets[static_cast<size_t>(r) + 1];
  for (int r = 0; r < num_ranks; ++r) {
    if (p.offsets[static_cast<size_t>(r) + 1] == 0) {
      throw NumericalError(fmt::format("METIS left rank {} of {} without agents ({} agents): use the contiguous partition",
                                       r, num_ranks, N));
    }
    p.offsets[static_cast<size_t>(r) + 1] += p.offsets[static_cast<size_t>(r)];
  }
  p.order.resize(static_cast<size_t>(N));
  std::vector<std::int64_t> next(p.offsets.begin(), p.offsets.end() - 1);
  for (std::int64_t i = 0; i < N; ++i) p.order[static_cast<size_t>(next[static_cast<size_t>(part[static_cast<size_t>(i)])]++)] = i;
  return p;
}

Graph RenumberedGraph(const Graph& graph, const std::vector<std::int64_t>& order) {
  const std::int64_t N = graph.num_nodes();
  std::vector<std::int64_t> position(static_cast<size_t>(N), -1);
  if (static_cast<std::int64_t>(order.size()) != N) {
    throw InputError(fmt::format("a renumbering of {} agents for a graph of {}", order.size(), N));
  }
  for (std::int64_t g = 0; g < N; ++g) {
    const std::int64_t i = order[static_cast<size_t>(g)];
    if (i < 0 || i >= N || position[static_cast<size_t>(i)] >= 0) {
      throw InputError(fmt::format("the renumbering is not a permutation: agent {} at position {}", i, g));
    }
    position[static_cast<size_t>(i)] = g;
  }
  std::vector<Edge> edges = graph.Edges();
  for (Edge& e : edges) {
    e.from = position[static_cast<size_t>(e.from)];
    e.to = position[static_cast<size_t>(e.to)];
  }
  return Graph::FromEdges(N, edges, graph.directed());
}

}  // namespace mfdc
