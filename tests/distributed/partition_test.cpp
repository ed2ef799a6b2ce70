#include "distributed/partition.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "core/error.h"
#include "graphs/graph_generators.h"
#include "graphs/graph_spec.h"

namespace mfdc {
namespace {

// Every agent in exactly one block, blocks non-empty and in order, RankOf agreeing.
void ExpectCovers(const Partition& p, std::int64_t N, int ranks) {
  ASSERT_EQ(p.num_ranks(), ranks);
  EXPECT_EQ(p.Begin(0), 0);
  EXPECT_EQ(p.End(ranks - 1), N);
  std::vector<int> owner(static_cast<size_t>(N), -1);
  for (int r = 0; r < ranks; ++r) {
    EXPECT_GT(p.Size(r), 0) << "rank " << r;
    for (std::int64_t i = p.Begin(r); i < p.End(r); ++i) {
      EXPECT_EQ(owner[static_cast<size_t>(i)], -1) << "agent " << i << " in two blocks";
      owner[static_cast<size_t>(i)] = r;
    }
  }
  for (std::int64_t i = 0; i < N; ++i) {
    ASSERT_NE(owner[static_cast<size_t>(i)], -1) << "agent " << i << " in no block";
    EXPECT_EQ(p.RankOf(i), owner[static_cast<size_t>(i)]) << "agent " << i;
  }
}

double BlockCost(const Graph& g, const Partition& p, int r) {
  const int* outer = g.adjacency().outerIndexPtr();
  return static_cast<double>(p.Size(r) + outer[p.End(r)] - outer[p.Begin(r)]);
}

TEST(Partition, RingOfTenSplitsInHalvesWithTwoCutEdges) {
  const Graph ring = MakeGraph("ring", 10, 1);
  const Partition p = PartitionContiguous(ring, 2);
  EXPECT_EQ(p.offsets, (std::vector<std::int64_t>{0, 5, 10}));
  // The ring's edges 4-5 and 9-0 cross the split.
  EXPECT_EQ(CutEdges(ring, p), 2);
}

TEST(Partition, SmallWorldAndGridBlocksCoverAndBalance) {
  for (const std::string spec : {"ws:k=6,p=0.1", "grid:25x40", "ba:m=3"}) {
    const Graph g = MakeGraph(spec, 1000, 3);
    const int* outer = g.adjacency().outerIndexPtr();
    int max_row = 0;
    for (Eigen::Index i = 0; i < g.num_nodes(); ++i) max_row = std::max(max_row, outer[i + 1] - outer[i]);
    for (int ranks : {1, 2, 3, 7}) {
      SCOPED_TRACE(spec + " on " + std::to_string(ranks) + " ranks");
      const Partition p = PartitionContiguous(g, ranks);
      ExpectCovers(p, 1000, ranks);
      // Each block within one agent's cost (1 + its row) of the ideal share, either side of a split.
      const double ideal = static_cast<double>(1000 + outer[1000]) / ranks;
      for (int r = 0; r < ranks; ++r) EXPECT_LE(std::abs(BlockCost(g, p, r) - ideal), 2.0 * (1 + max_row)) << "rank " << r;
      // Cut edges against a count over the edge list.
      std::int64_t cut = 0;
      for (const Edge& e : g.Edges()) cut += p.RankOf(e.from) != p.RankOf(e.to);
      EXPECT_EQ(CutEdges(g, p), cut);
    }
  }
}

TEST(Partition, EveryRankGetsAnAgentEvenWhenCostsAreUneven) {
  // A star: agent 0 holds half of all adjacency entries, so the cost alone would leave rank 0
  // with it and little else; every block must still be non-empty.
  const Graph star = MakeGraph("star", 6, 1);
  ExpectCovers(PartitionContiguous(star, 6), 6, 6);
  ExpectCovers(PartitionContiguous(star, 4), 6, 4);
}

TEST(Partition, RefusesMoreRanksThanAgents) {
  const Graph path = MakeGraph("path", 3, 1);
  try {
    PartitionContiguous(path, 5);
    FAIL() << "5 ranks for 3 agents accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("5 ranks for 3 agents"), std::string::npos) << e.what();
  }
  EXPECT_THROW(PartitionContiguous(path, 0), InputError);
}

// A ring whose agents carry shuffled numbers: index blocks cut about half its edges, the graph
// partitioner finds the two arcs (a handful of cut edges).
TEST(Partition, MetisFindsTheArcsOfAShuffledRing) {
  const std::int64_t N = 1000;
  std::vector<std::int64_t> label(static_cast<size_t>(N));
  for (std::int64_t i = 0; i < N; ++i) label[static_cast<size_t>(i)] = i;
  std::uint64_t s = 12345;
  for (std::int64_t i = N - 1; i > 0; --i) {  // Fisher-Yates with a fixed LCG
    s = s * 6364136223846793005ULL + 1442695040888963407ULL;
    std::swap(label[static_cast<size_t>(i)], label[static_cast<size_t>((s >> 33) % static_cast<std::uint64_t>(i + 1))]);
  }
  std::vector<Edge> edges;
  for (std::int64_t i = 0; i < N; ++i) edges.push_back({label[static_cast<size_t>(i)], label[static_cast<size_t>((i + 1) % N)], 1.0});
  const Graph shuffled = Graph::FromEdges(N, edges, false);
  for (int ranks : {2, 4}) {
    const Partition metis = PartitionMetis(shuffled, ranks);
    ExpectCovers(metis, N, ranks);
    // `order` is a permutation of the agents.
    ASSERT_EQ(metis.order.size(), static_cast<size_t>(N));
    std::vector<std::int64_t> sorted = metis.order;
    std::sort(sorted.begin(), sorted.end());
    for (std::int64_t i = 0; i < N; ++i) ASSERT_EQ(sorted[static_cast<size_t>(i)], i);
    const Graph renumbered = RenumberedGraph(shuffled, metis.order);
    const std::int64_t cut = CutEdges(renumbered, metis);
    const std::int64_t blocks_cut = CutEdges(shuffled, PartitionContiguous(shuffled, ranks));
    EXPECT_LE(cut, 4 * ranks) << ranks << " ranks";
    EXPECT_GT(blocks_cut, N / 4) << ranks << " ranks";
    // Balanced: every part within 5 % of N / ranks (all agents cost 3).
    for (int r = 0; r < ranks; ++r) EXPECT_NEAR(static_cast<double>(metis.Size(r)), static_cast<double>(N) / ranks, 0.05 * N / ranks);
    // The renumbered graph has the same edges: position g hears what agent order[g] heard.
    for (std::int64_t g = 0; g < N; ++g) {
      std::vector<std::int64_t> a, b;
      for (Graph::Adjacency::InnerIterator it(renumbered.adjacency(), g); it; ++it) a.push_back(metis.Original(it.col()));
      for (Graph::Adjacency::InnerIterator it(shuffled.adjacency(), metis.Original(g)); it; ++it) b.push_back(it.col());
      std::sort(a.begin(), a.end());
      ASSERT_EQ(a, b) << "position " << g;
    }
  }
  EXPECT_TRUE(PartitionMetis(shuffled, 1).order.empty());
  EXPECT_THROW(PartitionMetis(shuffled, 1001), InputError);
  EXPECT_THROW(RenumberedGraph(shuffled, {0, 1, 2}), InputError);
  std::vector<std::int64_t> repeated(static_cast<size_t>(N), 0);
  EXPECT_THROW(RenumberedGraph(shuffled, repeated), InputError);
}

}  // namespace
}  // namespace mfdc
