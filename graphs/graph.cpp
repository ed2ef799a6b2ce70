#include "graphs/graph.h"

#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <cassert>
#include <climits>
#include <cmath>
#include <cstdint>
#include <tuple>
#include <utility>
#include <vector>
#include <unordered_set>

#include "core/error.h"
#include "core/parallel_for.h"

namespace mfdc {

namespace {

using Index = Eigen::Index;

std::string DefaultEdgeLocation(const std::vector<Edge>& edges, std::size_t k) {
  return fmt::format("edge #{} ({} -> {})", k, edges[k].from, edges[k].to);
}

// Breadth-first search over the rows of a compressed-row pattern from `sources`; marks reached
// nodes in `reached` and returns how many were newly reached.
Index MarkReached(const Graph::Adjacency& pattern, const std::vector<Index>& sources,
                  std::vector<char>& reached, std::vector<Index>& queue) {
  queue.clear();
  for (Index s : sources) {
    if (!reached[s]) {
      reached[s] = 1;
      queue.push_back(s);
    }
  }
  const int* outer = pattern.outerIndexPtr();
  const int* inner = pattern.innerIndexPtr();
  for (std::size_t head = 0; head < queue.size(); ++head) {
    const Index v = queue[head];
    for (int p = outer[v]; p < outer[v + 1]; ++p) {
      const Index w = inner[p];
      if (!reached[w]) {
        reached[w] = 1;
        queue.push_back(w);
      }
    }
  }
  return static_cast<Index>(queue.size());
}

// Strongly connected components of the "listens to" graph (i -> j when a_ij > 0), by Tarjan's
// algorithm with an explicit stack so that a path of a million agents does not overflow the
// call stack. Returns the component of every node and the number of components.
std::pair<std::vector<Index>, Index> StronglyConnectedComponents(const Graph::Adjacency& a) {
  const Index n = a.rows();
  const int* outer = a.outerIndexPtr();
  const int* inner = a.innerIndexPtr();
  std::vector<Index> order(n, -1), low(n, 0), component(n, -1);
  std::vector<char> on_stack(n, 0);
  std::vector<Index> stack;
  std::vector<std::pair<Index, int>> calls;  // (node, next adjacency position)
  Index counter = 0, num_components = 0;
  for (Index s = 0; s < n; ++s) {
    if (order[s] >= 0) continue;
    order[s] = low[s] = counter++;
    stack.push_back(s);
    on_stack[s] = 1;
    calls.emplace_back(s, outer[s]);
    while (!calls.empty()) {
      auto& [v, pos] = calls.back();
      if (pos < outer[v + 1]) {
        const Index w = inner[pos++];
        if (order[w] < 0) {
          order[w] = low[w] = counter++;
          stack.push_back(w);
          on_stack[w] = 1;
          calls.emplace_back(w, outer[w]);
        } else if (on_stack[w]) {
          low[v] = std::min(low[v], order[w]);
        }
        continue;
      }
      const Index done = v;
      calls.pop_back();
      if (!calls.empty()) {
        const Index parent = calls.back().first;
        low[parent] = std::min(low[parent], low[done]);
      }
      if (low[done] == order[done]) {
        Index w;
        do {
          w = stack.back();
          stack.pop_back();
          on_stack[w] = 0;
          component[w] = num_components;
        } while (w != done);
        ++num_components;
      }
    }
  }
  return {std::move(component), num_components};
}

}  // namespace

std::optional<std::pair<std::size_t, std::size_t>> FindDuplicateEdge(const std::vector<Edge>& edges,
                                                                     bool directed) {
  std::vector<std::tuple<Index, Index, std::size_t>> keys(edges.size());
  for (std::size_t k = 0; k < edges.size(); ++k) {
    Index u = edges[k].from, v = edges[k].to;
    if (!directed && u > v) std::swap(u, v);
    keys[k] = {u, v, k};
  }
  std::sort(keys.begin(), keys.end());
  std::optional<std::pair<std::size_t, std::size_t>> first;
  for (std::size_t k = 1; k < keys.size(); ++k) {
    const auto& [u0, v0, k0] = keys[k - 1];
    const auto& [u1, v1, k1] = keys[k];
    if (u0 == u1 && v0 == v1 && (!first || k1 < first->second)) {
      // Within a run of equal keys the indices are sorted, so (k0, k1) are the run's first two.
      const bool run_start =
          k < 2 || std::get<0>(keys[k - 2]) != u0 || std::get<1>(keys[k - 2]) != v0;
      if (run_start) first = std::make_pair(k0, k1);
    }
  }
  return first;
}

Graph Graph::FromEdges(Index num_nodes, const std::vector<Edge>& edges, bool directed,
                       std::vector<std::string> names, const EdgeLocation& edge_location) {
  auto where = [&](std::size_t k) {
    return edge_location ? edge_location(k) : DefaultEdgeLocation(edges, k);
  };
  if (num_nodes < 1) {
    throw InputError(fmt::format("a graph needs at least one node (num_nodes = {})", num_nodes));
  }
  if (num_nodes > INT_MAX) {
    throw InputError(fmt::format("graph of {} nodes exceeds the supported {} (32-bit indices)",
                                 num_nodes, INT_MAX));
  }
  if (!names.empty()) {
    if (static_cast<Index>(names.size()) != num_nodes) {
      throw InputError(
          fmt::format("{} node names given for a graph of {} nodes", names.size(), num_nodes));
    }
    std::unordered_set<std::string> seen;
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (names[i].empty()) throw InputError(fmt::format("node {} has an empty name", i));
      if (!seen.insert(names[i]).second) {
        throw InputError(fmt::format("node name '{}' is given twice", names[i]));
      }
    }
  }
  const std::uint64_t stored = (directed ? 1u : 2u) * static_cast<std::uint64_t>(edges.size());
  if (stored > static_cast<std::uint64_t>(INT_MAX)) {
    throw InputError(fmt::format(
        "graph with {} edges needs {} adjacency entries, more than the 2^31 - 1 supported",
        edges.size(), stored));
  }
  for (std::size_t k = 0; k < edges.size(); ++k) {
    const Edge& e = edges[k];
    if (e.from < 0 || e.from >= num_nodes || e.to < 0 || e.to >= num_nodes) {
      throw InputError(
          fmt::format("{}: node id out of range: expected 0..{}", where(k), num_nodes - 1));
    }
    if (e.from == e.to) {
      throw InputError(fmt::format("{}: self loop at node {} refused (a_ii cancels in L = D - A)",
                                   where(k), e.from));
    }
    if (!std::isfinite(e.weight) || !(e.weight > 0)) {
      throw InputError(fmt::format("{}: weight {} must be finite and > 0", where(k), e.weight));
    }
  }

