// The least-squares building blocks (solvers/least_squares.h) against dense Householder QR and
// the normal equations written out.
#include "solvers/least_squares.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/SparseCore>
#include <random>

namespace mfdc {
namespace {

Eigen::MatrixXd RandomTall(Eigen::Index m, Eigen::Index c, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd A(m, c);
  for (Eigen::Index j = 0; j < c; ++j)
    for (Eigen::Index i = 0; i < m; ++i) A(i, j) = normal(rng) * (1.0 + static_cast<double>(j));  // unequal scales
  return A;
}

double RelativeDifference(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return (a - b).norm() / b.norm(); }

TEST(StreamingQr, BlocksOfAnySizeGiveTheFactorOfTheWholeMatrix) {
  const Eigen::MatrixXd A = RandomTall(1000, 6, 1);
  StreamingQr qr(6);
  Eigen::Index at = 0;
  for (const Eigen::Index rows : {1, 2, 7, 100, 3, 887}) {
    qr.AddRows(A.middleRows(at, rows));
    at += rows;
  }
  ASSERT_EQ(at, A.rows());
  EXPECT_EQ(qr.rows(), 1000);
  const Eigen::MatrixXd& R = qr.R();
  EXPECT_EQ(R.triangularView<Eigen::StrictlyLower>().toDenseMatrix().norm(), 0.0);
  EXPECT_LT(RelativeDifference(R.transpose() * R, A.transpose() * A), 1e-13);
  // Up to the signs of its rows, the factor is Householder QR's.
  const Eigen::MatrixXd dense = Eigen::HouseholderQR<Eigen::MatrixXd>(A).matrixQR().topRows(6).triangularView<Eigen::Upper>();
  EXPECT_LT(RelativeDifference(R.cwiseAbs(), dense.cwiseAbs()), 1e-12);
}

TEST(StreamingQr, MergedFactorsOfTwoHalvesAreTheFactorOfBoth) {
  const Eigen::MatrixXd A = RandomTall(400, 5, 2);
  StreamingQr top(5), bottom(5), whole(5);
  top.AddRows(A.topRows(150));
  bottom.AddRows(A.bottomRows(250));
  whole.AddRows(A);
  top.Merge(bottom);
  EXPECT_EQ(top.rows(), 400);
  EXPECT_LT(RelativeDifference(top.R().transpose() * top.R(), whole.R().transpose() * whole.R()), 1e-13);
}

TEST(StreamingQr, LeastSquaresOnAnySubsetOfColumnsIsExactOnTheFactor) {
  // [Theta | y]: the last column is the target.
  Eigen::MatrixXd A = RandomTall(300, 5, 3);
  A.col(4) = 0.5 * A.col(0) - 2.0 * A.col(2) + 0.01 * A.col(4);
  StreamingQr qr(5);
  qr.AddRows(A);
  const Eigen::MatrixXd& R = qr.R();
  for (const std::vector<int>& subset : {std::vector<int>{0, 2}, std::vector<int>{1, 3}, std::vector<int>{0, 1, 2, 3}}) {
    Eigen::MatrixXd As(A.rows(), static_cast<Eigen::Index>(subset.size())), Rs(5, static_cast<Eigen::Index>(subset.size()));
    for (size_t k = 0; k < subset.size(); ++k) {
      As.col(static_cast<Eigen::Index>(k)) = A.col(subset[k]);
      Rs.col(static_cast<Eigen::Index>(k)) = R.col(subset[k]);
    }
    const Eigen::VectorXd on_data = SolveLeastSquaresDense(As, A.col(4));
    const Eigen::VectorXd on_factor = SolveLeastSquaresDense(Rs, R.col(4));
    EXPECT_LT((on_data - on_factor).norm(), 1e-12 * on_data.norm()) << subset.size();
    EXPECT_NEAR((As * on_data - A.col(4)).norm(), (Rs * on_factor - R.col(4)).norm(), 1e-12 * A.col(4).norm());
  }
}

TEST(LeastSquares, ResidualsAndStandardErrorsMatchTheirFormulas) {
  const Eigen::Index m = 500, p = 3;
  Eigen::MatrixXd A = RandomTall(m, p + 1, 4);
  A.col(p) = A.leftCols(p) * Eigen::Vector3d(1.0, -0.5, 0.25) + 0.1 * A.col(p);
  StreamingQr qr(static_cast<int>(p + 1));
  qr.AddRows(A);
  // Support {0, 2}: the refit and its nominal errors, from the data directly.
  Eigen::MatrixXd gamma = Eigen::MatrixXd::Zero(p, 1);
  gamma(0, 0) = gamma(2, 0) = 1;
  Eigen::MatrixXd refit;
  const Eigen::MatrixXd se = LeastSquaresStandardErrors(qr.R(), static_cast<int>(p), m, gamma, &refit);
  Eigen::MatrixXd S(m, 2);
  S << A.col(0), A.col(2);
  const Eigen::VectorXd g = SolveLeastSquaresDense(S, A.col(p));
  const double sigma2 = (S * g - A.col(p)).squaredNorm() / static_cast<double>(m - 2);
  const Eigen::Vector2d expected = (sigma2 * (S.transpose() * S).inverse()).diagonal().cwiseSqrt();
  EXPECT_NEAR(refit(0, 0), g[0], 1e-12);
  EXPECT_NEAR(refit(2, 0), g[1], 1e-12);
  EXPECT_EQ(refit(1, 0), 0.0);
  EXPECT_NEAR(se(0, 0), expected[0], 1e-12 * expected[0]);
  EXPECT_NEAR(se(2, 0), expected[1], 1e-12 * expected[1]);
  EXPECT_EQ(se(1, 0), 0.0);
  Eigen::MatrixXd g_full = Eigen::MatrixXd::Zero(p, 1);
  g_full(0, 0) = g[0];
  g_full(2, 0) = g[1];
  const double direct = std::sqrt((S * g - A.col(p)).squaredNorm() / static_cast<double>(m));
  EXPECT_NEAR(ResidualRms(qr.R(), static_cast<int>(p), m, g_full)[0], direct, 1e-12 * direct);
}

TEST(LeastSquares, DenseAndSparseSolvesAgreeWithAndWithoutRidge) {
  const Eigen::MatrixXd A = RandomTall(200, 4, 5);
  const Eigen::VectorXd b = RandomTall(200, 1, 6).col(0);
  const Eigen::SparseMatrix<double> sparse = A.sparseView();
  for (const double ridge : {0.0, 0.5}) {
    const Eigen::VectorXd dense = SolveLeastSquaresDense(A, b, ridge);
    // The normal equations of the ridge problem, solved directly.
    const Eigen::MatrixXd N = A.transpose() * A + ridge * Eigen::MatrixXd::Identity(4, 4);
    const Eigen::VectorXd normal = N.ldlt().solve(A.transpose() * b);
    EXPECT_LT((dense - normal).norm(), 1e-10 * normal.norm()) << ridge;
    EXPECT_LT((SolveLeastSquaresSparse(sparse, b, ridge) - dense).norm(), 1e-12 * dense.norm()) << ridge;
  }
}

TEST(CheckRank, FindsTheDependentColumnsWhateverTheirScale) {
  Eigen::MatrixXd A = RandomTall(200, 4, 7);
  StreamingQr independent(4);
  independent.AddRows(A);
  EXPECT_TRUE(CheckRank(independent.R(), 1e-10).full_rank);
  // Column 3 = 1e6 (column 0 + column 1): dependent, at a scale of its own.
  A.col(3) = 1e6 * (A.col(0) + A.col(1));
  StreamingQr dependent(4);
  dependent.AddRows(A);
  const RankCheck check = CheckRank(dependent.R(), 1e-10, {"a", "b", "c", "d"});
  EXPECT_FALSE(check.full_rank);
  EXPECT_EQ(check.rank, 3);
  for (const int column : {0, 1, 3}) {
    EXPECT_NE(std::find(check.dependent.begin(), check.dependent.end(), column), check.dependent.end()) << column;
  }
  EXPECT_EQ(std::find(check.dependent.begin(), check.dependent.end(), 2), check.dependent.end());
  for (const char* named : {"'a'", "'b'", "'d'"}) EXPECT_NE(check.message.find(named), std::string::npos) << check.message;
  EXPECT_EQ(check.message.find("'c'"), std::string::npos) << check.message;
}

}  // namespace
}  // namespace mfdc
