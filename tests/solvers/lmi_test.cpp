#include "solvers/lmi.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "core/error.h"

namespace mfdc {
namespace {

using Eigen::MatrixXd;

std::vector<MatrixXd> PaperOscillators() {
  MatrixXd A1(2, 2), A2(2, 2), A3(2, 2);
  A1 << -0.1, 2, -2, -0.1;    // (20)
  A2 << -0.2, 3, -2, -0.41;   // (21)
  A3 << -0.15, 1, -1, -0.21;  // (22)
  return {A1, A2, A3};
}

MatrixXd InputX1() { return (MatrixXd(2, 1) << 1, 0).finished(); }

double LargestEigenvalue(const MatrixXd& symmetric) {
  return Eigen::SelfAdjointEigenSolver<MatrixXd>(symmetric, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
}

// For n = 2 and B = e1, Finsler's lemma reduces (16) to: some q = Q e2 with q2 > 0 has
// a_i . q + eta0 |q| < 0 for every agent, a_i the second row of A_i (beta drops out). So (16) is
// feasible iff eta0 < max over unit q in the upper half-plane of min_i (-a_i . q). Brute force over q.
double FinslerThreshold(const std::vector<MatrixXd>& A) {
  double best = -std::numeric_limits<double>::infinity();
  const int samples = 200000;
  for (int s = 1; s < samples; ++s) {
    const double theta = std::numbers::pi * s / samples;
    double worst = std::numeric_limits<double>::infinity();
    for (const MatrixXd& Ai : A) worst = std::min(worst, -(Ai(1, 0) * std::cos(theta) + Ai(1, 1) * std::sin(theta)));
    best = std::max(best, worst);
  }
  return best;
}

// Checks a feasible result on (16) written out here, independently of Paper16LeftHandSide.
void ExpectCertificate(const Paper16Summary& result, const std::vector<MatrixXd>& A, const MatrixXd& B, double beta,
                       double eta0) {
  ASSERT_TRUE(result.feasible) << result.message;
  const Eigen::Index n = B.rows();
  ASSERT_EQ(result.P.rows(), n);
  EXPECT_LT((result.P - result.P.transpose()).norm(), 1e-12 * result.P.norm());
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<MatrixXd>(result.P).eigenvalues()(0), 0.0);
  EXPECT_GT(result.xi, 0.0);
  EXPECT_LT((result.K - B.transpose() * result.P).norm(), 1e-12 * result.K.norm());
  EXPECT_GT(result.normalized_margin, 0.0);
  ASSERT_EQ(result.agent_margins.size(), A.size());
  double worst = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < A.size(); ++i) {
    const MatrixXd& P = result.P;
    MatrixXd lhs = A[i].transpose() * P + P * A[i] - 2 * beta * P * B * B.transpose() * P + result.xi * P * P +
                   eta0 * eta0 / result.xi * MatrixXd::Identity(n, n);
    lhs = 0.5 * (lhs + lhs.transpose()).eval();
    const double largest = LargestEigenvalue(lhs);
    EXPECT_LT(largest, 0.0) << "agent " << i;
    // Dropping the positive xi terms, (16) is a Lyapunov inequality for A_i - beta B K, so that is Hurwitz.
    const MatrixXd closed_loop = A[i] - beta * B * result.K;
    EXPECT_LT(Eigen::EigenSolver<MatrixXd>(closed_loop).eigenvalues().real().maxCoeff(), 0.0) << "agent " << i;
    EXPECT_NEAR(result.agent_margins[i], largest, 1e-9 * std::max(1.0, std::abs(largest)));
    worst = std::max(worst, largest);
  }
  EXPECT_DOUBLE_EQ(result.margin, *std::max_element(result.agent_margins.begin(), result.agent_margins.end()));
  EXPECT_NEAR(result.margin, worst, 1e-9 * std::max(1.0, std::abs(worst)));
}

TEST(Paper16LmiTest, PaperOscillatorsSwitchAtTheFinslerThreshold) {
  const std::vector<MatrixXd> A = PaperOscillators();
  const MatrixXd B = InputX1();
  const double threshold = FinslerThreshold(A);
  // Oscillator 3 binds: |(a21, a22)| = sqrt(1 + 0.21^2).
  EXPECT_NEAR(threshold, std::hypot(1.0, 0.21), 1e-6);

  for (double eta0 : {0.5, 0.97 * threshold}) {
    const Paper16Summary result = SolvePaper16Lmi(Paper16Options{}, A, B, 1.0, eta0);
    ExpectCertificate(result, A, B, 1.0, eta0);
    EXPECT_EQ(result.status, SdpTermination::kConverged);
  }
  for (double eta0 : {1.03 * threshold, 2.0}) {
    const Paper16Summary result = SolvePaper16Lmi(Paper16Options{}, A, B, 1.0, eta0);
    EXPECT_FALSE(result.feasible) << "eta0 = " << eta0 << ": " << result.message;
    EXPECT_LT(result.normalized_margin, 0.0) << "eta0 = " << eta0;
    EXPECT_NE(result.message.find("cannot be met"), std::string::npos) << result.message;
  }
  // The margin shrinks as eta0 approaches the threshold.
  const double far = SolvePaper16Lmi(Paper16Options{}, A, B, 1.0, 0.5).normalized_margin;
  const double near = SolvePaper16Lmi(Paper16Options{}, A, B, 1.0, 0.97 * threshold).normalized_margin;
  EXPECT_GT(far, near);
}

TEST(Paper16LmiTest, PaperSettingWithLaplacianBetaIsInfeasible) {
  // beta = lambda_2, eta0 = 2 sqrt(N) with N = 3 (docs/paper-map.md), on the path and the complete graph.
  MatrixXd path(3, 3), complete(3, 3);
  path << 1, -1, 0, -1, 2, -1, 0, -1, 1;
  complete << 2, -1, -1, -1, 2, -1, -1, -1, 2;
  const double eta0 = 2 * std::sqrt(3.0);
  const std::vector<MatrixXd> A = PaperOscillators();
  for (const MatrixXd& laplacian : {path, complete}) {
    const double lambda2 = Eigen::SelfAdjointEigenSolver<MatrixXd>(laplacian).eigenvalues()(1);
    const Paper16Summary result = SolvePaper16Lmi(Paper16Options{}, A, InputX1(), lambda2, eta0);
    EXPECT_FALSE(result.feasible) << result.message;
    EXPECT_LT(result.normalized_margin, 0.0);
    // No P > 0 certifies it: either none was recovered or the check is violated.
    EXPECT_GT(result.margin, 0.0);
  }
  EXPECT_GT(eta0, FinslerThreshold(A));
}

TEST(Paper16LmiTest, BetaOnlyScalesTheGain) {
  const std::vector<MatrixXd> A = PaperOscillators();
  const MatrixXd B = InputX1();
  const Paper16Summary one = SolvePaper16Lmi(Paper16Options{}, A, B, 1.0, 0.5);
  const Paper16Summary three = SolvePaper16Lmi(Paper16Options{}, A, B, 3.0, 0.5);
  ExpectCertificate(one, A, B, 1.0, 0.5);
  ExpectCertificate(three, A, B, 3.0, 0.5);
  EXPECT_NEAR(one.normalized_margin, three.normalized_margin, 1e-12);
  EXPECT_LT((three.K * 3.0 - one.K).norm(), 1e-9 * one.K.norm());
  EXPECT_NEAR(three.margin * 3.0, one.margin, 1e-9 * std::abs(one.margin));
}

TEST(Paper16LmiTest, UnstableAgentDependsOnEta0NotBeta) {
  // Unstable but controllable through x1; its second row (-1, 0.5) allows eta0 < 1 only.
  MatrixXd A(2, 2);
  A << 1, 1, -1, 0.5;
  ASSERT_GT(Eigen::EigenSolver<MatrixXd>(A).eigenvalues().real().maxCoeff(), 0.0);
  const std::vector<MatrixXd> agents{A};
  const Paper16Summary hopeless = SolvePaper16Lmi(Paper16Options{}, agents, InputX1(), 1e-3, 5.0);
  EXPECT_FALSE(hopeless.feasible) << hopeless.message;
  EXPECT_LT(hopeless.normalized_margin, 0.0);
  const Paper16Summary tiny_beta = SolvePaper16Lmi(Paper16Options{}, agents, InputX1(), 1e-3, 0.5);
  ExpectCertificate(tiny_beta, agents, InputX1(), 1e-3, 0.5);
}

TEST(Paper16LmiTest, ThreeStatesTwoInputs) {
  MatrixXd A1(3, 3), A2(3, 3), B(3, 2);
  A1 << -0.3, 1.0, 0.2, -1.0, -0.2, 0.5, 0.1, -0.4, -0.1;
  A2 << 0.2, 2.0, 0.0, -2.0, -0.1, 1.0, 0.0, -1.0, -0.3;
  B << 1, 0, 0, 0, 0, 1;
  const std::vector<MatrixXd> A{A1, A2};
  const Paper16Summary result = SolvePaper16Lmi(Paper16Options{}, A, B, 0.7, 0.3);
  ExpectCertificate(result, A, B, 0.7, 0.3);
  EXPECT_EQ(result.K.rows(), 2);
  EXPECT_EQ(result.K.cols(), 3);
  const Paper16Summary hopeless = SolvePaper16Lmi(Paper16Options{}, A, B, 0.7, 20.0);
  EXPECT_FALSE(hopeless.feasible);
  EXPECT_LT(hopeless.normalized_margin, 0.0);
}

TEST(Paper16LmiTest, LeftHandSideFormula) {
  MatrixXd A(2, 2), P(2, 2);
  A << 0, 1, -2, -3;
  P << 2, 0.5, 0.5, 1;
  const MatrixXd B = InputX1();
  const MatrixXd lhs = Paper16LeftHandSide(A, B, P, 0.5, 2.0, 3.0);
  // Entry (0,0) by hand: 2 (A^T P)_00 - 2 beta (P B)_0^2 + xi (P P)_00 + eta0^2 / xi
  //   = 2 (0*2 + -2*0.5) - 4 * 4 + 0.5 * 4.25 + 18 = -2 - 16 + 2.125 + 18 = 2.125.
  EXPECT_NEAR(lhs(0, 0), 2.125, 1e-14);
  EXPECT_NEAR(lhs(0, 1), lhs(1, 0), 0.0);
  EXPECT_THROW(Paper16LeftHandSide(A, MatrixXd::Ones(3, 1), P, 0.5, 2.0, 3.0), InputError);
}

TEST(Paper16LmiTest, RefusesBadInput) {
  const std::vector<MatrixXd> A = PaperOscillators();
  const MatrixXd B = InputX1();
  const Paper16Options options;
  auto expect_message = [](auto call, const std::string& part) {
    try {
      call();
      ADD_FAILURE() << "expected InputError mentioning " << part;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  expect_message([&] { SolvePaper16Lmi(options, {}, B, 1.0, 1.0); }, "no agents");
  expect_message([&] { SolvePaper16Lmi(options, {A[0], MatrixXd::Identity(3, 3)}, B, 1.0, 1.0); }, "A[1]");
  expect_message([&] { SolvePaper16Lmi(options, A, MatrixXd::Ones(3, 1), 1.0, 1.0); }, "3x1");
  expect_message([&] { SolvePaper16Lmi(options, A, B, 0.0, 1.0); }, "beta");
  expect_message([&] { SolvePaper16Lmi(options, A, B, -1.0, 1.0); }, "-1");
  expect_message([&] { SolvePaper16Lmi(options, A, B, 1.0, 0.0); }, "eta0");
  expect_message([&] { SolvePaper16Lmi(options, A, B, std::nan(""), 1.0); }, "beta");
  expect_message([&] { SolvePaper16Lmi(options, A, MatrixXd::Zero(2, 1), 1.0, 1.0); }, "B is zero");
  Paper16Options bad;
  bad.max_iterations = 0;
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("max_iterations"), std::string::npos);
  expect_message([&] { SolvePaper16Lmi(bad, A, B, 1.0, 1.0); }, "max_iterations");
  bad = options;
  bad.gap_tolerance = 2;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("gap_tolerance"), std::string::npos);
  EXPECT_TRUE(options.IsValid(&error));
}

}  // namespace
}  // namespace mfdc
