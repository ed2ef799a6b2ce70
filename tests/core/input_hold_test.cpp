#include "core/input_hold.h"

#include <gtest/gtest.h>

#include <cmath>

namespace mfdc {
namespace {

TEST(InputHold, AutoHoldsStepInputsAndInterpolatesSmoothOnes) {
  const Eigen::Index m = 1000;
  Eigen::MatrixXd held(m, 2), smooth(m, 1), mixed(m, 2);
  for (Eigen::Index i = 0; i < m; ++i) {
    held(i, 0) = static_cast<double>(i / 40 % 3);  // a value held for 40 samples
    held(i, 1) = i < 500 ? 1.0 : -1.0;
    smooth(i, 0) = std::sin(0.01 * static_cast<double>(i)) + 0.3 * std::sin(0.037 * static_cast<double>(i));
    mixed(i, 0) = held(i, 0);
    mixed(i, 1) = smooth(i, 0);
  }
  const Eigen::VectorXd f = ZeroIncrementFraction(held);
  // 999 increments: 24 switches in the first column (at multiples of 40), one in the second.
  EXPECT_NEAR(f[0], (999.0 - 24.0) / 999.0, 1e-15);
  EXPECT_NEAR(f[1], 998.0 / 999.0, 1e-15);
  EXPECT_EQ(ZeroIncrementFraction(smooth)[0], 0.0);
  EXPECT_EQ(ResolveInputHold(InputHold::kAuto, held), InputHold::kZeroOrderHold);
  EXPECT_EQ(ResolveInputHold(InputHold::kAuto, smooth), InputHold::kCubic);
  EXPECT_EQ(ResolveInputHold(InputHold::kAuto, mixed), InputHold::kCubic);  // every input must be held
  EXPECT_EQ(ResolveInputHold(InputHold::kAuto, Eigen::MatrixXd(m, 0)), InputHold::kZeroOrderHold);
  // An explicit choice is kept whatever the data.
  EXPECT_EQ(ResolveInputHold(InputHold::kLinear, held), InputHold::kLinear);
  EXPECT_EQ(ResolveInputHold(InputHold::kZeroOrderHold, smooth), InputHold::kZeroOrderHold);
  // Fewer than two samples: no increment, counted as held.
  EXPECT_EQ(ZeroIncrementFraction(Eigen::MatrixXd::Zero(1, 2)), Eigen::VectorXd::Ones(2));
}

}  // namespace
}  // namespace mfdc
