#pragma once
// The communication graph of a network of agents (paper Section III.A), weighted, undirected or
// directed, stored sparse.
//
// Convention. a_ij is the weight with which agent i listens to agent j, so the consensus
// protocol of eq. (14) reads u_i = K sum_j a_ij (x_j - x_i): row i of the adjacency matrix A lists
// the agents that i hears. An edge (from, to, weight) says that information flows from `from` to
// `to`, hence a_{to,from} = weight. An undirected edge sets a_{to,from} = a_{from,to} = weight.
// The degree matrix is the in-degree D = diag(d_i), d_i = sum_j a_ij (row sums), and the Laplacian
// is L = D - A, so L 1 = 0 for every graph and 1^T L = 0 for undirected graphs.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace mfdc {

/// One edge of a graph: information flows from `from` to `to` with the given weight
/// (a_{to,from} = weight; undirected edges also set a_{from,to}).
struct Edge {
  Eigen::Index from = 0;
  Eigen::Index to = 0;
  double weight = 1.0;
};

/// Index pair (earlier, later) of the first edge in `edges` that repeats an earlier edge, or
/// nullopt. For undirected graphs {u, v} and {v, u} are the same edge; for directed graphs u -> v
/// and v -> u are different. O(E log E).
std::optional<std::pair<std::size_t, std::size_t>> FindDuplicateEdge(const std::vector<Edge>& edges,
                                                                     bool directed);

class Graph {
 public:
  /// Adjacency in compressed rows: row i holds the agents i listens to, with weights a_ij.
  using Adjacency = Eigen::SparseMatrix<double, Eigen::RowMajor>;
  /// Describes edge k in messages, e.g. "graph.csv:12" (default: "edge #k (from -> to)").
  using EdgeLocation = std::function<std::string(std::size_t)>;

  /// An empty graph (no nodes). Use FromEdges or a generator to build a real one.
  Graph() = default;

  /// Builds a graph on nodes 0..num_nodes-1. Refuses with InputError, naming the edge through
  /// `edge_location`: num_nodes < 1 or > 2^31 - 1; a node id outside 0..num_nodes-1; a self loop
  /// (a_ii cancels in L = D - A, so it is almost certainly a mistake in the input); a weight that
  /// is not finite and > 0; an edge given twice; `names` (optional, one per node) of the wrong
  /// size, empty or repeated; more than 2^31 - 1 stored entries. O(E) when there are no
  /// duplicates.
  static Graph FromEdges(Eigen::Index num_nodes, const std::vector<Edge>& edges, bool directed,
                         std::vector<std::string> names = {},
                         const EdgeLocation& edge_location = nullptr);

  Eigen::Index num_nodes() const { return num_nodes_; }
  bool directed() const { return directed_; }
  /// A (num_nodes x num_nodes), row-major: row i = the agents i listens to.
  const Adjacency& adjacency() const { return adjacency_; }
  /// Number of edges: unordered pairs for undirected graphs, arcs for directed ones.
  Eigen::Index NumEdges() const;
  /// The edges: undirected ones once each with from < to, directed ones as from -> to
  /// (a_{to,from} > 0), ordered by the listening agent.
  std::vector<Edge> Edges() const;

  /// In-degrees d_i = sum_j a_ij, the diagonal of D (paper Section III.A), length num_nodes.
  Eigen::VectorXd InDegrees() const;
  /// L = D - A (num_nodes x num_nodes), column-major (Eigen's default, the layout sparse
  /// factorizations take). Row sums are zero; symmetric for undirected graphs.
  Eigen::SparseMatrix<double> Laplacian() const;

  /// Node names given at construction (empty when the nodes have none).
  const std::vector<std::string>& names() const { return names_; }
  /// The name of node i, or its id as text when the nodes have no names.
  std::string NodeName(Eigen::Index i) const;

  /// Undirected: the graph is connected. Directed: it has a spanning tree, i.e. some agent's
  /// information reaches every other agent (the condition for consensus under eq. (14)).
  bool IsConnected() const;
  /// Undirected: sizes of the connected components. Directed: sizes of the root components, the
  /// strongly connected groups that hear no agent outside themselves (every spanning tree is
  /// rooted in one; there is a spanning tree iff there is exactly one). Largest first.
  std::vector<Eigen::Index> ComponentSizes() const;
  /// ComponentSizes().size().
  Eigen::Index NumComponents() const { return static_cast<Eigen::Index>(ComponentSizes().size()); }
  /// Number of agents that information starting at `sources` reaches, the sources included
  /// (undirected: the union of their components). Ids must be in range (asserted).
  Eigen::Index NumReachedFrom(const std::vector<Eigen::Index>& sources) const;

 private:
  Eigen::Index num_nodes_ = 0;
  bool directed_ = false;
  Adjacency adjacency_;
  std::vector<std::string> names_;
};

/// The leader pinning vector a_0 of eq. (19) (corrected sign, docs/paper-map.md): a_0i = weight for the
/// agents in `leaders` (the ones that hear the reference x_0), 0 for the others; length
/// num_nodes. Refuses with InputError: a leader id outside 0..num_nodes-1, a repeated leader, no
/// leader, a weight that is not finite and > 0.
Eigen::VectorXd LeaderPinning(Eigen::Index num_nodes, const std::vector<Eigen::Index>& leaders,
                              double weight = 1.0);

}  // namespace mfdc
