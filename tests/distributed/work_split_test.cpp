#include "distributed/work_split.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>

#include "core/error.h"

namespace mfdc {
namespace {

TEST(WorkSplit, LargestFirstToTheLeastLoadedRank) {
  // By hand: 7 -> r0 (7), 6 -> r1 (6), 5 -> r1 (11), 4 -> r0 (11), 3 -> r0 (tie, lowest rank: 14),
  // 2 -> r1 (13). Items given out of order, so the indices differ from the ranks of the weights.
  const std::vector<std::uint64_t> weights{4, 7, 2, 5, 3, 6};
  const WorkSplit s = SplitByWeight(weights, 2);
  EXPECT_EQ(s.owner, (std::vector<int>{0, 0, 1, 1, 0, 1}));
  EXPECT_EQ(s.items[0], (std::vector<std::size_t>{0, 1, 4}));
  EXPECT_EQ(s.items[1], (std::vector<std::size_t>{2, 3, 5}));
  EXPECT_EQ(s.load, (std::vector<std::uint64_t>{14, 13}));
}

TEST(WorkSplit, EqualWeightsGoRoundRobinByIndex) {
  const WorkSplit s = SplitByWeight(std::vector<std::uint64_t>(7, 10), 3);
  EXPECT_EQ(s.owner, (std::vector<int>{0, 1, 2, 0, 1, 2, 0}));
  EXPECT_EQ(s.load, (std::vector<std::uint64_t>{30, 20, 20}));
}

TEST(WorkSplit, OneBigItemAndManySmallOnes) {
  // The big item alone on rank 0, every small one on rank 1 until it catches up.
  std::vector<std::uint64_t> weights(9, 1);
  weights[5] = 8;
  const WorkSplit s = SplitByWeight(weights, 2);
  EXPECT_EQ(s.items[0], (std::vector<std::size_t>{5}));
  EXPECT_EQ(s.items[1], (std::vector<std::size_t>{0, 1, 2, 3, 4, 6, 7, 8}));
  EXPECT_EQ(s.load, (std::vector<std::uint64_t>{8, 8}));
}

TEST(WorkSplit, CoversEveryItemOnceAndBalances) {
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<std::uint64_t> size(0, 1'000'000);
  for (int ranks = 1; ranks <= 6; ++ranks) {
    for (const std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{5}, std::size_t{40}}) {
      std::vector<std::uint64_t> weights(n);
      for (auto& w : weights) w = size(rng);
      const WorkSplit s = SplitByWeight(weights, ranks);
      ASSERT_EQ(s.owner.size(), n);
      ASSERT_EQ(s.items.size(), static_cast<std::size_t>(ranks));
      ASSERT_EQ(s.load.size(), static_cast<std::size_t>(ranks));
      std::vector<int> seen(n, 0);
      for (int r = 0; r < ranks; ++r) {
        std::uint64_t load = 0;
        for (const std::size_t i : s.items[static_cast<std::size_t>(r)]) {
          ASSERT_LT(i, n);
          ++seen[i];
          EXPECT_EQ(s.owner[i], r);
          load += weights[i];
        }
        EXPECT_TRUE(std::is_sorted(s.items[static_cast<std::size_t>(r)].begin(), s.items[static_cast<std::size_t>(r)].end()));
        EXPECT_EQ(load, s.load[static_cast<std::size_t>(r)]);
      }
      EXPECT_TRUE(std::all_of(seen.begin(), seen.end(), [](int c) { return c == 1; }));
      if (n == 0) continue;
      // Each item goes to the least loaded rank, so the most loaded rank was the least loaded one
      // before its last item: the loads differ by at most the largest item, and the largest load
      // is at most the mean load plus the largest item.
      const std::uint64_t largest = *std::max_element(weights.begin(), weights.end());
      const std::uint64_t total = std::accumulate(weights.begin(), weights.end(), std::uint64_t{0});
      const auto [lo, hi] = std::minmax_element(s.load.begin(), s.load.end());
      EXPECT_LE(*hi - *lo, largest);
      EXPECT_LE(static_cast<double>(*hi), static_cast<double>(total) / ranks + static_cast<double>(largest));
      // Deterministic: the same weights give the same split.
      EXPECT_EQ(SplitByWeight(weights, ranks).owner, s.owner);
    }
  }
}

TEST(WorkSplit, MoreRanksThanItemsLeavesSomeEmpty) {
  const WorkSplit s = SplitByWeight({3, 9}, 4);
  EXPECT_EQ(s.owner, (std::vector<int>{1, 0}));
  EXPECT_TRUE(s.items[2].empty());
  EXPECT_TRUE(s.items[3].empty());
}

TEST(WorkSplit, RefusesZeroRanks) {
  try {
    SplitByWeight({1, 2}, 0);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("ranks = 0"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace mfdc
