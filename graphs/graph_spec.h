#pragma once
// Graph specifications as the command line gives them: a generator name with parameters, or the
// path of an edge-list CSV.
//
//   path | ring | star | complete     the shapes of graphs/graph_generators.h on n agents
//   grid:RxC                          R x C grid, R * C must equal n
//   er:p=P                            Erdos-Renyi G(n, P)
//   ws:k=K,p=P                        Watts-Strogatz, K nearest neighbours, rewiring P (any order)
//   ba:m=M                            Barabasi-Albert, M edges per new agent
//   hubchain:m=M,l=L                  Barabasi-Albert hubs joined by chains of L agents
//   anything else                     an edge-list CSV file (graphs/edge_list.h)

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "graphs/graph.h"

namespace mfdc {

/// Builds the graph `spec` describes on `num_nodes` agents; `seed` drives the random generators.
/// `names` and `directed` apply to edge-list files only (generators build undirected graphs; a
/// directed request for one is refused). Refuses with InputError naming the spec and what was
/// expected: a malformed or out-of-range parameter, grid:RxC with R * C != n, a spec that is
/// neither a generator nor an existing file; plus every error of the generator or the reader.
Graph MakeGraph(const std::string& spec, Eigen::Index num_nodes, std::uint64_t seed,
                const std::vector<std::string>& names = {}, bool directed = false);

}  // namespace mfdc
