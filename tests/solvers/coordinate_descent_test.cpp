// Coordinate descent (solvers/coordinate_descent.h) against the closed forms of an orthogonal
// design and against its own optimality conditions on a correlated one.
#include "solvers/coordinate_descent.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "core/error.h"

namespace mfdc {
namespace {

TEST(CoordinateDescent, SolvesASmallLassoInClosedForm) {
  // Orthogonal design: the lasso is the soft threshold of c / G_jj.
  Eigen::MatrixXd G = Eigen::Vector3d(2, 1, 4).asDiagonal();
  const Eigen::Vector3d c(1, -0.05, -3), l1(0.1, 0.1, 0.1);
  Eigen::VectorXd g;
  CoordinateDescentOptions o;
  CoordinateDescentSummary summary;
  ASSERT_TRUE(CoordinateDescentElasticNet(o, G, c, l1, 0.0, &g, &summary));
  EXPECT_NEAR(g[0], 0.9 / 2, 1e-15);
  EXPECT_EQ(g[1], 0.0);
  EXPECT_NEAR(g[2], -2.9 / 4, 1e-15);
  EXPECT_EQ(summary.sweeps, 1);
  // Group version on the same design, two identical targets: rows shrink by w / (G_jj ||z||).
  Eigen::MatrixXd C(3, 2);
  C << c, c;
  Eigen::MatrixXd gamma;
  const Eigen::Vector3d w(0.1, 0.1, 0.1);
  ASSERT_TRUE(BlockCoordinateDescentGroupLasso(o, G, C, w, &gamma, &summary));
  EXPECT_NEAR(gamma(0, 0), 0.5 * (1 - 0.1 / (2 * 0.5 * std::sqrt(2.0))), 1e-15);
  EXPECT_EQ(gamma.row(1).norm(), 0.0);
  // With a ridge part l2 each coordinate divides by G_jj + l2 (the elastic net).
  ASSERT_TRUE(CoordinateDescentElasticNet(o, G, c, l1, 0.5, &g, &summary));
  EXPECT_NEAR(g[0], 0.9 / 2.5, 1e-15);
  EXPECT_EQ(g[1], 0.0);
  EXPECT_NEAR(g[2], -2.9 / 4.5, 1e-15);
  EXPECT_THROW(
      {
        o.tolerance = 0;
        CoordinateDescentElasticNet(o, G, c, l1, 0.0, &g, &summary);
      },
      InputError);
}

TEST(CoordinateDescent, CorrelatedDesignMeetsTheKktConditions) {
  std::mt19937 rng(3);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd Theta(200, 6);
  for (double& v : Theta.reshaped()) v = normal(rng);
  Theta.col(1) = 0.9 * Theta.col(0) + 0.1 * Theta.col(1);  // strongly correlated pair
  Eigen::VectorXd y = Theta * (Eigen::VectorXd(6) << 1.0, 0.0, -0.5, 0.0, 0.0, 2.0).finished();
  for (double& v : y) v += 0.05 * normal(rng);
  const Eigen::MatrixXd G = Theta.transpose() * Theta / 200.0;
  const Eigen::VectorXd c = Theta.transpose() * y / 200.0;
  const Eigen::VectorXd l1 = Eigen::VectorXd::Constant(6, 0.05);
  Eigen::VectorXd g;
  CoordinateDescentSummary summary;
  ASSERT_TRUE(CoordinateDescentElasticNet(CoordinateDescentOptions{}, G, c, l1, 0.0, &g, &summary)) << summary.message;
  const Eigen::VectorXd q = G * g - c;
  for (Eigen::Index j = 0; j < 6; ++j) {
    if (g[j] != 0) {
      EXPECT_NEAR(q[j] + l1[j] * (g[j] > 0 ? 1 : -1), 0.0, 1e-11) << j;
    } else {
      EXPECT_LE(std::abs(q[j]), l1[j] + 1e-11) << j;
    }
  }
  // The objective is convex: no small step from the result lowers it.
  auto objective = [&](const Eigen::VectorXd& v) { return 0.5 * v.dot(G * v) - c.dot(v) + l1.dot(v.cwiseAbs()); };
  EXPECT_NEAR(summary.objective, objective(g), 1e-12);
  for (Eigen::Index j = 0; j < 6; ++j) {
    for (const double step : {-1e-4, 1e-4}) {
      Eigen::VectorXd moved = g;
      moved[j] += step;
      EXPECT_GE(objective(moved), objective(g) - 1e-15) << j << " " << step;
    }
  }
}

}  // namespace
}  // namespace mfdc
