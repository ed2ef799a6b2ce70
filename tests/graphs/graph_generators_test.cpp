#include "graphs/graph_generators.h"
#include "graphs/laplacian_spectrum.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdint>
#include <string>

#include "core/error.h"

namespace mfdc {
namespace {

// The invariants every undirected generator must meet: L 1 = 0, L symmetric, A without a diagonal.
void ExpectUndirectedLaplacian(const Graph& g, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_FALSE(g.directed());
  const Eigen::SparseMatrix<double> l = g.Laplacian();
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(g.num_nodes());
  EXPECT_LE((l * ones).cwiseAbs().maxCoeff(), 1e-12);
  const Eigen::SparseMatrix<double> lt = l.transpose();
  EXPECT_EQ((l - lt).norm(), 0.0);
  EXPECT_EQ(g.adjacency().diagonal().cwiseAbs().sum(), 0.0);
}

Eigen::VectorXd Degrees(const Graph& g) { return g.InDegrees(); }

TEST(Generators, DeterministicShapes) {
  const Graph path = PathGraph(7);
  ExpectUndirectedLaplacian(path, "path");
  EXPECT_EQ(path.NumEdges(), 6);
  EXPECT_EQ(Degrees(path)[0], 1.0);
  EXPECT_EQ(Degrees(path)[3], 2.0);

  const Graph ring = RingGraph(9);
  ExpectUndirectedLaplacian(ring, "ring");
  EXPECT_EQ(ring.NumEdges(), 9);
  EXPECT_EQ(Degrees(ring).minCoeff(), 2.0);
  EXPECT_EQ(Degrees(ring).maxCoeff(), 2.0);

  const Graph star = StarGraph(8);
  ExpectUndirectedLaplacian(star, "star");
  EXPECT_EQ(star.NumEdges(), 7);
  EXPECT_EQ(Degrees(star)[0], 7.0);
  EXPECT_EQ(Degrees(star).tail(7).maxCoeff(), 1.0);

  const Graph complete = CompleteGraph(10);
  ExpectUndirectedLaplacian(complete, "complete");
  EXPECT_EQ(complete.NumEdges(), 45);
  EXPECT_EQ(Degrees(complete).minCoeff(), 9.0);

  const Graph grid = GridGraph(4, 6);
  ExpectUndirectedLaplacian(grid, "grid");
  EXPECT_EQ(grid.NumEdges(), 4 * 5 + 6 * 3);
  EXPECT_EQ(Degrees(grid)[0], 2.0);          // corner
  EXPECT_EQ(Degrees(grid)[1 * 6 + 2], 4.0);  // interior
  EXPECT_EQ(Eigen::MatrixXd(grid.adjacency())(1 * 6 + 2, 2 * 6 + 2), 1.0);
  for (const Graph* g : {&path, &ring, &star, &complete, &grid}) EXPECT_TRUE(g->IsConnected());
}

TEST(Generators, ErdosRenyiEdgeCountWithinFourSigma) {
  const Eigen::Index n = 3000;
  const double p = 0.004;
  const double pairs = 0.5 * n * (n - 1);
  const double mean = p * pairs, sigma = std::sqrt(pairs * p * (1 - p));
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const Graph g = ErdosRenyiGraph(n, p, seed);
    ExpectUndirectedLaplacian(g, "er");
    EXPECT_NEAR(static_cast<double>(g.NumEdges()), mean, 4 * sigma) << "seed " << seed;
  }
}

TEST(Generators, ErdosRenyiSpreadsEdgesOverAllPairs) {
  // Every agent of G(n, p) has Binomial(n - 1, p) neighbours; with mean 40 a node cut off from a
  // part of the pair list by a skipping bug would show up as a degree far below the mean.
  const Eigen::Index n = 2000;
  const Graph g = ErdosRenyiGraph(n, 40.0 / (n - 1), 7);
  const Eigen::VectorXd d = Degrees(g);
  EXPECT_NEAR(d.head(n / 2).mean(), 40.0, 1.0);
  EXPECT_NEAR(d.tail(n / 2).mean(), 40.0, 1.0);
  EXPECT_GT(d.minCoeff(), 10.0);
}

TEST(Generators, ErdosRenyiExtremes) {
  EXPECT_EQ(ErdosRenyiGraph(50, 0.0, 1).NumEdges(), 0);
  EXPECT_EQ(ErdosRenyiGraph(50, 1.0, 1).NumEdges(), 50 * 49 / 2);
  EXPECT_EQ(ErdosRenyiGraph(1, 0.5, 1).NumEdges(), 0);
}

TEST(Generators, SeedsAreDeterministic) {
  auto same = [](const Graph& a, const Graph& b) {
    return a.adjacency().nonZeros() == b.adjacency().nonZeros() &&
           Eigen::MatrixXd(a.adjacency()) == Eigen::MatrixXd(b.adjacency());
  };
  EXPECT_TRUE(same(ErdosRenyiGraph(200, 0.05, 11), ErdosRenyiGraph(200, 0.05, 11)));
  EXPECT_FALSE(same(ErdosRenyiGraph(200, 0.05, 11), ErdosRenyiGraph(200, 0.05, 12)));
  EXPECT_TRUE(same(WattsStrogatzGraph(200, 6, 0.2, 5), WattsStrogatzGraph(200, 6, 0.2, 5)));
  EXPECT_FALSE(same(WattsStrogatzGraph(200, 6, 0.2, 5), WattsStrogatzGraph(200, 6, 0.2, 6)));
  EXPECT_TRUE(same(BarabasiAlbertGraph(200, 3, 9), BarabasiAlbertGraph(200, 3, 9)));
  EXPECT_FALSE(same(BarabasiAlbertGraph(200, 3, 9), BarabasiAlbertGraph(200, 3, 10)));
}

TEST(Generators, WattsStrogatzEdgeCountAndMeanDegree) {
  const Eigen::Index n = 5000, k = 6;
  for (double p : {0.0, 0.1, 0.5, 1.0}) {
    const Graph g = WattsStrogatzGraph(n, k, p, 3);
    ExpectUndirectedLaplacian(g, "ws p=" + std::to_string(p));
    EXPECT_EQ(g.NumEdges(), n * k / 2);
    EXPECT_DOUBLE_EQ(Degrees(g).mean(), static_cast<double>(k));
  }
  // p = 0 is the ring lattice: every agent joined to its 3 nearest on each side.
  const Graph lattice = WattsStrogatzGraph(20, 6, 0.0, 3);
  const Eigen::MatrixXd a(lattice.adjacency());
  EXPECT_EQ(a(0, 3), 1.0);
  EXPECT_EQ(a(0, 17), 1.0);
  EXPECT_EQ(a(0, 4), 0.0);
}

TEST(Generators, WattsStrogatzGraphsStayTheSameForTheSameSeed) {
  // A seed names a graph across versions (scenarios and scripts cite them): an FNV-1a hash of
  // the adjacency pattern against the one the generator gave when it kept a set of every edge
  // (before it kept only the rewired ones), for sparse, dense (every slot rewired, n = k + 1) and
  // 300,000-edge cases.
  auto hash = [](const Graph& g) {
    const auto& a = g.adjacency();
    std::uint64_t h = 1469598103934665603ULL;
    for (Eigen::Index i = 0; i < a.outerSize(); ++i)
      for (int q = a.outerIndexPtr()[i]; q < a.outerIndexPtr()[i + 1]; ++q) {
        h ^= static_cast<std::uint64_t>(i * 2654435761u) ^ static_cast<std::uint64_t>(a.innerIndexPtr()[q]);
        h *= 1099511628211ULL;
      }
    return h;
  };
  EXPECT_EQ(hash(WattsStrogatzGraph(200, 6, 0.2, 5)), 0xbc84de7ee9bf137bULL);
  EXPECT_EQ(hash(WattsStrogatzGraph(7, 6, 1.0, 1)), 0xcb242d08e44fe653ULL);
  EXPECT_EQ(hash(WattsStrogatzGraph(9, 4, 0.9, 4)), 0xede163e47b49e4a1ULL);
  EXPECT_EQ(hash(WattsStrogatzGraph(1000, 10, 1.0, 9)), 0x592de0e0da1416e9ULL);
  EXPECT_EQ(hash(WattsStrogatzGraph(30, 28, 0.7, 8)), 0x3c26de860a3223cdULL);
  EXPECT_EQ(hash(WattsStrogatzGraph(100000, 6, 0.1, 42)), 0xef1367a8cf5e3949ULL);
}

TEST(Generators, WattsStrogatzRewiresAboutAFractionP) {
  // Each of the n k / 2 lattice edges is rewired with probability p (a few land back on lattice
  // positions, negligible at this n), so the number of non-lattice edges is about
  // Binomial(n k / 2, p).
  const Eigen::Index n = 4000, k = 4;
  const double p = 0.2;
  const Graph g = WattsStrogatzGraph(n, k, p, 17);
  Eigen::Index long_range = 0;
  for (const Edge& e : g.Edges()) {
    const Eigen::Index gap = std::abs(e.to - e.from);
    if (std::min(gap, n - gap) > k / 2) ++long_range;
  }
  const double m = n * k / 2.0, sigma = std::sqrt(m * p * (1 - p));
  EXPECT_NEAR(static_cast<double>(long_range), m * p, 4 * sigma + 0.01 * m * p);
}

TEST(Generators, BarabasiAlbertEdgeCountAndHubs) {
  const Eigen::Index n = 5000, m = 3;
  const Graph g = BarabasiAlbertGraph(n, m, 21);
  ExpectUndirectedLaplacian(g, "ba");
  EXPECT_EQ(g.NumEdges(), m * (m + 1) / 2 + (n - m - 1) * m);
  EXPECT_TRUE(g.IsConnected());
  const Eigen::VectorXd d = Degrees(g);
  EXPECT_GE(d.minCoeff(), static_cast<double>(m));
  // Preferential attachment grows hubs of degree ~ m sqrt(n) (~ 200 here); uniform attachment
  // would give a maximum near m log(n) (~ 25).
  EXPECT_GT(d.maxCoeff(), 80.0);
}

TEST(Generators, HubChainJoinsHubsByChains) {
  const Eigen::Index n = 974, m = 2, L = 20;
  const Graph g = HubChainGraph(n, m, L, 5);
  ExpectUndirectedLaplacian(g, "hubchain");
  const Eigen::Index chains = n / (2 * L), core = n - chains * L;
  EXPECT_EQ(g.NumEdges(), m * (m + 1) / 2 + (core - m - 1) * m + chains * (L + 1));
  EXPECT_TRUE(g.IsConnected());
  const Eigen::VectorXd d = Degrees(g);
  // Every chain agent has degree 2; the core has hubs.
  EXPECT_EQ(d.tail(chains * L).minCoeff(), 2.0);
  EXPECT_EQ(d.tail(chains * L).maxCoeff(), 2.0);
  EXPECT_GT(d.head(core).maxCoeff(), 20.0);
  // A chain of L agents between two core agents is a path of L + 1 edges: lambda_2 is far below
  // the core's alone.
  EXPECT_LT(AlgebraicConnectivity(g), 0.5 * AlgebraicConnectivity(BarabasiAlbertGraph(core, m, 5)));
  EXPECT_THROW(HubChainGraph(10, 2, 0, 1), InputError);
  EXPECT_THROW(HubChainGraph(4, 3, 1, 1), InputError);
}

TEST(Generators, RefuseInvalidParameters) {
  EXPECT_THROW(PathGraph(0), InputError);
  EXPECT_THROW(RingGraph(2), InputError);
  EXPECT_THROW(StarGraph(1), InputError);
  EXPECT_THROW(CompleteGraph(1), InputError);
  EXPECT_THROW(CompleteGraph(100000), InputError);
  EXPECT_THROW(GridGraph(0, 3), InputError);
  EXPECT_THROW(ErdosRenyiGraph(10, 1.5, 1), InputError);
  EXPECT_THROW(ErdosRenyiGraph(10, -0.1, 1), InputError);
  EXPECT_THROW(ErdosRenyiGraph(1'000'000, 0.5, 1), InputError);
  EXPECT_THROW(WattsStrogatzGraph(10, 3, 0.1, 1), InputError);
  EXPECT_THROW(WattsStrogatzGraph(10, 10, 0.1, 1), InputError);
  EXPECT_THROW(WattsStrogatzGraph(10, 4, 2.0, 1), InputError);
  EXPECT_THROW(BarabasiAlbertGraph(10, 0, 1), InputError);
  EXPECT_THROW(BarabasiAlbertGraph(10, 10, 1), InputError);
}

}  // namespace
}  // namespace mfdc
