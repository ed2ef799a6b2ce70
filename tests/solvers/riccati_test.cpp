#include "solvers/riccati.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <complex>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "core/error.h"

namespace mfdc {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXcd;

MatrixXd Residual(const MatrixXd& A, const MatrixXd& G, const MatrixXd& Q, const MatrixXd& P) {
  return A.transpose() * P + P * A - P * G * P + Q;
}

MatrixXd JsonMatrix(const nlohmann::json& rows) {
  MatrixXd M(rows.size(), rows.at(0).size());
  for (Eigen::Index i = 0; i < M.rows(); ++i) {
    for (Eigen::Index j = 0; j < M.cols(); ++j) M(i, j) = rows.at(i).at(j).get<double>();
  }
  return M;
}

std::vector<std::complex<double>> SortedEigenvalues(const VectorXcd& values) {
  std::vector<std::complex<double>> out(values.data(), values.data() + values.size());
  std::sort(out.begin(), out.end(),
            [](auto a, auto b) { return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag(); });
  return out;
}

double MaxRealPart(const VectorXcd& values) { return values.real().maxCoeff(); }

// Expects `call` to throw InputError whose message contains every one of `parts`.
template <typename Call>
void ExpectInputError(Call call, const std::vector<std::string>& parts) {
  try {
    call();
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    const std::string message = e.what();
    for (const auto& part : parts) EXPECT_NE(message.find(part), std::string::npos) << message << " lacks " << part;
  }
}

TEST(RiccatiTest, ScalarMatchesClosedForm) {
  // a p * 2 - p^2 b^2 / r + q = 0, stabilizing root p = (a + sqrt(a^2 + b^2 q / r)) r / b^2.
  struct Case {
    double a, b, q, r;
  };
  for (const Case& c : {Case{1.0, 1.0, 1.0, 1.0}, Case{-3.0, 0.5, 2.0, 0.1}, Case{2.5, -2.0, 0.3, 4.0},
                        Case{-0.2, 1.0, 0.0, 1.0}, Case{0.0, 3.0, 5.0, 0.5}}) {
    MatrixXd P;
    RiccatiSummary summary;
    ASSERT_TRUE(SolveContinuousRiccati(RiccatiOptions{}, MatrixXd::Constant(1, 1, c.a), MatrixXd::Constant(1, 1, c.b),
                                       MatrixXd::Constant(1, 1, c.q), MatrixXd::Constant(1, 1, c.r), &P, &summary))
        << summary.message;
    const double expected = (c.a + std::sqrt(c.a * c.a + c.b * c.b * c.q / c.r)) * c.r / (c.b * c.b);
    EXPECT_NEAR(P(0, 0), expected, 1e-13 * std::max(1.0, std::abs(expected))) << "a = " << c.a;
    const double closed_loop = c.a - c.b * c.b / c.r * expected;
    EXPECT_NEAR(summary.closed_loop_eigenvalues(0).real(), closed_loop, 1e-12 * std::max(1.0, std::abs(closed_loop)));
    EXPECT_LT(summary.closed_loop_eigenvalues(0).real(), 0.0);
  }
}

TEST(RiccatiTest, DoubleIntegratorMatchesClosedForm) {
  MatrixXd A(2, 2), B(2, 1);
  A << 0, 1, 0, 0;
  B << 0, 1;
  MatrixXd P;
  RiccatiSummary summary;
  ASSERT_TRUE(
      SolveContinuousRiccati(RiccatiOptions{}, A, B, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1), &P, &summary))
      << summary.message;
  MatrixXd expected(2, 2);
  expected << std::sqrt(3.0), 1.0, 1.0, std::sqrt(3.0);
  EXPECT_LT((P - expected).norm(), 1e-13 * expected.norm());
  const MatrixXd residual = Residual(A, B * B.transpose(), MatrixXd::Identity(2, 2), P);
  EXPECT_LT(residual.norm(), 1e-10 * P.norm());
  EXPECT_NEAR(summary.residual_norm, residual.norm(), 1e-14);
  EXPECT_NEAR(summary.relative_residual, residual.norm() / P.norm(), 1e-14);
  EXPECT_LT(summary.relative_residual, 1e-14);
  EXPECT_TRUE(summary.detectable);
  // K = [1, sqrt 3]: closed loop s^2 + sqrt(3) s + 1, roots (-sqrt 3 +- i) / 2.
  const MatrixXd K = LqrGain(B, MatrixXd::Identity(1, 1), P);
  EXPECT_NEAR(K(0, 0), 1.0, 1e-13);
  EXPECT_NEAR(K(0, 1), std::sqrt(3.0), 1e-13);
  const auto eig = SortedEigenvalues(summary.closed_loop_eigenvalues);
  EXPECT_NEAR(eig[0].real(), -std::sqrt(3.0) / 2, 1e-12);
  EXPECT_NEAR(eig[0].imag(), -0.5, 1e-12);
  EXPECT_NEAR(eig[1].imag(), 0.5, 1e-12);
}

