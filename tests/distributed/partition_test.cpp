#include "distributed/partition.h"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace mfdc
