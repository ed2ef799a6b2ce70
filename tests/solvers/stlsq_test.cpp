#include "solvers/stlsq.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <random>

#include "core/candidate_library.h"
#include "core/error.h"
#include "solvers/ensemble.h"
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
    EXPECT_LT((gamma - s.gamma).cwiseAbs().maxCoeff(), 1e-12) << NameOf(backend);
    EXPECT_TRUE(((gamma.array() != 0) == (s.gamma.array() != 0)).all());
  }
}

TEST(Stlsq, SweepLimitEndsWithoutConvergenceButWithTheLastRefit) {
  // One sweep drops the zero terms and refits: on clean data that refit is the truth, but the
  // active set changed in the last sweep allowed, so the solver cannot call it converged.
  const auto s = MakeSystem(400, 15, 3, 0.0, 2);
  StlsqOptions o;
  o.threshold = 0.1;
  o.max_sweeps = 1;
  Eigen::MatrixXd gamma;
  StlsqSummary summary;
  ASSERT_TRUE(Stlsq(o, s.theta, s.Y, &gamma, &summary)) << summary.message;
  EXPECT_EQ(summary.status, StlsqSummary::Status::kMaxSweeps);
  EXPECT_EQ(summary.termination(), Termination::kNoConvergence);
  EXPECT_TRUE(summary.ok());
  EXPECT_LT((gamma - s.gamma).cwiseAbs().maxCoeff(), 1e-12);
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
    EXPECT_FALSE(ok) << NameOf(backend);
    EXPECT_EQ(summary.status, StlsqSummary::Status::kRankDeficient);
    EXPECT_EQ(summary.termination(), Termination::kFailure);
    EXPECT_NE(summary.message.find("'1'"), std::string::npos) << summary.message;
    EXPECT_NE(summary.message.find("'u'"), std::string::npos) << summary.message;
    EXPECT_EQ(summary.message.find("'x1'"), std::string::npos) << summary.message;
    EXPECT_EQ(summary.rank, 3);
  }
}

// keep_significant_t on a library of independent columns: y = -0.1 t0 + 2 t1 + t2 + 0.4 noise.
// Dropping t0 raises the residual rms by about 3 %, inside the residual rule's 10 %, so the path
// alone drops it; its |t| in the full fit is about 35 (se 0.4 / sqrt(m)), the four zero columns'
// about 1, so the guard keeps exactly the truth. A term far above the bar in |t| but below the
// residual floor (a clean y with a 1e-7 term) is still dropped. On independent rows the block
// jackknife's errors agree with the nominal ones.
TEST(Stlsq, KeepSignificantTKeepsASmallTrueTermAndOnlyIt) {
  const int m = 20000, p = 7;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g(0, 1);
  Eigen::MatrixXd data(m, p + 2);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < p; ++j) data(i, j) = g(rng);
  Eigen::VectorXd truth = Eigen::VectorXd::Zero(p);
  truth << -0.1, 2, 1, 0, 0, 0, 0;
  data.col(p) = data.leftCols(p) * truth;
  for (int i = 0; i < m; ++i) data(i, p) += 0.4 * g(rng);
  data.col(p + 1) = 2 * data.col(1) + 1e-7 * data.col(3);
  for (int i = 0; i < m; ++i) data(i, p + 1) += 1e-12 * g(rng);
  const RowBlockFactors factors = MakeRowBlockFactors(data, 20);
  std::vector<StreamingQr> blocks;
  for (int b = 0; b < factors.blocks(); ++b) blocks.push_back(factors.block(b));
  const std::vector<StreamingQr> without_each = LeaveOneOutFactors(blocks);
  const Eigen::MatrixXd se = JackknifeStandardErrors(without_each, p, Eigen::MatrixXd::Ones(p, 2));
  ASSERT_EQ(se.rows(), p);
  ASSERT_EQ(se.cols(), 2);
  const Eigen::MatrixXd R = factors.Full().R();
  const Eigen::MatrixXd nominal = LeastSquaresStandardErrors(R, p, m, Eigen::MatrixXd::Ones(p, 2));
  for (int j = 0; j < p; ++j) EXPECT_NEAR(se(j, 0) / nominal(j, 0), 1.0, 0.4) << "term " << j;

  StlsqOptions o;
  o.normalize_columns = true;
  o.threshold_path = 24;
  Eigen::MatrixXd gamma;
  StlsqSummary summary;
  ASSERT_TRUE(StlsqReduced(o, R, p, m, &gamma, &summary, {}, se));
  EXPECT_EQ(gamma(0, 0), 0.0) << "the residual rule alone keeps t0: " << gamma.col(0).transpose();
  o.keep_significant_t = 5;
  ASSERT_TRUE(StlsqReduced(o, R, p, m, &gamma, &summary, {}, se));
  for (int j = 0; j < p; ++j) EXPECT_EQ(gamma(j, 0) != 0, truth[j] != 0) << "term " << j << ": " << gamma.col(0).transpose();
  EXPECT_NEAR(gamma(0, 0), -0.1, 5 * 0.4 / std::sqrt(m));
  EXPECT_EQ(gamma(3, 1), 0.0) << gamma.col(1).transpose();
  EXPECT_NEAR(gamma(1, 1), 2, 1e-9);
  // The refit's jackknife errors on the model's support agree with its nominal ones here too.
  const Eigen::MatrixXd refit_se = JackknifeStandardErrors(without_each, p, gamma);
  const Eigen::MatrixXd refit_nominal = LeastSquaresStandardErrors(R, p, m, gamma);
  ASSERT_EQ(refit_se.rows(), p);
  for (int j = 0; j < p; ++j) {
    if (gamma(j, 0) == 0) {
      EXPECT_EQ(refit_se(j, 0), 0.0);
    } else {
      EXPECT_NEAR(refit_se(j, 0) / refit_nominal(j, 0), 1.0, 0.4) << "term " << j;
    }
  }

  StlsqOptions bad;
  bad.keep_significant_t = -1;
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("keep_significant_t = -1"), std::string::npos);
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
  EXPECT_THROW(ParseEnum<LeastSquaresBackend>("lapack", "--backend"), InputError);
}

}  // namespace
}  // namespace mfdc