TEST(RiccatiTest, MatchesScipyReference) {
  std::ifstream in(std::string(MFDC_TEST_DATA_DIR) + "/riccati_reference.json");
  ASSERT_TRUE(in) << "missing tests/data/riccati_reference.json";
  const nlohmann::json reference = nlohmann::json::parse(in);
  const auto& cases = reference.at("cases");
  ASSERT_EQ(cases.size(), 10u);
  for (const auto& c : cases) {
    const std::string label = c.at("name").get<std::string>() + " " + c.at("weights").get<std::string>();
    const MatrixXd A = JsonMatrix(c.at("A")), B = JsonMatrix(c.at("B")), Q = JsonMatrix(c.at("Q")),
                   R = JsonMatrix(c.at("R")), P_ref = JsonMatrix(c.at("P")), K_ref = JsonMatrix(c.at("K"));
    MatrixXd P;
    RiccatiSummary summary;
    ASSERT_TRUE(SolveContinuousRiccati(RiccatiOptions{}, A, B, Q, R, &P, &summary)) << label << ": " << summary.message;
    EXPECT_LT((P - P_ref).norm(), 1e-10 * P_ref.norm()) << label;
    const MatrixXd K = LqrGain(B, R, P);
    EXPECT_LT((K - K_ref).norm(), 1e-10 * K_ref.norm()) << label;
    // Our residual should be no worse than scipy's (within rounding).
    EXPECT_LT(summary.residual_norm, std::max(10 * c.at("residual_norm").get<double>(), 1e-13 * P.norm())) << label;

    const auto& eig_ref_json = c.at("closed_loop_eigenvalues");
    VectorXcd eig_ref(eig_ref_json.size());
    for (std::size_t i = 0; i < eig_ref_json.size(); ++i) {
      eig_ref(i) = {eig_ref_json[i].at(0).get<double>(), eig_ref_json[i].at(1).get<double>()};
    }
    const auto ours = SortedEigenvalues(summary.closed_loop_eigenvalues);
    const auto theirs = SortedEigenvalues(eig_ref);
    ASSERT_EQ(ours.size(), theirs.size()) << label;
    for (std::size_t i = 0; i < ours.size(); ++i) {
      EXPECT_LT(std::abs(ours[i] - theirs[i]), 1e-9 * std::max(1.0, std::abs(theirs[i]))) << label << " eig " << i;
    }
  }
}

TEST(RiccatiTest, ReportsUnstabilizablePair) {
  // x1 grows like e^t and B does not reach it.
  MatrixXd A(2, 2), B(2, 1);
  A << 1, 0, 0, -1;
  B << 0, 1;
  MatrixXd P;
  RiccatiSummary summary;
  EXPECT_FALSE(
      SolveContinuousRiccati(RiccatiOptions{}, A, B, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1), &P, &summary));
  EXPECT_EQ(summary.status, RiccatiStatus::kNotStabilizable);
  EXPECT_NE(summary.message.find("not stabilizable"), std::string::npos) << summary.message;
  EXPECT_NE(summary.message.find("1+0i"), std::string::npos) << summary.message;

  // Without the PBH test the Schur method itself must refuse (the stable subspace has no graph form).
  RiccatiOptions no_pbh;
  no_pbh.check_stabilizability = false;
  EXPECT_FALSE(SolveContinuousRiccati(no_pbh, A, B, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1), &P, &summary));
  EXPECT_NE(summary.status, RiccatiStatus::kSolved);

  // An uncontrollable but stable mode is fine.
  MatrixXd A_stable(2, 2);
  A_stable << -1, 0, 0, 1;
  ASSERT_TRUE(SolveContinuousRiccati(RiccatiOptions{}, A_stable, B, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1),
                                     &P, &summary))
      << summary.message;
  EXPECT_NEAR(P(0, 0), 0.5, 1e-13);                   // -2 p + 1 = 0 for the uncontrolled stable mode
  EXPECT_NEAR(P(1, 1), 1.0 + std::sqrt(2.0), 1e-13);  // scalar closed form with a = b = q = r = 1
  EXPECT_NEAR(P(0, 1), 0.0, 1e-13);
}

