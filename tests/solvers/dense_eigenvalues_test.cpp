#include "solvers/dense_eigenvalues.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <complex>
#include <vector>

#include "core/error.h"

namespace mfdc {
namespace {

std::vector<std::complex<double>> Sorted(const Eigen::VectorXcd& v) {
  std::vector<std::complex<double>> s(v.data(), v.data() + v.size());
  std::sort(s.begin(), s.end(), [](const auto& a, const auto& b) { return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag(); });
  return s;
}

TEST(DenseEigenvalues, KnownSpectrumOfRotationBlocksUnderASimilarity) {
  // blkdiag([a b; -b a]) has eigenvalues a +- b i; a random similarity hides the blocks.
  const int blocks = 20;
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(2 * blocks, 2 * blocks);
  std::vector<std::complex<double>> expected;
  for (int q = 0; q < blocks; ++q) {
    const double a = -0.1 * (q + 1), b = 0.5 + 0.25 * q;
    D.block<2, 2>(2 * q, 2 * q) << a, b, -b, a;
    expected.push_back({a, -b});
    expected.push_back({a, b});
  }
  Eigen::MatrixXd S = Eigen::MatrixXd::Random(2 * blocks, 2 * blocks) + 4.0 * Eigen::MatrixXd::Identity(2 * blocks, 2 * blocks);
  const Eigen::MatrixXd A = S * D * S.inverse();
  const auto got = Sorted(DenseEigenvalues(A));
  std::sort(expected.begin(), expected.end(), [](const auto& a, const auto& b) { return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag(); });
  ASSERT_EQ(got.size(), expected.size());
  for (size_t i = 0; i < got.size(); ++i) EXPECT_LT(std::abs(got[i] - expected[i]), 1e-9) << i;
}

TEST(DenseEigenvalues, AgreesWithEigensEigenSolverOnARandomMatrix) {
  const Eigen::MatrixXd A = Eigen::MatrixXd::Random(120, 120);
  const auto lapack = Sorted(DenseEigenvalues(A));
  const auto eigen = Sorted(Eigen::EigenSolver<Eigen::MatrixXd>(A, false).eigenvalues());
  ASSERT_EQ(lapack.size(), eigen.size());
  for (size_t i = 0; i < lapack.size(); ++i) EXPECT_LT(std::abs(lapack[i] - eigen[i]), 1e-9) << i;
  // The trace is the sum of the eigenvalues.
  std::complex<double> sum = 0;
  for (const auto& l : lapack) sum += l;
  EXPECT_NEAR(sum.real(), A.trace(), 1e-10);
  EXPECT_NEAR(sum.imag(), 0.0, 1e-10);
}

TEST(DenseEigenvalues, RefusesANonSquareMatrix) {
  EXPECT_THROW(DenseEigenvalues(Eigen::MatrixXd::Zero(3, 4)), InputError);
  EXPECT_EQ(DenseEigenvalues(Eigen::MatrixXd(0, 0)).size(), 0);
}

}  // namespace
}  // namespace mfdc
