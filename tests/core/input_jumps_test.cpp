// Where a logged input jumps (core/input_jumps.h).
#include "core/input_jumps.h"

#include <gtest/gtest.h>

#include <cmath>

namespace mfdc {
namespace {

TEST(FindInputJumps, FindsEverySwitchOfAHeldInputAndNoneOfASmoothOne) {
  const Eigen::Index m = 400;
  Eigen::MatrixXd U(m, 2);
  for (Eigen::Index i = 0; i < m; ++i) {
    U(i, 0) = i < 100 ? 0.5 : i < 250 ? -1.0 : 2.0;   // held: switches at 100 and 250
    U(i, 1) = std::sin(0.05 * static_cast<double>(i));  // smooth
  }
  EXPECT_EQ(FindInputJumps(U.col(0)), (std::vector<Eigen::Index>{100, 250}));
  EXPECT_TRUE(FindInputJumps(U.col(1)).empty());
  // Several inputs: the union of their jumps, in order.
  U.col(1).tail(100).array() += 1.0;
  EXPECT_EQ(FindInputJumps(U), (std::vector<Eigen::Index>{100, 250, 300}));
  // A single-sample spike is two equal increments side by side, not a switch.
  Eigen::MatrixXd spike = Eigen::MatrixXd::Zero(50, 1);
  spike(20, 0) = 1.0;
  EXPECT_TRUE(FindInputJumps(spike).empty());
}

TEST(FindInputJumps, AStepOnASlopeCountsOnlyBeyondTheRatioOfItsNeighbours) {
  Eigen::MatrixXd U(100, 1);
  for (Eigen::Index i = 0; i < 100; ++i) U(i, 0) = 0.01 * static_cast<double>(i);
  EXPECT_TRUE(FindInputJumps(U).empty());
  U.bottomRows(50).array() += 0.1;  // an increment 11 times its neighbours'
  EXPECT_TRUE(FindInputJumps(U, 20.0).empty());
  EXPECT_EQ(FindInputJumps(U, 5.0), (std::vector<Eigen::Index>{50}));
}

TEST(FindInputJumps, AConstantInputOrRoundingNoiseHasNoJump) {
  Eigen::MatrixXd U = Eigen::MatrixXd::Constant(50, 1, 3.0);
  EXPECT_TRUE(FindInputJumps(U).empty());
  U(20, 0) += 1e-14;  // below the absolute floor 1e-12 (1 + max |u|)
  EXPECT_TRUE(FindInputJumps(U).empty());
  EXPECT_TRUE(FindInputJumps(Eigen::MatrixXd::Zero(1, 1)).empty());
}

// The detector fed a few rows at a time (as the streaming reader does) decides as on the whole.
TEST(InputJumpDetector, BlocksOfAnySizeGiveTheJumpsOfTheWholeLog) {
  Eigen::MatrixXd U(300, 2);
  for (Eigen::Index i = 0; i < 300; ++i) {
    U(i, 0) = (i / 37) % 2 == 0 ? 1.0 : -0.5;
    U(i, 1) = std::cos(0.03 * static_cast<double>(i)) + (i >= 123 ? 0.7 : 0.0);
  }
  const std::vector<Eigen::Index> whole = FindInputJumps(U);
  ASSERT_FALSE(whole.empty());
  for (const Eigen::Index block : {1, 2, 7, 64}) {
    Eigen::VectorXd floors(2);
    for (Eigen::Index c = 0; c < 2; ++c) floors[c] = InputJumpFloor(U.col(c).cwiseAbs().maxCoeff());
    InputJumpDetector detector(floors, 20.0);
    std::vector<Eigen::Index> jumps;
    for (Eigen::Index at = 0; at < U.rows(); at += block) detector.Append(U.middleRows(at, std::min(block, U.rows() - at)), &jumps);
    detector.Finish(&jumps);
    EXPECT_EQ(jumps, whole) << "blocks of " << block;
  }
}

}  // namespace
}  // namespace mfdc