  // The rows built directly (count, prefix sum, fill, sort each row by column): no triplet list
  // and no column-major copy, whose allocations dominated the build of a million-node graph.
  Graph g;
  g.num_nodes_ = num_nodes;
  g.directed_ = directed;
  g.names_ = std::move(names);
  g.adjacency_.resize(num_nodes, num_nodes);
  g.adjacency_.resizeNonZeros(static_cast<Index>(stored));
  int* outer = g.adjacency_.outerIndexPtr();
  int* inner = g.adjacency_.innerIndexPtr();
  double* value = g.adjacency_.valuePtr();
  std::fill(outer, outer + num_nodes + 1, 0);
  for (const Edge& e : edges) {
    ++outer[e.to + 1];
    if (!directed) ++outer[e.from + 1];
  }
  for (Index i = 0; i < num_nodes; ++i) outer[i + 1] += outer[i];
  {
    std::vector<int> next(outer, outer + num_nodes);
    for (const Edge& e : edges) {  // a_ij = weight in row i = to, column j = from (and mirrored)
      int p = next[static_cast<std::size_t>(e.to)]++;
      inner[p] = static_cast<int>(e.from);
      value[p] = e.weight;
      if (!directed) {
        p = next[static_cast<std::size_t>(e.from)]++;
        inner[p] = static_cast<int>(e.to);
        value[p] = e.weight;
      }
    }
  }
  std::atomic<bool> has_duplicate{false};
  parallel_for(0, num_nodes, [&](std::int64_t i) {
    if (outer[i + 1] - outer[i] > 32) {  // a hub: sort pairs (insertion sort would be quadratic)
      std::vector<std::pair<int, double>> row;
      for (int p = outer[i]; p < outer[i + 1]; ++p) row.emplace_back(inner[p], value[p]);
      std::sort(row.begin(), row.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
      for (std::size_t q = 0; q < row.size(); ++q) {
        inner[outer[i] + static_cast<int>(q)] = row[q].first;
        value[outer[i] + static_cast<int>(q)] = row[q].second;
        if (q > 0 && row[q - 1].first == row[q].first) has_duplicate = true;
      }
      return;
    }
    // Insertion sort: short rows, mostly in order already.
    for (int p = outer[i] + 1; p < outer[i + 1]; ++p) {
      const int c = inner[p];
      const double w = value[p];
      int q = p;
      for (; q > outer[i] && inner[q - 1] > c; --q) {
        inner[q] = inner[q - 1];
        value[q] = value[q - 1];
      }
      inner[q] = c;
      value[q] = w;
      if (q > outer[i] && inner[q - 1] == c) has_duplicate = true;
    }
  }, false, 4096);
  if (has_duplicate) {
    // Rare error path: find which input edge repeats which, for the message.
    const auto dup = FindDuplicateEdge(edges, directed);
    assert(dup);
    const Edge& e = edges[dup->second];
    throw InputError(fmt::format("{}: duplicate edge {} {} {} (first given at {})",
                                 where(dup->second), e.from, directed ? "->" : "-", e.to,
                                 where(dup->first)));
  }
  g.adjacency_.makeCompressed();
  return g;
}

Index Graph::NumEdges() const {
  return directed_ ? adjacency_.nonZeros() : adjacency_.nonZeros() / 2;
}

std::vector<Edge> Graph::Edges() const {
  std::vector<Edge> edges;
  edges.reserve(static_cast<std::size_t>(NumEdges()));
  for (Index i = 0; i < adjacency_.outerSize(); ++i) {
    for (Adjacency::InnerIterator it(adjacency_, i); it; ++it) {
      if (directed_) {
        edges.push_back({it.col(), i, it.value()});
      } else if (i < it.col()) {
        edges.push_back({i, it.col(), it.value()});
      }
    }
  }
  return edges;
}

Eigen::VectorXd Graph::InDegrees() const {
  Eigen::VectorXd d = Eigen::VectorXd::Zero(num_nodes_);
  for (Index i = 0; i < adjacency_.outerSize(); ++i) {
    for (Adjacency::InnerIterator it(adjacency_, i); it; ++it) d[i] += it.value();
  }
  return d;
}

Eigen::SparseMatrix<double> Graph::Laplacian() const {
  const Eigen::VectorXd d = InDegrees();
  std::vector<Eigen::Triplet<double, int>> triplets;
  triplets.reserve(static_cast<std::size_t>(adjacency_.nonZeros() + num_nodes_));
  for (Index i = 0; i < adjacency_.outerSize(); ++i) {
    triplets.emplace_back(static_cast<int>(i), static_cast<int>(i), d[i]);
    for (Adjacency::InnerIterator it(adjacency_, i); it; ++it) {
      triplets.emplace_back(static_cast<int>(i), static_cast<int>(it.col()), -it.value());
    }
  }
  Eigen::SparseMatrix<double> laplacian(num_nodes_, num_nodes_);
  laplacian.setFromTriplets(triplets.begin(), triplets.end());
  return laplacian;
}

std::string Graph::NodeName(Index i) const {
  assert(i >= 0 && i < num_nodes_);
  return names_.empty() ? std::to_string(i) : names_[static_cast<std::size_t>(i)];
}

std::vector<Index> Graph::ComponentSizes() const {
  std::vector<Index> sizes;
  if (!directed_) {
    std::vector<char> reached(num_nodes_, 0);
    std::vector<Index> queue;
    for (Index s = 0; s < num_nodes_; ++s) {
      if (!reached[s]) sizes.push_back(MarkReached(adjacency_, {s}, reached, queue));
    }
  } else {
    const auto [component, count] = StronglyConnectedComponents(adjacency_);
    std::vector<Index> size(count, 0);
    std::vector<char> hears_outside(count, 0);
    for (Index i = 0; i < adjacency_.outerSize(); ++i) {
      ++size[component[i]];
      for (Adjacency::InnerIterator it(adjacency_, i); it; ++it) {
        if (component[it.col()] != component[i]) hears_outside[component[i]] = 1;
      }
    }
    for (Index c = 0; c < count; ++c) {
      if (!hears_outside[c]) sizes.push_back(size[c]);
    }
  }
  std::sort(sizes.begin(), sizes.end(), std::greater<>());
  return sizes;
}

bool Graph::IsConnected() const { return num_nodes_ >= 1 && NumComponents() == 1; }

Index Graph::NumReachedFrom(const std::vector<Index>& sources) const {
  for ([[maybe_unused]] Index s : sources) assert(s >= 0 && s < num_nodes_);
  std::vector<char> reached(num_nodes_, 0);
  std::vector<Index> queue;
  if (!directed_) return MarkReached(adjacency_, sources, reached, queue);
  // Information flows from j to every i with a_ij > 0: the listeners of j are column j of A.
  const Adjacency listeners = adjacency_.transpose();
  return MarkReached(listeners, sources, reached, queue);
}

Eigen::VectorXd LeaderPinning(Index num_nodes, const std::vector<Index>& leaders, double weight) {
  if (num_nodes < 1) {
    throw InputError(
        fmt::format("leader pinning needs at least one agent (num_nodes = {})", num_nodes));
  }
  if (leaders.empty()) {
    throw InputError("leader pinning: no agent hears the leader (the list of leaders is empty)");
  }
  if (!std::isfinite(weight) || !(weight > 0)) {
    throw InputError(fmt::format("leader pinning weight {} must be finite and > 0", weight));
  }
  Eigen::VectorXd a0 = Eigen::VectorXd::Zero(num_nodes);
  for (Index i : leaders) {
    if (i < 0 || i >= num_nodes) {
      throw InputError(
          fmt::format("leader pinning: agent {} out of range: expected 0..{}", i, num_nodes - 1));
    }
    if (a0[i] != 0) throw InputError(fmt::format("leader pinning: agent {} listed twice", i));
    a0[i] = weight;
  }
  return a0;
}

}  // namespace mfdc
