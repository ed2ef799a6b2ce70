#include "distributed/halo_exchange.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "core/error.h"
#include "distributed/mpi_context.h"
#include "graphs/graph_spec.h"

namespace mfdc {
namespace {

// A recognisable value of state c of global agent g.
double Tag(std::int64_t g, int c) { return 1000.0 * static_cast<double>(c + 1) + static_cast<double>(g); }

// Fills the owned part of a local state with the tags, runs one exchange, and returns the state.
std::vector<double> ExchangeTags(HaloExchange& halo) {
  const int n = halo.values_per_agent();
  std::vector<double> x(static_cast<size_t>(halo.local_size()), -1.0);
  for (std::int64_t l = 0; l < halo.num_owned(); ++l)
    for (int c = 0; c < n; ++c) x[static_cast<size_t>(l * n + c)] = Tag(halo.local_to_global()[static_cast<size_t>(l)], c);
  halo.Start(x.data());
  halo.Progress();
  halo.Finish();
  return x;
}

TEST(HaloExchange, RingOfTenSplitFiveFiveReceivesTheTwoSeamNeighbours) {
  ASSERT_EQ(MpiContext::Size(), 2);
  const int rank = MpiContext::Rank();
  const Graph ring = MakeGraph("ring", 10, 1);
  const Partition p = PartitionContiguous(ring, 2);
  HaloExchange halo(ring, p, 2);
  // Rank 0 owns 0..4: interior 1, 2, 3; boundary 0 (hears 9) and 4 (hears 5); halo 5, 9.
  // Rank 1 owns 5..9: interior 6, 7, 8; boundary 5 (hears 4) and 9 (hears 0); halo 0, 4.
  const std::vector<std::int64_t> expected =
      rank == 0 ? std::vector<std::int64_t>{1, 2, 3, 0, 4, 5, 9} : std::vector<std::int64_t>{6, 7, 8, 5, 9, 0, 4};
  EXPECT_EQ(halo.local_to_global(), expected);
  EXPECT_EQ(halo.num_interior(), 3);
  EXPECT_EQ(halo.num_owned(), 5);
  EXPECT_EQ(halo.num_halo(), 2);
  ASSERT_EQ(halo.neighbors().size(), 1u);
  EXPECT_EQ(halo.neighbors()[0].rank, 1 - rank);
  EXPECT_EQ(halo.neighbors()[0].recv_count, 2);
  EXPECT_EQ(halo.BytesSentPerExchange(), 2 * 2 * 8);  // two agents of two doubles
  EXPECT_EQ(halo.TotalBytesPerExchange(), 2 * 2 * 2 * 8);
  const std::vector<double> x = ExchangeTags(halo);
  for (std::int64_t l = 5; l < 7; ++l) {
    const std::int64_t g = expected[static_cast<size_t>(l)];
    EXPECT_EQ(x[static_cast<size_t>(2 * l)], Tag(g, 0)) << "halo agent " << g;
    EXPECT_EQ(x[static_cast<size_t>(2 * l + 1)], Tag(g, 1)) << "halo agent " << g;
  }
  // The local rows are the global ones, renumbered: local agent 3 (global 0 or 5) hears its two
  // ring neighbours.
  const auto& adj = halo.local_graph().adjacency();
  std::vector<std::int64_t> heard;
  for (Graph::Adjacency::InnerIterator it(adj, 3); it; ++it) heard.push_back(expected[static_cast<size_t>(it.col())]);
  std::sort(heard.begin(), heard.end());
  EXPECT_EQ(heard, rank == 0 ? (std::vector<std::int64_t>{1, 9}) : (std::vector<std::int64_t>{4, 6}));
}

TEST(HaloExchange, SmallWorldHaloHoldsEveryOutsideNeighbourAndRowsMatch) {
  const Graph g = MakeGraph("ws:k=6,p=0.2", 400, 7);
  const Partition p = PartitionContiguous(g, MpiContext::Size());
  HaloExchange halo(g, p, 3);
  const auto& l2g = halo.local_to_global();
  const std::int64_t begin = p.Begin(MpiContext::Rank()), end = p.End(MpiContext::Rank());
  // Owned first (interior, then boundary), then outside agents only.
  for (std::int64_t l = 0; l < halo.num_local(); ++l) {
    const bool owned = l2g[static_cast<size_t>(l)] >= begin && l2g[static_cast<size_t>(l)] < end;
    EXPECT_EQ(owned, l < halo.num_owned()) << "local " << l;
  }
  const std::vector<double> x = ExchangeTags(halo);
  for (std::int64_t l = 0; l < halo.num_local(); ++l)
    for (int c = 0; c < 3; ++c) ASSERT_EQ(x[static_cast<size_t>(3 * l + c)], Tag(l2g[static_cast<size_t>(l)], c)) << "local " << l;
  // Each owned row lists the same agents as the global row; interior rows stay inside the block.
  const auto& local = halo.local_graph().adjacency();
  const auto& global = g.adjacency();
  for (std::int64_t l = 0; l < halo.num_owned(); ++l) {
    std::vector<std::int64_t> a, b;
    for (Graph::Adjacency::InnerIterator it(local, l); it; ++it) a.push_back(l2g[static_cast<size_t>(it.col())]);
    for (Graph::Adjacency::InnerIterator it(global, l2g[static_cast<size_t>(l)]); it; ++it) b.push_back(it.col());
    std::sort(a.begin(), a.end());
    EXPECT_EQ(a, b) << "agent " << l2g[static_cast<size_t>(l)];
    if (l < halo.num_interior()) {
      for (Graph::Adjacency::InnerIterator it(local, l); it; ++it) EXPECT_LT(it.col(), halo.num_owned());
    }
  }
}

TEST(HaloExchange, ProjectedHaloCarriesPxOfEachNeighbourInPlaceOfItsStates) {
  const Graph g = MakeGraph("ws:k=4,p=0.3", 300, 3);
  const Partition p = PartitionContiguous(g, MpiContext::Size());
  const Eigen::MatrixXd P = (Eigen::MatrixXd(2, 3) << 1, -2, 0.5, 0, 3, -1).finished();
  HaloExchange halo(g, p, 3, P);
  HaloExchange plain(g, p, 3);
  EXPECT_EQ(halo.values_per_halo_agent(), 2);
  EXPECT_EQ(halo.halo_offset(), 3 * halo.num_owned());
  EXPECT_EQ(halo.local_size(), 3 * halo.num_owned() + 2 * halo.num_halo());
  // Two of three values per halo agent: two thirds of the plain exchange's bytes.
  EXPECT_EQ(3 * halo.BytesSentPerExchange(), 2 * plain.BytesSentPerExchange());
  if (MpiContext::Size() > 1) {
    EXPECT_GT(halo.num_halo(), 0);
  }
  const std::vector<double> x = ExchangeTags(halo);
  const auto& l2g = halo.local_to_global();
  for (std::int64_t h = 0; h < halo.num_halo(); ++h) {
    const std::int64_t j = l2g[static_cast<size_t>(halo.num_owned() + h)];
    for (int r = 0; r < 2; ++r) {
      const double expected = P(r, 0) * Tag(j, 0) + P(r, 1) * Tag(j, 1) + P(r, 2) * Tag(j, 2);
      EXPECT_DOUBLE_EQ(x[static_cast<size_t>(halo.halo_offset() + 2 * h + r)], expected) << "halo agent " << j;
    }
  }
  // The owned part is untouched.
  for (std::int64_t l = 0; l < halo.num_owned(); ++l)
    EXPECT_EQ(x[static_cast<size_t>(3 * l + 1)], Tag(l2g[static_cast<size_t>(l)], 1));
  EXPECT_THROW(HaloExchange(g, p, 2, P), InputError);
}

}  // namespace
}  // namespace mfdc
