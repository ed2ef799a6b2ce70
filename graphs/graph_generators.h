#pragma once
// Undirected, unit-weight communication graphs of standard shapes, deterministic and seeded.
//
// Random generators draw from std::mt19937_64(seed) through their own integer-to-uniform
// conversions (not the std distributions, whose output differs between standard libraries), so a
// seed gives the same graph everywhere. Every generator is O(N + E) in time and memory and builds
// graphs of a million agents in seconds. Invalid parameters throw InputError naming the parameter
// and its value.

#include <Eigen/Core>
#include <cstdint>

#include "graphs/graph.h"

namespace mfdc {

/// Path 0 - 1 - ... - (n-1); n >= 1. lambda_2 = 2 - 2 cos(pi / n).
Graph PathGraph(Eigen::Index n);

/// Ring (cycle) of n >= 3 agents. lambda_2 = 2 - 2 cos(2 pi / n).
Graph RingGraph(Eigen::Index n);

/// Star with centre 0 and n - 1 leaves; n >= 2. lambda_2 = 1, lambda_max = n.
Graph StarGraph(Eigen::Index n);

/// Complete graph on n >= 2 agents, n (n - 1) / 2 edges. lambda_2 = n.
Graph CompleteGraph(Eigen::Index n);

/// rows x cols 4-neighbour grid; node (r, c) has id r * cols + c. lambda_2 =
/// min(2 - 2 cos(pi / rows), 2 - 2 cos(pi / cols)) (the Laplacian is a Kronecker sum of paths).
Graph GridGraph(Eigen::Index rows, Eigen::Index cols);

/// Erdos-Renyi G(n, p): every one of the n (n - 1) / 2 pairs is an edge independently with
/// probability p in [0, 1]. Geometric skipping between successive edges (Batagelj & Brandes 2005)
/// makes it O(n + E) rather than O(n^2). May be disconnected.
Graph ErdosRenyiGraph(Eigen::Index n, double p, std::uint64_t seed);

/// Watts-Strogatz small world: a ring lattice where each agent is joined to its k nearest
/// neighbours (k / 2 on each side; k even, 2 <= k < n), then every lattice edge (u, u + d),
/// d = 1..k/2 in that order, is rewired with probability p in [0, 1] to (u, w), w uniform among
/// the agents that are neither u nor already joined to u. Exactly n k / 2 edges, mean degree k.
Graph WattsStrogatzGraph(Eigen::Index n, Eigen::Index k, double p, std::uint64_t seed);

/// Barabasi-Albert preferential attachment: a complete graph on the first m + 1 agents, then each
/// later agent joins m distinct earlier agents chosen with probability proportional to their
/// degree (1 <= m < n). m (m + 1) / 2 + (n - m - 1) m edges; connected.
Graph BarabasiAlbertGraph(Eigen::Index n, Eigen::Index m, std::uint64_t seed);

/// Hubs joined by long chains, the shape of routing graphs: a Barabasi-Albert core (parameter m,
/// the same seed) on the first n - c L agents, then c = floor(n / (2 L)) chains of L agents each,
/// chain k a path over agents n - (c - k) L .. n - (c - k - 1) L - 1 whose two ends join two
/// distinct core agents drawn uniformly. Connected; BA's edges plus c (L + 1). Needs L >= 1 and a
/// core of at least m + 1 >= 2 agents.
Graph HubChainGraph(Eigen::Index n, Eigen::Index m, Eigen::Index chain_length, std::uint64_t seed);

}  // namespace mfdc