namespace mfdc {
namespace {

// Standard errors on the factor equal the textbook formula on the full data, and over many noise
// draws the spread of the refit coefficients matches them.
TEST(LeastSquaresStandardErrors, EqualNormalEquationsAndMonteCarloSpread) {
  const int m = 400, p = 8, n = 2;
  const double noise = 0.3;
  const SparseSystem base = MakeSystem(m, p, n, 0.0, 5);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g(0, noise);
  Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(p, n), sum2 = Eigen::MatrixXd::Zero(p, n), se_mean = sum;
  const int draws = 300;
  for (int d = 0; d < draws; ++d) {
    Eigen::MatrixXd Y = base.theta * base.gamma;
    for (int i = 0; i < m; ++i)
      for (int k = 0; k < n; ++k) Y(i, k) += g(rng);
    Eigen::MatrixXd A(m, p + n);
    A << base.theta, Y;
    StreamingQr qr(p + n);
    qr.AddRows(A);
    Eigen::MatrixXd refit;
    const Eigen::MatrixXd se = LeastSquaresStandardErrors(qr.R(), p, m, base.gamma, &refit);
    if (d == 0) {
      // Direct: restrict to each target's support, normal equations on the full data.
      for (int k = 0; k < n; ++k) {
        std::vector<int> S;
        for (int j = 0; j < p; ++j)
          if (base.gamma(j, k) != 0) S.push_back(j);
        Eigen::MatrixXd TS(m, S.size());
        for (size_t c = 0; c < S.size(); ++c) TS.col(static_cast<Eigen::Index>(c)) = base.theta.col(S[c]);
        const Eigen::MatrixXd G = TS.transpose() * TS;
        const Eigen::VectorXd gs = G.ldlt().solve(TS.transpose() * Y.col(k));
        const double s2 = (TS * gs - Y.col(k)).squaredNorm() / (m - static_cast<double>(S.size()));
        const Eigen::MatrixXd cov = s2 * G.inverse();
        for (size_t c = 0; c < S.size(); ++c) {
          const auto cc = static_cast<Eigen::Index>(c);
          EXPECT_NEAR(refit(S[c], k), gs[cc], 1e-12);
          EXPECT_NEAR(se(S[c], k), std::sqrt(cov(cc, cc)), 1e-12 * std::sqrt(cov(cc, cc)));
        }
        for (int j = 0; j < p; ++j) {
          if (base.gamma(j, k) == 0) {
            EXPECT_EQ(se(j, k), 0.0);
          }
        }
      }
    }
    sum += refit;
    sum2 += refit.cwiseProduct(refit);
    se_mean += se / draws;
  }
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < p; ++j) {
      if (base.gamma(j, k) == 0) continue;
      const double mean = sum(j, k) / draws;
      const double spread = std::sqrt(sum2(j, k) / draws - mean * mean);
      EXPECT_NEAR(mean, base.gamma(j, k), 4 * se_mean(j, k) / std::sqrt(draws));
      EXPECT_NEAR(spread / se_mean(j, k), 1.0, 0.15) << "term " << j << " target " << k;
    }
}

}  // namespace
}  // namespace mfdc