TEST(RiccatiTest, ReportsImaginaryAxisHamiltonian) {
  // Undamped oscillator with Q = 0: its modes +-i are unobservable, so H keeps them on the axis.
  MatrixXd A(2, 2), B(2, 1);
  A << 0, 1, -1, 0;
  B << 1, 0;
  MatrixXd P;
  RiccatiSummary summary;
  EXPECT_FALSE(
      SolveContinuousRiccati(RiccatiOptions{}, A, B, MatrixXd::Zero(2, 2), MatrixXd::Identity(1, 1), &P, &summary));
  EXPECT_EQ(summary.status, RiccatiStatus::kImaginaryAxisEigenvalues) << summary.message;
  EXPECT_FALSE(summary.detectable);

  // Scalar a = 0, q = 0: H = [0 -1; 0 0] has a double zero eigenvalue.
  EXPECT_FALSE(SolveContinuousRiccati(RiccatiOptions{}, MatrixXd::Zero(1, 1), MatrixXd::Ones(1, 1),
                                      MatrixXd::Zero(1, 1), MatrixXd::Ones(1, 1), &P, &summary));
  EXPECT_EQ(summary.status, RiccatiStatus::kImaginaryAxisEigenvalues) << summary.message;
}

TEST(RiccatiTest, DetectabilityIsReportedNotRequired) {
  // x2 is unstable and unseen by Q: not detectable, yet a stabilizing P exists (P >= 0, singular part 2a).
  MatrixXd A(2, 2);
  A << -1, 0, 0, 2;
  const MatrixXd B = MatrixXd::Identity(2, 2);
  MatrixXd Q = MatrixXd::Zero(2, 2);
  Q(0, 0) = 1;
  MatrixXd P;
  RiccatiSummary summary;
  ASSERT_TRUE(SolveContinuousRiccati(RiccatiOptions{}, A, B, Q, MatrixXd::Identity(2, 2), &P, &summary))
      << summary.message;
  EXPECT_FALSE(summary.detectable);
  EXPECT_NEAR(P(1, 1), 4.0, 1e-13);                    // 2 a with a = 2, q = 0
  EXPECT_NEAR(P(0, 0), -1.0 + std::sqrt(2.0), 1e-13);  // scalar closed form, a = -1
  EXPECT_LT(MaxRealPart(summary.closed_loop_eigenvalues), 0.0);
}

TEST(RiccatiTest, GFormAgreesWithBForm) {
  MatrixXd A(3, 3), B(3, 2), Q(3, 3), R(2, 2);
  A << 0.3, 1.0, -0.2, -1.0, 0.1, 0.5, 0.0, 0.4, -0.7;
  B << 1, 0, 0.5, 1, 0, 2;
  Q << 2, 0.3, 0, 0.3, 1, 0.1, 0, 0.1, 0.5;
  R << 1.5, 0.2, 0.2, 0.7;
  MatrixXd P_b, P_g;
  RiccatiSummary summary_b, summary_g;
  ASSERT_TRUE(SolveContinuousRiccati(RiccatiOptions{}, A, B, Q, R, &P_b, &summary_b)) << summary_b.message;
  const MatrixXd G = B * R.inverse() * B.transpose();
  ASSERT_TRUE(SolveContinuousRiccati(RiccatiOptions{}, A, G, Q, &P_g, &summary_g)) << summary_g.message;
  EXPECT_LT((P_b - P_g).norm(), 1e-12 * P_b.norm());
  EXPECT_LT(Residual(A, G, Q, P_b).norm(), 1e-13 * P_b.norm());
}

