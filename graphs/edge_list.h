#pragma once
// Communication graphs from edge-list CSV files.
//
// Format: one edge per line, `from,to[,weight]`, meaning that information flows from `from` to
// `to` (a_{to,from} = weight, default 1; see graphs/graph.h for the convention). A first line
// `from,to` or `from,to,weight` (any case) is a header and is skipped. Nodes are ids 0..N-1 or,
// when names are given, names; a token that equals a name is that node even if it looks like a
// number. Blank lines and lines starting with '#' are skipped; LF or CRLF line ends; spaces and
// tabs around fields are ignored.
//
// Directed or undirected, by one rule: a file is directed when a line `# directed` comes before
// its first edge (after the header or before it) (or when the caller asks for directed), else undirected. An undirected file may
// list an edge once or both ways with one weight (the adjacency's form, as `control --logs` and
// `network-identify` write graph.csv); both ways with two weights is refused.

#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

#include "graphs/graph.h"

namespace mfdc {

/// Reads a graph on `num_nodes` agents from an edge-list CSV. `names` (optional) are the agents'
/// names, one per node; when given, num_nodes must equal names.size(). `directed` = false makes
/// every edge undirected. Refuses with InputError "<file>:<line>: <what was wrong>": an unknown
/// node (an id >= N or a name not in `names`; the message gives the valid range), a malformed line
/// (not 2 or 3 fields, an empty field, a weight that is not a number), a weight that is not finite
/// and > 0, a self loop, an edge given twice (the message names both lines); and a file that
/// cannot be read.
Graph ReadEdgeList(const std::string& path, Eigen::Index num_nodes,
                   const std::vector<std::string>& names = {}, bool directed = false);

/// Same as ReadEdgeList on text already in memory; `path` is used in messages only.
Graph ParseEdgeList(std::string_view text, const std::string& path, Eigen::Index num_nodes,
                    const std::vector<std::string>& names = {}, bool directed = false);

}  // namespace mfdc
