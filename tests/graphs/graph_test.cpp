#include "graphs/graph.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <algorithm>
#include <limits>
#include <random>
#include <set>
#include <utility>
#include <vector>
#include <string>

#include "core/error.h"

namespace mfdc {
namespace {

template <typename F>
std::string InputErrorMessage(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected InputError";
  return {};
}

TEST(Graph, RowsEqualEigensTripletAssembly) {
  using Index = Eigen::Index;
  // The rows built by counting and sorting against Eigen's setFromTriplets on the same edges, in
  // shuffled order, with hubs of a few hundred neighbours (the sort of long rows) and weights.
  std::mt19937_64 rng(7);
  const Index n = 2000;
  std::vector<Edge> edges;
  std::set<std::pair<Index, Index>> seen;
  auto add = [&](Index u, Index v) {
    if (u == v || !seen.insert({std::min(u, v), std::max(u, v)}).second) return;
    edges.push_back({u, v, 0.5 + static_cast<double>(rng() % 1000) / 1000});
  };
  for (Index u = 0; u < n; ++u) add(u, static_cast<Index>(rng() % n));
  for (Index hub : {3, 977}) {
    for (int j = 0; j < 400; ++j) add(hub, static_cast<Index>(rng() % n));
  }
  std::shuffle(edges.begin(), edges.end(), rng);
  for (const bool directed : {false, true}) {
    const Graph g = Graph::FromEdges(n, edges, directed);
    std::vector<Eigen::Triplet<double>> t;
    for (const Edge& e : edges) {
      t.emplace_back(static_cast<int>(e.to), static_cast<int>(e.from), e.weight);
      if (!directed) t.emplace_back(static_cast<int>(e.from), static_cast<int>(e.to), e.weight);
    }
    Graph::Adjacency reference(n, n);
    reference.setFromTriplets(t.begin(), t.end());
    ASSERT_EQ(g.adjacency().nonZeros(), reference.nonZeros());
    if (!directed) {
      EXPECT_GT(g.adjacency().outerIndexPtr()[4] - g.adjacency().outerIndexPtr()[3], 300);  // a long row
    }
    for (Index i = 0; i <= n; ++i) ASSERT_EQ(g.adjacency().outerIndexPtr()[i], reference.outerIndexPtr()[i]) << i;
    for (Index p = 0; p < reference.nonZeros(); ++p) {
      ASSERT_EQ(g.adjacency().innerIndexPtr()[p], reference.innerIndexPtr()[p]) << p;
      ASSERT_EQ(g.adjacency().valuePtr()[p], reference.valuePtr()[p]) << p;
    }
  }
  // A repeated edge in a hub's long row is found as in a short one.
  std::vector<Edge> repeated = edges;
  const Edge first = *std::find_if(edges.begin(), edges.end(), [](const Edge& e) { return e.from == 977 || e.to == 977; });
  repeated.push_back(first);
  EXPECT_THROW(Graph::FromEdges(n, repeated, false), InputError);
}

TEST(Graph, DirectedEdgeMeansToListensToFrom) {
  // Information flows 0 -> 1 with weight 2, so agent 1 listens to agent 0: a_10 = 2.
  const Graph g = Graph::FromEdges(3, {{0, 1, 2.0}, {1, 2, 0.5}}, true);
  const Eigen::MatrixXd a(g.adjacency());
  EXPECT_EQ(a(1, 0), 2.0);
  EXPECT_EQ(a(0, 1), 0.0);
  EXPECT_EQ(a(2, 1), 0.5);
  EXPECT_EQ(g.NumEdges(), 2);
  EXPECT_TRUE(g.directed());
  const Eigen::VectorXd d = g.InDegrees();
  EXPECT_EQ(d[0], 0.0);
  EXPECT_EQ(d[1], 2.0);
  EXPECT_EQ(d[2], 0.5);
  const Eigen::MatrixXd l(g.Laplacian());
  Eigen::MatrixXd expected(3, 3);
  expected << 0, 0, 0, -2, 2, 0, 0, -0.5, 0.5;
  EXPECT_EQ(l, expected);
}

TEST(Graph, UndirectedEdgeSetsBothEntries) {
  const Graph g = Graph::FromEdges(3, {{0, 1, 2.0}, {2, 1, 3.0}}, false);
  const Eigen::MatrixXd a(g.adjacency());
  EXPECT_EQ(a(0, 1), 2.0);
  EXPECT_EQ(a(1, 0), 2.0);
  EXPECT_EQ(a(1, 2), 3.0);
  EXPECT_EQ(a(2, 1), 3.0);
  EXPECT_EQ(g.NumEdges(), 2);
  const Eigen::MatrixXd l(g.Laplacian());
  EXPECT_EQ((l - l.transpose()).norm(), 0.0);
  EXPECT_NEAR((l * Eigen::VectorXd::Ones(3)).norm(), 0.0, 1e-15);
  EXPECT_EQ(l(1, 1), 5.0);
}

TEST(Graph, EdgesRoundTrip) {
  const std::vector<Edge> input = {{0, 3, 1.5}, {2, 1, 1.0}, {1, 3, 2.0}};
  for (bool directed : {false, true}) {
    const Graph g = Graph::FromEdges(4, input, directed);
    const Graph again = Graph::FromEdges(4, g.Edges(), directed);
    EXPECT_EQ(Eigen::MatrixXd(g.adjacency()), Eigen::MatrixXd(again.adjacency()));
    EXPECT_EQ(static_cast<Eigen::Index>(g.Edges().size()), g.NumEdges());
  }
}

TEST(Graph, RefusesDuplicateEdgeNamingBoth) {
  // Undirected: 1 - 0 repeats 0 - 1.
  const std::string msg = InputErrorMessage([] {
    Graph::FromEdges(3, {{0, 1, 1}, {1, 2, 1}, {1, 0, 1}}, false);
  });
  EXPECT_NE(msg.find("edge #2"), std::string::npos) << msg;
  EXPECT_NE(msg.find("duplicate"), std::string::npos) << msg;
  EXPECT_NE(msg.find("edge #0"), std::string::npos) << msg;
  // Directed: 0 -> 1 and 1 -> 0 are different arcs.
  EXPECT_NO_THROW(Graph::FromEdges(2, {{0, 1, 1}, {1, 0, 1}}, true));
  EXPECT_THROW(Graph::FromEdges(2, {{0, 1, 1}, {0, 1, 2}}, true), InputError);
}

TEST(Graph, FindDuplicateEdgeReportsFirstRepeat) {
  const std::vector<Edge> edges = {{0, 1, 1}, {2, 3, 1}, {3, 2, 1}, {1, 0, 1}, {0, 1, 1}};
  const auto dup = FindDuplicateEdge(edges, false);
  ASSERT_TRUE(dup.has_value());
  EXPECT_EQ(dup->first, 1u);
  EXPECT_EQ(dup->second, 2u);
  const auto directed_dup = FindDuplicateEdge(edges, true);
  ASSERT_TRUE(directed_dup.has_value());
  EXPECT_EQ(directed_dup->first, 0u);
  EXPECT_EQ(directed_dup->second, 4u);
  EXPECT_FALSE(FindDuplicateEdge({{0, 1, 1}, {1, 2, 1}}, false).has_value());
}

TEST(Graph, RefusesSelfLoopBadWeightAndOutOfRange) {
  EXPECT_NE(InputErrorMessage([] {
              Graph::FromEdges(3, {{1, 1, 1}}, false);
            }).find("self loop"),
            std::string::npos);
  for (double w : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN(),
                   std::numeric_limits<double>::infinity()}) {
    const std::string msg = InputErrorMessage([w] { Graph::FromEdges(3, {{0, 1, w}}, false); });
    EXPECT_NE(msg.find("must be finite and > 0"), std::string::npos) << msg;
  }
  const std::string msg = InputErrorMessage([] { Graph::FromEdges(3, {{0, 3, 1}}, false); });
  EXPECT_NE(msg.find("0..2"), std::string::npos) << msg;
  EXPECT_THROW(Graph::FromEdges(0, {}, false), InputError);
  EXPECT_THROW(Graph::FromEdges(2, {}, false, {"a"}), InputError);
  EXPECT_THROW(Graph::FromEdges(2, {}, false, {"a", "a"}), InputError);
}

TEST(Graph, NamesAreKept) {
  const Graph g = Graph::FromEdges(2, {{0, 1, 1}}, false, {"alpha", "beta"});
  EXPECT_EQ(g.NodeName(1), "beta");
  const Graph unnamed = Graph::FromEdges(2, {{0, 1, 1}}, false);
  EXPECT_EQ(unnamed.NodeName(1), "1");
}

TEST(Graph, UndirectedComponents) {
  // {0, 1, 2} path, {3, 4} edge, {5} isolated.
  const Graph g = Graph::FromEdges(6, {{0, 1, 1}, {1, 2, 1}, {3, 4, 1}}, false);
  EXPECT_FALSE(g.IsConnected());
  EXPECT_EQ(g.ComponentSizes(), (std::vector<Eigen::Index>{3, 2, 1}));
  EXPECT_EQ(g.NumReachedFrom({4}), 2);
  EXPECT_EQ(g.NumReachedFrom({0, 3}), 5);
  const Graph joined =
      Graph::FromEdges(6, {{0, 1, 1}, {1, 2, 1}, {3, 4, 1}, {2, 3, 1}, {5, 0, 1}}, false);
  EXPECT_TRUE(joined.IsConnected());
}

TEST(Graph, DirectedSpanningTree) {
  // 0 -> 1 -> 2: agent 0's information reaches everyone (a spanning tree rooted at 0).
  const Graph chain = Graph::FromEdges(3, {{0, 1, 1}, {1, 2, 1}}, true);
  EXPECT_TRUE(chain.IsConnected());
  EXPECT_EQ(chain.ComponentSizes(), (std::vector<Eigen::Index>{1}));
  EXPECT_EQ(chain.NumReachedFrom({0}), 3);
  EXPECT_EQ(chain.NumReachedFrom({1}), 2);
  EXPECT_EQ(chain.NumReachedFrom({2}), 1);
  // 0 -> 1 <- 2: two roots, no one reaches all.
  const Graph two_roots = Graph::FromEdges(3, {{0, 1, 1}, {2, 1, 1}}, true);
  EXPECT_FALSE(two_roots.IsConnected());
  EXPECT_EQ(two_roots.NumComponents(), 2);
  // A root group {0, 1} (a 2-cycle) feeding 2 and 3.
  const Graph root_cycle = Graph::FromEdges(4, {{0, 1, 1}, {1, 0, 1}, {1, 2, 1}, {2, 3, 1}}, true);
  EXPECT_TRUE(root_cycle.IsConnected());
  EXPECT_EQ(root_cycle.ComponentSizes(), (std::vector<Eigen::Index>{2}));
}

TEST(Graph, LongDirectedPathNeedsNoDeepRecursion) {
  const Eigen::Index n = 200'000;
  std::vector<Edge> edges;
  for (Eigen::Index i = 0; i + 1 < n; ++i) edges.push_back({i + 1, i, 1.0});  // root is n - 1
  const Graph g = Graph::FromEdges(n, edges, true);
  EXPECT_TRUE(g.IsConnected());
  EXPECT_EQ(g.NumReachedFrom({n - 1}), n);
  EXPECT_EQ(g.NumReachedFrom({0}), 1);
}

TEST(LeaderPinning, SetsListedAgents) {
  const Eigen::VectorXd a0 = LeaderPinning(4, {2, 0}, 1.5);
  EXPECT_EQ(a0, (Eigen::VectorXd(4) << 1.5, 0, 1.5, 0).finished());
  EXPECT_THROW(LeaderPinning(4, {}, 1.0), InputError);
  EXPECT_THROW(LeaderPinning(4, {4}, 1.0), InputError);
  EXPECT_THROW(LeaderPinning(4, {1, 1}, 1.0), InputError);
  EXPECT_THROW(LeaderPinning(4, {1}, 0.0), InputError);
}

}  // namespace
}  // namespace mfdc
