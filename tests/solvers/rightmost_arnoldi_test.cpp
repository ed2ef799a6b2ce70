// The explicitly restarted Arnoldi (solvers/rightmost_arnoldi.h) on non-normal operators whose
// eigenvalues are known exactly: block upper-triangular matrices with 2 x 2 blocks
// [s w; -w s] (eigenvalues s +- i w) or 1 x 1 blocks on the diagonal, and coupling above it.
#include "solvers/rightmost_arnoldi.h"

#include <gtest/gtest.h>

#include <Eigen/SparseCore>
#include <random>

#include "core/parallel_for.h"

namespace mfdc {
namespace {

struct KnownSpectrum {
  Eigen::SparseMatrix<double, Eigen::RowMajor> A;
  std::complex<double> rightmost;  // the one with the largest real part (positive imaginary part)
};

// blocks 2 x 2 blocks with real parts in [-3, -0.5] and one at `top` (imaginary part 2), plus
// `reals` 1 x 1 blocks in [-3, -0.5]; every block coupled to the next two by `coupling` U(-1, 1).
KnownSpectrum BlockTriangular(Eigen::Index blocks, Eigen::Index reals, double top, double coupling, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> re(-3.0, -0.5), im(0.5, 3.0), u(-1.0, 1.0);
  const Eigen::Index n = 2 * blocks + reals;
  std::vector<Eigen::Triplet<double>> t;
  const Eigen::Index special = blocks / 2;
  for (Eigen::Index b = 0; b < blocks; ++b) {
    const double s = b == special ? top : re(rng), w = b == special ? 2.0 : im(rng);
    t.emplace_back(2 * b, 2 * b, s);
    t.emplace_back(2 * b, 2 * b + 1, w);
    t.emplace_back(2 * b + 1, 2 * b, -w);
    t.emplace_back(2 * b + 1, 2 * b + 1, s);
  }
  for (Eigen::Index r = 0; r < reals; ++r) t.emplace_back(2 * blocks + r, 2 * blocks + r, re(rng));
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = i + 2; j < std::min(n, i + 4); ++j) t.emplace_back(i, j, coupling * u(rng));
  KnownSpectrum k;
  k.A.resize(n, n);
  k.A.setFromTriplets(t.begin(), t.end());
  k.rightmost = {top, 2.0};
  return k;
}

RightmostArnoldiSummary RightmostOf(const KnownSpectrum& k, const RightmostArnoldiOptions& o) {
  RightmostArnoldiSummary s;
  ComputeRightmostEigenvalues(o, k.A.rows(), [&](const double* x, double* y) {
    Eigen::Map<Eigen::VectorXd>(y, k.A.rows()) = k.A * Eigen::Map<const Eigen::VectorXd>(x, k.A.cols());
  }, &s);
  return s;
}

TEST(RightmostArnoldi, FindsTheKnownRightmostPairOfANonNormalOperator) {
  // Off-diagonal coupling of half the diagonal's size: far from normal.
  const KnownSpectrum k = BlockTriangular(20000, 5000, -0.2, 0.5, 1);
  const RightmostArnoldiSummary s = RightmostOf(k, RightmostArnoldiOptions{});
  ASSERT_TRUE(s.converged()) << s.message;
  ASSERT_GE(s.ritz_values.size(), 1);
  EXPECT_NEAR(s.ritz_values[0].real(), k.rightmost.real(), 1e-7) << s.message;
  EXPECT_NEAR(std::abs(s.ritz_values[0].imag()), k.rightmost.imag(), 1e-7) << s.message;
  EXPECT_LE(s.residuals[0], 1e-8 * std::abs(k.rightmost));
  // Reported pairs are by decreasing real part, each with its residual on the operator.
  for (Eigen::Index i = 1; i < s.ritz_values.size(); ++i) {
    EXPECT_GE(s.ritz_values[i - 1].real(), s.ritz_values[i].real());
    EXPECT_GE(s.residuals[i], 0.0);
  }
}

TEST(RightmostArnoldi, FindsAnUnstableRealEigenvalue) {
  KnownSpectrum k = BlockTriangular(3000, 2000, -0.4, 1.0, 2);
  k.A.coeffRef(6000 + 7, 6000 + 7) = 0.3;  // a real eigenvalue right of the axis
  const RightmostArnoldiSummary s = RightmostOf(k, RightmostArnoldiOptions{});
  ASSERT_TRUE(s.converged()) << s.message;
  EXPECT_NEAR(s.ritz_values[0].real(), 0.3, 1e-8);
  EXPECT_EQ(s.ritz_values[0].imag(), 0.0);
}

TEST(RightmostArnoldi, SaysWhenItDidNotConverge) {
  const KnownSpectrum k = BlockTriangular(20000, 0, -0.49, 2.0, 3);
  RightmostArnoldiOptions o;
  o.krylov_dimension = 5;
  o.max_restarts = 2;
  const RightmostArnoldiSummary s = RightmostOf(k, o);
  EXPECT_FALSE(s.converged());
  EXPECT_EQ(s.restarts, 2);
  EXPECT_GT(s.residuals[0], o.tolerance);
  EXPECT_NE(s.message.find("not converged"), std::string::npos) << s.message;
}

TEST(RightmostArnoldi, SameResultOnAnyNumberOfThreads) {
  const KnownSpectrum k = BlockTriangular(40000, 0, -0.2, 1.0, 4);
  SetThreadCount(1);
  const RightmostArnoldiSummary one = RightmostOf(k, RightmostArnoldiOptions{});
  SetThreadCount(2);
  const RightmostArnoldiSummary two = RightmostOf(k, RightmostArnoldiOptions{});
  SetThreadCount(0);
  EXPECT_EQ(one.operator_products, two.operator_products);
  EXPECT_EQ(one.ritz_values[0], two.ritz_values[0]);
}

TEST(RightmostArnoldi, OptionChecksNameTheField) {
  std::string error;
  RightmostArnoldiOptions o;
  o.tolerance = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("RightmostArnoldiOptions::tolerance = 0"), std::string::npos) << error;
  o = {};
  o.krylov_dimension = 1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("krylov_dimension = 1"), std::string::npos) << error;
  const KnownSpectrum k = BlockTriangular(10, 0, -0.2, 1.0, 5);
  EXPECT_THROW(RightmostOf(k, o), std::exception);
}

}  // namespace
}  // namespace mfdc
