// The CAREX collection (tests/solvers/carex_cases.h) through SolveContinuousRiccati: every example
// scipy's solve_continuous_are solves is solved here with a residual at or below scipy's - its test's
// per-case tolerance 1.5 * 10^-decimals on max |residual|, and its measured relative residual where
// known - and the cases scipy's test marks as failures are checked as docs/riccati-carex.md lists
// them (example 11, whose Hamiltonian has eigenvalues on the axis, refused).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "solvers/riccati.h"
#include "tests/solvers/carex_cases.h"

namespace mfdc {
namespace {

using test::CarexCase;
using test::CarexRelativeResidual;
using test::CarexResidual;
using test::LoadCarexCase;

struct Outcome {
  bool solved = false;
  RiccatiSummary summary;
  Eigen::MatrixXd X;
  double residual = -1;           // scipy's measure, max |entry|
  double relative_residual = -1;  // ||Res||_F / ||X||_F
};

Outcome Solve(const CarexCase& c) {
  Outcome out;
  out.solved = SolveContinuousRiccati(RiccatiOptions{}, c.A, c.B, c.Q, c.R, &out.X, &out.summary);
  if (out.X.size() > 0) {
    out.residual = CarexResidual(c, out.X);
    out.relative_residual = CarexRelativeResidual(c, out.X);
  }
  // One line per example for docs/riccati-carex.md.
  std::printf("CAREX %2d  n = %3d  %-26s max|res| %.2e  relative %.2e\n", c.number, static_cast<int>(c.A.rows()),
              std::string(NameOf(out.summary.status)).c_str(), out.residual, out.relative_residual);
  return out;
}

class CarexSolvedByScipy : public ::testing::TestWithParam<int> {};

TEST_P(CarexSolvedByScipy, ResidualAtOrBelowScipy) {
  const CarexCase c = LoadCarexCase(GetParam());
  ASSERT_GT(c.scipy_decimals, 0);
  const Outcome out = Solve(c);
  ASSERT_TRUE(out.solved) << "CAREX " << c.number << ": " << out.summary.message;
  EXPECT_LT(out.residual, 1.5 * std::pow(10.0, -c.scipy_decimals)) << "CAREX " << c.number;
  if (c.scipy_relative_residual > 0) {
    EXPECT_LE(out.relative_residual, c.scipy_relative_residual) << "CAREX " << c.number;
  }
  EXPECT_LT(out.summary.closed_loop_eigenvalues.real().maxCoeff(), 0.0) << "CAREX " << c.number;
}

// Example 11 is in scipy's list too (its residual passes there) but has no stabilizing solution.
INSTANTIATE_TEST_SUITE_P(Carex, CarexSolvedByScipy,
                         ::testing::Values(1, 2, 3, 4, 5, 6, 8, 9, 10, 13, 14, 15, 16, 18));

TEST(CarexTest, Example11HasAxisEigenvaluesAndIsRefused) {
  // A = [3 1; 4 2], B = [1; 1], Q = -[11 5; 5 2]: the Hamiltonian has a defective pair at +-i (computed
  // 1.3e-8 from the axis, within its rounding error bound), so no stabilizing solution exists; a
  // solver that orders the split pair returns an X whose A - B K has an eigenvalue on the axis.
  const CarexCase c = LoadCarexCase(11);
  const Outcome out = Solve(c);
  EXPECT_FALSE(out.solved);
  EXPECT_EQ(out.summary.status, RiccatiStatus::kImaginaryAxisEigenvalues) << out.summary.message;
  EXPECT_NE(out.summary.message.find("imaginary axis"), std::string::npos) << out.summary.message;
}

TEST(CarexTest, Example14WellConditionedNearAxisIsSolved) {
  // Eigenvalues of H at 5e-13 +- i from the axis, yet well conditioned (s = 1): solvable.
  const CarexCase c = LoadCarexCase(14);
  const Outcome out = Solve(c);
  ASSERT_TRUE(out.solved) << out.summary.message;
  EXPECT_LT(out.residual, 1.5e-14);
}

// Examples scipy's test marks "bad residual accuracy": solved, with a small relative residual
// (X is large, so max |residual| is not small; see docs/riccati-carex.md).
class CarexIllConditioned : public ::testing::TestWithParam<int> {};

TEST_P(CarexIllConditioned, SolvedWithSmallRelativeResidual) {
  const CarexCase c = LoadCarexCase(GetParam());
  const Outcome out = Solve(c);
  ASSERT_TRUE(out.solved) << "CAREX " << c.number << ": " << out.summary.message;
  EXPECT_LE(out.relative_residual, 1e-8) << "CAREX " << c.number;
  EXPECT_LT(out.summary.closed_loop_eigenvalues.real().maxCoeff(), 0.0) << "CAREX " << c.number;
}

INSTANTIATE_TEST_SUITE_P(Carex, CarexIllConditioned, ::testing::Values(7, 12, 17, 19, 20));

TEST(CarexTest, Example20IsStableAndNeedsNoPbhTest) {
  // n = 421, m = 211, A stable (every Re lambda in [-145, -0.016]) but ||A||_F = 6.1e11.
  const CarexCase c = LoadCarexCase(20);
  ASSERT_EQ(c.A.rows(), 421);
  ASSERT_EQ(c.B.cols(), 211);
  const Outcome out = Solve(c);
  ASSERT_TRUE(out.solved) << out.summary.message;
  EXPECT_LE(out.summary.relative_residual, 1e-10);
}

}  // namespace
}  // namespace mfdc