TEST(RiccatiTest, IndefiniteGOfHInfinityType) {
  // Paper oscillator 1 with a disturbance entering x2: G = B B^T - gamma^-2 E E^T.
  MatrixXd A(2, 2), B(2, 1), E(2, 1);
  A << -0.1, 2, -2, -0.1;
  B << 1, 0;
  E << 0, 1;
  const MatrixXd Q = MatrixXd::Identity(2, 2);
  MatrixXd P_lqr;
  RiccatiSummary summary;
  ASSERT_TRUE(SolveContinuousRiccati(RiccatiOptions{}, A, B, Q, MatrixXd::Identity(1, 1), &P_lqr, &summary));
  double previous_trace = P_lqr.trace();
  for (double gamma : {100.0, 5.0, 2.0, 1.5}) {
    const MatrixXd G = B * B.transpose() - E * E.transpose() / (gamma * gamma);
    ASSERT_LT(Eigen::SelfAdjointEigenSolver<MatrixXd>(G).eigenvalues()(0), 0.0);  // really indefinite
    MatrixXd P;
    ASSERT_TRUE(SolveContinuousRiccati(RiccatiOptions{}, A, G, Q, &P, &summary))
        << "gamma " << gamma << ": " << summary.message;
    EXPECT_LT(Residual(A, G, Q, P).norm(), 1e-13 * P.norm()) << "gamma " << gamma;
    EXPECT_LT(summary.relative_residual, 1e-13);
    EXPECT_LT(MaxRealPart(summary.closed_loop_eigenvalues), 0.0);
    EXPECT_LT((P - P.transpose()).norm(), 1e-15 * P.norm());
    // The worst-case disturbance only adds cost: P_gamma >= P_lqr, growing as gamma shrinks.
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<MatrixXd>(P - P_lqr).eigenvalues()(0), -1e-12) << "gamma " << gamma;
    EXPECT_GT(P.trace(), previous_trace - 1e-12);
    previous_trace = P.trace();
    if (gamma == 100.0) {
      EXPECT_LT((P - P_lqr).norm(), 1e-3 * P_lqr.norm());
    }
  }
}

TEST(RiccatiTest, RandomStabilizableSystems) {
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 5; ++trial) {
    const int n = 4 + 3 * trial, k = 1 + trial % 3;
    MatrixXd A(n, n), B(n, k), C(n, n);
    for (double* p = A.data(); p != A.data() + A.size(); ++p) *p = normal(rng);
    for (double* p = B.data(); p != B.data() + B.size(); ++p) *p = normal(rng);
    for (double* p = C.data(); p != C.data() + C.size(); ++p) *p = normal(rng);
    const MatrixXd Q = C.transpose() * C + 0.1 * MatrixXd::Identity(n, n);
    const MatrixXd R = MatrixXd::Identity(k, k) * (0.5 + trial);
    MatrixXd P;
    RiccatiSummary summary;
    ASSERT_TRUE(SolveContinuousRiccati(RiccatiOptions{}, A, B, Q, R, &P, &summary)) << summary.message;
    const MatrixXd G = B * R.inverse() * B.transpose();
    // Symmetric, stabilizing and satisfying the equation: these three identify the unique solution.
    // Single-input random systems are nearly uncontrollable (|P| up to 1e7 here), so the residual
    // is measured against the size of the terms it cancels, i.e. as a backward error.
    const double term_scale = Q.norm() + 2 * A.norm() * P.norm() + G.norm() * P.squaredNorm();
    EXPECT_LT(Residual(A, G, Q, P).norm(), 1e-15 * term_scale) << "n = " << n;
    EXPECT_LT(summary.relative_residual, 1e-9) << "n = " << n;
    EXPECT_LT(MaxRealPart(Eigen::EigenSolver<MatrixXd>(A - G * P).eigenvalues()), 0.0);
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<MatrixXd>(P).eigenvalues()(0), 0.0);  // Q > 0
  }
}

