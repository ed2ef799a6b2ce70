// The compact linear closed loop: the matrix-free operator equals the assembled sparse closed loop
// (two independent constructions), feedforward offsets hold the steady state, and Arnoldi finds
// the dense rightmost eigenvalue. The integrators on it are in network_simulation_test.cpp.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <unsupported/Eigen/MatrixFunctions>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/scenario.h"
#include "graphs/consensus_design.h"
#include "graphs/graph_generators.h"
#include "graphs/linear_network.h"
#include "graphs/network_simulation.h"
#include "tests/graphs/network_cases.h"

namespace mfdc {
namespace {

using test::Agents;
using test::Oscillators;

TEST(LinearNetwork, OperatorEqualsAssembledClosedLoop) {
  const Graph g = WattsStrogatzGraph(60, 4, 0.2, 9);
  Eigen::VectorXd x0;
  const auto agents = Agents(Oscillators(60, 0.3), &x0);
  std::vector<std::string> names(60, "a");
  for (const Protocol protocol : {Protocol::kConsensus, Protocol::kTracking}) {
    ProtocolOptions po;
    po.protocol = protocol;
    const Eigen::VectorXd pinning = protocol == Protocol::kTracking ? LeaderPinning(60, {0, 7}) : Eigen::VectorXd::Zero(60);
    GainDesignOptions go;  // per-agent Riccati gains: K differs between agents
    const GainDesign d = DesignGains(go, po, g, pinning, agents, names);
    const LinearNetwork net = ClosedLoopNetwork(g, pinning, agents, d, po);
    const Eigen::SparseMatrix<double> A_cl = ClosedLoopMatrix(g, pinning, agents, d, po);
    Eigen::VectorXd y(120);
    LinearNetworkOperator(net).perform_op(x0.data(), y.data());
    EXPECT_LT((y - A_cl * x0).cwiseAbs().maxCoeff(), 1e-13);
    // The affine part: f(x) - A_cl x is the reference term B_i K_i g_i C^T x_ref.
    Eigen::VectorXd f(120);
    net.Apply(x0.data(), f.data());
    for (Eigen::Index i = 0; i < 60; ++i) {
      const double expected = pinning[i] * d.K[static_cast<size_t>(i)](0, 0) * po.reference;
      EXPECT_NEAR(f[2 * i] - y[2 * i], expected, 1e-13);
      EXPECT_NEAR(f[2 * i + 1] - y[2 * i + 1], 0.0, 1e-13);
    }
    // The matrix-free spectrum equals the assembled one's.
    ArnoldiOptions dense;
    EXPECT_NEAR(VerifyClosedLoop(net, dense).rightmost_real, VerifyClosedLoop(A_cl).rightmost_real, 1e-10);
  }
}

TEST(LinearNetwork, PlainKernelEqualsAssembledClosedLoop) {
  // A common gain and unit weights take the plain two-state kernel (prefetching neighbours
  // ahead); a small world and a random graph against the assembled sparse closed loop.
  for (const bool small_world : {true, false}) {
    const Eigen::Index N = 9000;
    const Graph g = small_world ? WattsStrogatzGraph(N, 6, 0.1, 3) : ErdosRenyiGraph(N, 8.0 / N, 3);
    Eigen::VectorXd x0;
    const auto agents = Agents(Oscillators(N, 0.3), &x0);
    GainDesign d;
    d.K.assign(static_cast<size_t>(N), Eigen::RowVector2d(0.5, 0.2));
    ProtocolOptions po;
    const Eigen::VectorXd pinning = Eigen::VectorXd::Zero(N);
    const LinearNetwork net = ClosedLoopNetwork(g, pinning, agents, d, po);
    const Eigen::SparseMatrix<double> A_cl = ClosedLoopMatrix(g, pinning, agents, d, po);
    Eigen::VectorXd y(2 * N);
    net.Apply(x0.data(), y.data());
    EXPECT_LT((y - A_cl * x0).cwiseAbs().maxCoeff(), 1e-12) << (small_world ? "small world" : "random graph");
    const Eigen::VectorXd x1 = Eigen::VectorXd::LinSpaced(2 * N, -1, 1);
    LinearNetworkOperator(net).perform_op(x1.data(), y.data());
    EXPECT_LT((y - A_cl * x1).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(LinearNetwork, FeedforwardOffsetsHoldTheSteadyState) {
  // With feedforward every agent's x*_i is an equilibrium of the closed loop: f(x*) = 0.
  const Graph g = RingGraph(12);
  Eigen::VectorXd x0;
  const auto agents = Agents(Oscillators(12, 0.3), &x0);
  ProtocolOptions po;
  po.protocol = Protocol::kTracking;
  po.feedforward = true;
  po.reference = 0.7;
  const Eigen::VectorXd pinning = LeaderPinning(12, {3});
  const GainDesign d = DesignGains(GainDesignOptions{}, po, g, pinning, agents, std::vector<std::string>(12, "a"));
  std::vector<Eigen::VectorXd> xs(12), us(12);
  Eigen::VectorXd x_star(24);
  for (int i = 0; i < 12; ++i) {
    SteadyState(agents[static_cast<size_t>(i)], {0}, po.reference, &xs[static_cast<size_t>(i)], &us[static_cast<size_t>(i)]);
    x_star.segment(2 * i, 2) = xs[static_cast<size_t>(i)];
  }
  const LinearNetwork net = ClosedLoopNetwork(g, pinning, agents, d, po, xs, us);
  Eigen::VectorXd f(24);
  net.Apply(x_star.data(), f.data());
  EXPECT_LT(f.cwiseAbs().maxCoeff(), 1e-12);
  for (int i = 0; i < 12; ++i) EXPECT_NEAR(x_star[2 * i], 0.7, 1e-12);
}

// Final state of a small network against exp(A_cl t) x0, for the three integrators.
TEST(AgentPopulation, DrawsAreReproducibleStableAndWithinTheSpread) {
  const AgentPopulation pop = Oscillators(1000, 0.3, 8);
  double A1[4], A2[4], x1[2], x2[2];
  for (Eigen::Index i : {0, 17, 999}) {
    pop.Draw(i, A1, x1);
    pop.Draw(i, A2, x2);
    for (int c = 0; c < 4; ++c) {
      EXPECT_EQ(A1[c], A2[c]);
      const double base = pop.A(c / 2, c % 2);
      EXPECT_LE(std::abs(A1[c] - base), 0.3 * std::abs(base) + 1e-15);
    }
    EXPECT_LT(A1[0] + A1[3], 0);  // trace < 0
    EXPECT_LE(std::abs(x1[0]), 1.0);
  }
  pop.Draw(1, A2, x2);
  EXPECT_NE(A1[0], A2[0]);
  // Undamped base: every entry on the diagonal stays 0 whatever the scaling, so no draw is stable
  // and the population is refused rather than silently unstable.
  AgentPopulation undamped = Oscillators(10, 0.3);
  undamped.A(0, 0) = undamped.A(1, 1) = 0;
  EXPECT_THROW(undamped.Draw(0, A1, x1), NumericalError);
}

}  // namespace
}  // namespace mfdc

namespace mfdc {
namespace {

TEST(LinearNetwork, ArnoldiFindsTheDenseRightmostEigenvalue) {
  // 400 heterogeneous oscillators with a common gain on a ring lattice: the rightmost eigenvalue
  // by Arnoldi on the matrix-free operator against all 800 eigenvalues of the assembled matrix.
  const Eigen::Index N = 400;
  const Graph g = WattsStrogatzGraph(N, 6, 0.0, 1);
  Eigen::VectorXd x0;
  const auto agents = Agents(Oscillators(N, 0.3), &x0);
  GainDesign d;
  d.K.assign(static_cast<size_t>(N), Eigen::RowVector2d(0.3, 0.1));
  ProtocolOptions po;
  const Eigen::VectorXd pinning = Eigen::VectorXd::Zero(N);
  const LinearNetwork net = ClosedLoopNetwork(g, pinning, agents, d, po);
  const Eigen::MatrixXd A_cl = Eigen::MatrixXd(ClosedLoopMatrix(g, pinning, agents, d, po));
  const double dense = Eigen::EigenSolver<Eigen::MatrixXd>(A_cl, false).eigenvalues().real().maxCoeff();
  ArnoldiOptions arnoldi;
  arnoldi.dense_max = 0;
  const ClosedLoopVerification v = VerifyClosedLoop(net, arnoldi);
  EXPECT_EQ(v.method, "arnoldi") << v.message;
  EXPECT_NEAR(v.rightmost_real, dense, 1e-6) << v.message;
}

}  // namespace
}  // namespace mfdc
