#include "solvers/stlsq.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

#include "core/candidate_library.h"
#include "core/error.h"
#include "solvers/least_squares.h"

namespace mfdc {
namespace {

// A random tall library and a sparse truth Gamma.
struct SparseSystem {
  Eigen::MatrixXd theta, Y, gamma;
};

SparseSystem MakeSystem(int m, int p, int n, double noise, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  SparseSystem s;
  s.theta.resize(m, p);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < p; ++j) s.theta(i, j) = g(rng) * (1 + 0.1 * j);
  s.gamma = Eigen::MatrixXd::Zero(p, n);
  for (int k = 0; k < n; ++k) {
    s.gamma((3 * k) % p, k) = 1.5 + k;
    s.gamma((3 * k + 5) % p, k) = -0.7;
    s.gamma((7 * k + 2) % p, k) = 0.3;
  }
  s.Y = s.theta * s.gamma;
  for (int i = 0; i < m; ++i)
    for (int k = 0; k < n; ++k) s.Y(i, k) += noise * g(rng);
  return s;
}

TEST(StreamingQr, EqualsHouseholderQrUpToRowSigns) {
  const auto s = MakeSystem(1000, 12, 2, 0.1, 1);
  StreamingQr qr(12);
  for (int r = 0; r < 1000; r += 97) qr.AddRows(s.theta.middleRows(r, std::min(97, 1000 - r)));
  Eigen::MatrixXd R = qr.R();
  // R^T R = A^T A, the defining property, checked relative to the Gram matrix.
  const Eigen::MatrixXd gram = s.theta.transpose() * s.theta;
  EXPECT_LT((R.transpose() * R - gram).norm() / gram.norm(), 1e-14);
  EXPECT_EQ(R.triangularView<Eigen::StrictlyLower>().toDenseMatrix().norm(), 0.0);
  // Merging two halves gives the same Gram matrix.
  StreamingQr a(12), b(12);
  a.AddRows(s.theta.topRows(400));
  b.AddRows(s.theta.bottomRows(600));
  a.Merge(b);
  EXPECT_LT((a.R().transpose() * a.R() - gram).norm() / gram.norm(), 1e-14);
  EXPECT_EQ(a.rows(), 1000);
}

TEST(Stlsq, RecoversKnownSparseSystemExactlyWithoutNoise) {
  const auto s = MakeSystem(400, 15, 3, 0.0, 2);
  StlsqOptions o;
  o.threshold = 0.1;
  for (auto backend : {LeastSquaresBackend::kReduced, LeastSquaresBackend::kDense}) {
    o.backend = backend;
    Eigen::MatrixXd gamma;
    StlsqSummary summary;
    ASSERT_TRUE(Stlsq(o, s.theta, s.Y, &gamma, &summary)) << summary.message;
    EXPECT_EQ(summary.status, StlsqSummary::Status::kConverged);
    EXPECT_LT((gamma - s.gamma).cwiseAbs().maxCoeff(), 1e-12) << ToString(backend);
    EXPECT_TRUE(((gamma.array() != 0) == (s.gamma.array() != 0)).all());
  }
}

TEST(Stlsq, NoisyRecoveryKeepsPatternAndDenseEqualsSparseQr) {
  const auto s = MakeSystem(3000, 15, 2, 0.05, 3);
  StlsqOptions o;
  o.threshold = 0.1;
  Eigen::MatrixXd g_reduced, g_dense, g_spqr;
  StlsqSummary summary;
  o.backend = LeastSquaresBackend::kReduced;
  ASSERT_TRUE(Stlsq(o, s.theta, s.Y, &g_reduced, &summary));
  o.backend = LeastSquaresBackend::kDense;
  ASSERT_TRUE(Stlsq(o, s.theta, s.Y, &g_dense, &summary));
  o.backend = LeastSquaresBackend::kSparseQr;
  const Eigen::SparseMatrix<double> sparse = s.theta.sparseView();
  ASSERT_TRUE(Stlsq(o, sparse, s.Y, &g_spqr, &summary));
  EXPECT_TRUE(((g_dense.array() != 0) == (s.gamma.array() != 0)).all());
  EXPECT_LT((g_dense - s.gamma).cwiseAbs().maxCoeff(), 0.01);
  EXPECT_LT((g_dense - g_spqr).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((g_dense - g_reduced).cwiseAbs().maxCoeff(), 1e-12);
  // Residual of the final fit is the noise level.
  EXPECT_NEAR(summary.residual_rms[0], 0.05, 0.005);
}

TEST(Stlsq, RidgeShrinksTowardZeroAsTheFormulaSays) {
  const auto s = MakeSystem(200, 4, 1, 0.0, 4);
  StlsqOptions o;
  o.threshold = 0;
  o.ridge = 10;
  Eigen::MatrixXd gamma;
  StlsqSummary summary;
  ASSERT_TRUE(Stlsq(o, s.theta, s.Y, &gamma, &summary));
  const Eigen::MatrixXd A = s.theta.transpose() * s.theta + 10 * Eigen::MatrixXd::Identity(4, 4);
  const Eigen::VectorXd expected = A.ldlt().solve(s.theta.transpose() * s.Y.col(0));
  EXPECT_LT((gamma.col(0) - expected).norm(), 1e-10);
}

TEST(Stlsq, RankDeficientLibraryIsReportedWithTheCulprits) {
  // A constant input is collinear with the constant term.
  const int m = 500;
  Eigen::MatrixXd X(m, 2), U = Eigen::MatrixXd::Constant(m, 1, 0.5);
  for (int i = 0; i < m; ++i) {
    X(i, 0) = std::sin(0.01 * i);
    X(i, 1) = std::cos(0.013 * i);
  }
  const auto lib = CandidateLibrary::FromSpec("const,poly:1,input", {"x1", "x2"}, {"u"});
  const Eigen::MatrixXd theta = lib.EvaluateDense(X, U);
  for (auto backend : {LeastSquaresBackend::kReduced, LeastSquaresBackend::kDense, LeastSquaresBackend::kSparseQr}) {
    StlsqOptions o;
    o.backend = backend;
    Eigen::MatrixXd gamma;
    StlsqSummary summary;
    const bool ok = backend == LeastSquaresBackend::kSparseQr
                        ? Stlsq(o, Eigen::SparseMatrix<double>(theta.sparseView()), X, &gamma, &summary, lib.Names())
                        : Stlsq(o, theta, X, &gamma, &summary, lib.Names());
    EXPECT_FALSE(ok) << ToString(backend);
    EXPECT_EQ(summary.status, StlsqSummary::Status::kRankDeficient);
    EXPECT_NE(summary.message.find("'1'"), std::string::npos) << summary.message;
    EXPECT_NE(summary.message.find("'u'"), std::string::npos) << summary.message;
    EXPECT_EQ(summary.message.find("'x1'"), std::string::npos) << summary.message;
    EXPECT_EQ(summary.rank, 3);
  }
}

TEST(Stlsq, BadOptionsAreRefusedByName) {
  StlsqOptions o;
  std::string error;
  o.threshold = -1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("threshold = -1"), std::string::npos);
  o = {};
  o.max_sweeps = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("max_sweeps = 0"), std::string::npos);
  EXPECT_THROW(ParseLeastSquaresBackend("lapack"), InputError);
}

}  // namespace
}  // namespace mfdc