TEST(RiccatiTest, LyapunovAgreesWithKroneckerSolve) {
  std::mt19937 rng(3);
  std::normal_distribution<double> normal;
  const int n = 6;
  MatrixXd F(n, n), C(n, n);
  for (double* p = F.data(); p != F.data() + F.size(); ++p) *p = normal(rng);
  for (double* p = C.data(); p != C.data() + C.size(); ++p) *p = normal(rng);
  F -= (Eigen::EigenSolver<MatrixXd>(F).eigenvalues().real().maxCoeff() + 0.5) * MatrixXd::Identity(n, n);
  const MatrixXd X = SolveContinuousLyapunov(F, C);
  // vec(F^T X + X F) = (I kron F^T + F^T kron I) vec(X).
  MatrixXd kron = MatrixXd::Zero(n * n, n * n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      kron.block(j * n, j * n, n, n).row(i) += F.transpose().row(i);  // I kron F^T
      kron.block(i * n, j * n, n, n).diagonal().array() += F(j, i);   // F^T kron I
    }
  }
  const Eigen::VectorXd x = kron.partialPivLu().solve(Eigen::Map<const Eigen::VectorXd>(C.data(), n * n));
  EXPECT_LT((Eigen::Map<const Eigen::VectorXd>(X.data(), n * n) - x).norm(), 1e-10 * x.norm());
  EXPECT_LT((F.transpose() * X + X * F - C).norm(), 1e-12 * C.norm());
  // lambda = 1 and -1 make the operator singular.
  MatrixXd singular = MatrixXd::Zero(2, 2);
  singular(0, 0) = 1;
  singular(1, 1) = -1;
  EXPECT_THROW(SolveContinuousLyapunov(singular, MatrixXd::Identity(2, 2)), NumericalError);
}

TEST(RiccatiTest, RefusesBadInput) {
  const MatrixXd A = MatrixXd::Identity(2, 2), B = MatrixXd::Ones(2, 1), Q = MatrixXd::Identity(2, 2),
                 R = MatrixXd::Identity(1, 1);
  MatrixXd P;
  RiccatiSummary summary;
  const RiccatiOptions options;
  ExpectInputError([&] { SolveContinuousRiccati(options, MatrixXd::Ones(2, 3), B, Q, R, &P, &summary); }, {"A", "2x3"});
  ExpectInputError([&] { SolveContinuousRiccati(options, A, MatrixXd::Ones(3, 1), Q, R, &P, &summary); }, {"B", "3x1"});
  ExpectInputError([&] { SolveContinuousRiccati(options, A, B, MatrixXd::Identity(3, 3), R, &P, &summary); },
                   {"Q", "3x3"});
  ExpectInputError([&] { SolveContinuousRiccati(options, A, B, Q, MatrixXd::Identity(2, 2), &P, &summary); },
                   {"R", "1x1", "2x2"});
  MatrixXd asymmetric = Q;
  asymmetric(0, 1) = 0.5;
  ExpectInputError([&] { SolveContinuousRiccati(options, A, B, asymmetric, R, &P, &summary); },
                   {"Q", "not symmetric", "0.5"});
  ExpectInputError([&] { SolveContinuousRiccati(options, A, B, Q, -R, &P, &summary); },
                   {"R", "positive definite", "-1"});
  ExpectInputError([&] { SolveContinuousRiccati(options, A, B, Q, MatrixXd::Zero(1, 1), &P, &summary); },
                   {"R", "positive definite", "0"});
  MatrixXd nan_a = A;
  nan_a(1, 0) = std::nan("");
  ExpectInputError([&] { SolveContinuousRiccati(options, nan_a, B, Q, R, &P, &summary); }, {"A", "non-finite"});
  ExpectInputError([&] { SolveContinuousRiccati(options, A, asymmetric, Q, &P, &summary); }, {"G", "not symmetric"});
  ExpectInputError([&] { LqrGain(B, R, MatrixXd::Identity(3, 3)); }, {"P", "3x3"});
  ExpectInputError([&] { LqrGain(B, -R, Q); }, {"R", "positive definite"});

  RiccatiOptions bad = options;
  bad.imaginary_axis_tolerance = -1;
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("imaginary_axis_tolerance"), std::string::npos);
  ExpectInputError([&] { SolveContinuousRiccati(bad, A, B, Q, R, &P, &summary); }, {"imaginary_axis_tolerance", "-1"});
  bad = options;
  bad.max_refinement_steps = -2;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("max_refinement_steps"), std::string::npos);
  EXPECT_TRUE(options.IsValid(&error));
}

}  // namespace
}  // namespace mfdc
