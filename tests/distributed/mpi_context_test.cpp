#include "distributed/mpi_context.h"

#include <gtest/gtest.h>

namespace mfdc {
namespace {

TEST(MpiContext, TwoRanksReduceGatherAndBroadcast) {
  ASSERT_TRUE(MpiContext::Active());
  ASSERT_EQ(MpiContext::Size(), 2);
  const int r = MpiContext::Rank();
  EXPECT_EQ(MpiContext::AllreduceSum(static_cast<double>(r + 1)), 3.0);
  EXPECT_EQ(MpiContext::AllreduceMax(static_cast<std::int64_t>(10 * r)), 10);
  std::vector<double> v{static_cast<double>(r), 5.0 - r};
  MpiContext::AllreduceMin(&v);
  EXPECT_EQ(v, (std::vector<double>{0.0, 4.0}));
  const auto all = MpiContext::GatherToRoot(std::string(static_cast<size_t>(r + 1), static_cast<char>('a' + r)));
  if (r == 0) {
    EXPECT_EQ(all, (std::vector<std::string>{"a", "bb"}));
  } else {
    EXPECT_TRUE(all.empty());
  }
  EXPECT_EQ(MpiContext::Broadcast(r == 0 ? "from root" : "ignored"), "from root");
  // ctest starts both ranks on this machine.
  EXPECT_EQ(MpiContext::RanksOnThisNode(), 2);
}

}  // namespace
}  // namespace mfdc
