#pragma once
// Partitions of a network's agents over MPI ranks.
//
// Contiguous blocks, for the graphs whose edges are mostly between nearby indices (ring, grid,
// Watts-Strogatz: the lattice before rewiring).
// Rank r owns agents [offsets[r], offsets[r + 1]). The cost of a block is the work one
// right-hand-side evaluation spends on it, cost(i) = 1 + row_length(i) (the agent itself plus
// one gathered neighbour per adjacency entry), and the split points are where the prefix sum of
// the cost crosses r C / P (C the total cost, P the number of ranks), moved so that every block
// holds at least one agent.
//
// A graph partitioner (METIS k-way, minimising the edges cut at balanced cost), for general
// graphs (Erdos-Renyi, Barabasi-Albert, edge lists) whose numbering says nothing about locality.
// Its parts are made contiguous by renumbering the agents rank by rank: the distributed code
// works on the renumbered graph (RenumberedGraph) and maps a position back to its agent through
// Partition::order.

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "graphs/graph.h"

namespace mfdc {

struct Partition {
  /// P + 1 block starts: rank r owns agents [offsets[r], offsets[r + 1]); offsets[0] = 0,
  /// offsets[P] = N, strictly increasing.
  std::vector<std::int64_t> offsets;

  /// Position g of the (renumbered) network holds agent order[g] of the original graph; empty
  /// when the numbering is the original one (contiguous blocks).
  std::vector<std::int64_t> order;

  int num_ranks() const { return static_cast<int>(offsets.size()) - 1; }
  std::int64_t num_agents() const { return offsets.empty() ? 0 : offsets.back(); }
  std::int64_t Begin(int rank) const { return offsets[static_cast<size_t>(rank)]; }
  std::int64_t End(int rank) const { return offsets[static_cast<size_t>(rank) + 1]; }
  std::int64_t Size(int rank) const { return End(rank) - Begin(rank); }
  /// The rank owning agent i (0 <= i < N), by binary search: O(log P).
  int RankOf(std::int64_t i) const;
  /// The original agent at position g.
  std::int64_t Original(std::int64_t g) const { return order.empty() ? g : order[static_cast<size_t>(g)]; }
};

/// Balanced contiguous blocks of `graph`'s agents for `num_ranks` ranks (cost as above). Throws
/// InputError when num_ranks < 1 or num_ranks > the number of agents, naming both numbers.
/// O(N + P).
Partition PartitionContiguous(const Graph& graph, int num_ranks);

/// METIS k-way partition of `graph` (its adjacency pattern made symmetric, vertex weights the
/// costs above, METIS's seed fixed: the same result on every rank) for `num_ranks` ranks,
/// renumbered rank by rank (each rank's agents in original order), so `offsets` are the parts
/// and `order` the renumbering. One rank: the identity. Throws InputError as
/// PartitionContiguous, NumericalError when METIS fails or leaves a rank without agents.
Partition PartitionMetis(const Graph& graph, int num_ranks);

/// `graph` in the numbering of `order` (position g = agent order[g]): the same edges and weights.
/// `order` must be a permutation of the agents (InputError otherwise). O(E log E).
Graph RenumberedGraph(const Graph& graph, const std::vector<std::int64_t>& order);

/// Adjacency entries a_ij != 0 of `graph` (in the partition's numbering) whose agents i and j lie
/// on different ranks (each undirected
/// edge counted once, each arc once): the edges the halo exchange carries. O(E).
std::int64_t CutEdges(const Graph& graph, const Partition& partition);

}  // namespace mfdc
