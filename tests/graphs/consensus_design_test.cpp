// Consensus (14) and tracking (19) on the paper's three oscillators: gains designed on models
// learned from each agent's log, verified on the closed-loop eigenvalues, and simulated on the
// true and the learned dynamics side by side.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdint>

#include "core/error.h"
#include "core/scenario.h"
#include "graphs/consensus_design.h"
#include "graphs/graph_generators.h"
#include "graphs/network_simulation.h"
#include "tests/graphs/network_cases.h"
#include "solvers/riccati.h"
#include "solvers/sindy.h"

namespace mfdc {
namespace {

struct PaperNetwork {
  Scenario scenario;
  std::vector<SparseModel> learned;
  std::vector<LinearAgent> learned_linear, true_linear;
  std::vector<std::string> names;
};

const PaperNetwork& Paper() {
  static const PaperNetwork net = [] {
    PaperNetwork p;
    p.scenario = Scenario::Load(std::string(MFDC_DATA_DIR) + "/paper/scenario.json");
    for (int a = 0; a < 3; ++a) {
      // Five seconds of the random input are plenty for clean data.
      const Eigen::MatrixXd log = SimulateAgent(p.scenario, a, 100001);
      const auto& agent = p.scenario.agents[static_cast<size_t>(a)];
      const IdentificationData data{agent.name, p.scenario.sample_time, log.middleCols(1, 2), log.middleCols(3, 1), agent.states,
                                    agent.inputs};
      SparseModel m;
      IdentifySummary s;
      EXPECT_TRUE(Identify(IdentifyOptions{}, data, &m, &s)) << s.message;
      LinearAgent la{Eigen::MatrixXd::Zero(2, 2), Eigen::MatrixXd::Zero(2, 1)};
      for (int i = 0; i < 2; ++i) {
        la.A(i, 0) = m.Coefficient(agent.states[static_cast<size_t>(i)], "x1");
        la.A(i, 1) = m.Coefficient(agent.states[static_cast<size_t>(i)], "x2");
        la.B(i, 0) = m.Coefficient(agent.states[static_cast<size_t>(i)], "u");
      }
      p.learned.push_back(m);
      p.learned_linear.push_back(la);
      p.true_linear.push_back({agent.dynamics.A, agent.dynamics.B});
      p.names.push_back(agent.name);
    }
    return p;
  }();
  return net;
}

struct NetworkRun {
  GainDesign design;
  ClosedLoopVerification verify;
  NetworkTrajectory true_run, learned_run;
  TrajectoryMetrics metrics;
};

NetworkRun Simulate(const Graph& graph, const ProtocolOptions& protocol, double t_end) {
  const auto& p = Paper();
  Eigen::VectorXd pinning = Eigen::VectorXd::Zero(3);
  if (protocol.protocol == Protocol::kTracking) pinning = LeaderPinning(3, protocol.leaders);
  NetworkRun run;
  run.design = DesignGains(GainDesignOptions{}, protocol, graph, pinning, p.learned_linear, p.names);
  run.verify = VerifyClosedLoop(ClosedLoopMatrix(graph, pinning, p.true_linear, run.design, protocol));
  NetworkSystem sys;
  sys.graph = &graph;
  sys.pinning = pinning;
  sys.r = Eigen::VectorXd::Constant(3, 1.0 / 3);
  sys.n = 2;
  sys.k = 1;
  sys.design = run.design;
  sys.protocol = protocol;
  sys.controlled = {0};
  if (protocol.feedforward) {
    for (const auto& a : p.learned_linear) {
      Eigen::VectorXd xs, us;
      SteadyState(a, {0}, protocol.reference, &xs, &us);
      sys.x_star.push_back(xs);
      sys.u_star.push_back(us);
    }
  }
  NetworkSystem learned = sys;
  for (int a = 0; a < 3; ++a) {
    const AgentDynamics* d = &p.scenario.agents[static_cast<size_t>(a)].dynamics;
    sys.f.push_back([d](const double* x, const double* u, double* dx) { d->Evaluate(x, u, dx); });
    const SparseModel* m = &p.learned[static_cast<size_t>(a)];
    learned.f.push_back([m](const double* x, const double* u, double* dx) { m->Evaluate(x, u, dx); });
  }
  NetworkSimulationOptions o;
  o.t_end = t_end;
  o.step = 1e-3;
  o.record_every = 10;
  std::vector<Eigen::VectorXd> x0;
  for (const auto& a : p.scenario.agents) x0.push_back(a.x0);
  run.true_run = SimulateNetwork(o, sys, x0);
  run.learned_run = SimulateNetwork(o, learned, x0);
  run.metrics = ComputeMetrics(run.true_run, sys);
  return run;
}

TEST(Consensus, PaperCaseReachesConsensusAndLearnedMatchesTrue) {
  const Graph graph = CompleteGraph(3);
  ProtocolOptions protocol;
  protocol.protocol = Protocol::kConsensus;
  const NetworkRun run = Simulate(graph, protocol, 40);
  EXPECT_TRUE(run.design.condition_met);
  EXPECT_LT(run.design.margin, 0);
  EXPECT_NEAR(run.design.coupling, 1.0 / (2 * 3), 1e-12);  // lambda_2 of K3 is 3
  EXPECT_TRUE(run.verify.stable);
  EXPECT_LT(run.metrics.disagreement_ratio, 1e-3);
  // The tail's decay rate is the rightmost closed-loop eigenvalue's.
  EXPECT_NEAR(run.metrics.decay_rate_fit, run.verify.decay_rate, 0.15 * run.verify.decay_rate);
  EXPECT_LT((run.true_run.x - run.learned_run.x).cwiseAbs().maxCoeff(), 1e-2);
  // Coupling makes a difference: the open loop's disagreement decays at the agents' own damping.
  ProtocolOptions open;
  open.protocol = Protocol::kNone;
  const NetworkRun none = Simulate(graph, open, 40);
  EXPECT_GT(none.metrics.disagreement_ratio, 100 * run.metrics.disagreement_ratio);
}

TEST(Consensus, SparseClosedLoopEqualsTheDenseKroneckerConstruction) {
  const auto& p = Paper();
  const Graph graph = PathGraph(3);
  ProtocolOptions protocol;
  protocol.protocol = Protocol::kConsensus;
  const GainDesign d = DesignGains(GainDesignOptions{}, protocol, graph, Eigen::VectorXd::Zero(3), p.true_linear, p.names);
  const Eigen::SparseMatrix<double> A = ClosedLoopMatrix(graph, Eigen::VectorXd::Zero(3), p.true_linear, d, protocol);
  // Dense construction: blkdiag(A_i) - blkdiag(B_i K_i) (L kron I).
  Eigen::MatrixXd L = Eigen::MatrixXd(graph.Laplacian());
  Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(6, 6);
  for (int i = 0; i < 3; ++i) {
    dense.block(2 * i, 2 * i, 2, 2) += p.true_linear[static_cast<size_t>(i)].A;
    for (int j = 0; j < 3; ++j) dense.block(2 * i, 2 * j, 2, 2) -= L(i, j) * p.true_linear[static_cast<size_t>(i)].B * d.K[static_cast<size_t>(i)];
  }
  EXPECT_LT((Eigen::MatrixXd(A) - dense).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(Tracking, ProportionalLeavesAnOffsetFeedforwardAndIntegralRemoveIt) {
  const Graph graph = CompleteGraph(3);
  ProtocolOptions protocol;
  protocol.protocol = Protocol::kTracking;
  protocol.leaders = {0};
  protocol.reference = 1.0;
  const NetworkRun proportional = Simulate(graph, protocol, 40);
  EXPECT_TRUE(proportional.verify.stable);
  EXPECT_GT(proportional.metrics.offset, 0.1);  // the damped oscillators need a steady input
  protocol.feedforward = true;
  const NetworkRun ff = Simulate(graph, protocol, 40);
  EXPECT_LT(ff.metrics.tracking_error, 1e-3);
  EXPECT_LT((ff.true_run.x - ff.learned_run.x).cwiseAbs().maxCoeff(), 1e-2);
  protocol.feedforward = false;
  protocol.integral = true;
  const NetworkRun integral = Simulate(graph, protocol, 60);
  EXPECT_TRUE(integral.verify.stable);
  EXPECT_LT(integral.metrics.tracking_error, 1e-3);
}

// The LQI design's gain is c times the Riccati gain of the augmented agent ([A 0; C 0], [B; 0]),
// with c = 1 / (2 lambda_min(L + G)): on two equal agents, the leader pinning the first,
// lambda_min = (3 - sqrt 5) / 2.
TEST(Tracking, IntegralGainIsTheAugmentedRiccatiGain) {
  const auto& p = Paper();
  ProtocolOptions protocol;
  protocol.protocol = Protocol::kTracking;
  protocol.leaders = {0};
  protocol.integral = true;
  protocol.integral_weight = 10;
  const Graph pair = CompleteGraph(2);
  const Eigen::VectorXd pinning = LeaderPinning(2, {0});
  const std::vector<LinearAgent> agent = {p.true_linear[0], p.true_linear[0]};
  const GainDesign d = DesignGains(GainDesignOptions{}, protocol, pair, pinning, agent, {"a", "b"});
  ASSERT_EQ(d.integral_gain.size(), 2);
  const double c = 1 / (3 - std::sqrt(5.0));
  EXPECT_NEAR(d.coupling, c, 1e-12 * c);
  // P of the augmented Riccati equation with Q = diag(q I, integral weight), checked by its residual.
  Eigen::MatrixXd Aa = Eigen::MatrixXd::Zero(3, 3), Ba = Eigen::MatrixXd::Zero(3, 1);
  Aa.topLeftCorner(2, 2) = agent[0].A;
  Aa(2, 0) = 1;
  Ba.topRows(2) = agent[0].B;
  const Eigen::MatrixXd Q = Eigen::Vector3d(1, 1, 10).asDiagonal();
  Eigen::MatrixXd P;
  RiccatiSummary s;
  ASSERT_TRUE(SolveContinuousRiccati(RiccatiOptions{}, Aa, Ba, Q, Eigen::MatrixXd::Identity(1, 1), &P, &s));
  const Eigen::MatrixXd residual = Aa.transpose() * P + P * Aa - P * Ba * Ba.transpose() * P + Q;
  EXPECT_LT(residual.norm(), 1e-9 * P.norm());
  const Eigen::RowVectorXd K_aug = c * Ba.transpose() * P;
  EXPECT_NEAR(d.K[0](0, 0), K_aug[0], 1e-9 * K_aug.norm());
  EXPECT_NEAR(d.K[0](0, 1), K_aug[1], 1e-9 * K_aug.norm());
  EXPECT_NEAR(d.integral_gain[0], K_aug[2], 1e-9 * K_aug.norm());
  EXPECT_DOUBLE_EQ(d.integral_gain[1], d.integral_gain[0]);
  EXPECT_TRUE(VerifyClosedLoop(ClosedLoopMatrix(pair, pinning, agent, d, protocol)).stable);
}

// `count` oscillators A = [-0.1 2; -2 -0.1] (entries spread by `spread`), B = [1 0]^T, named a0, a1, ...
struct NamedOscillators {
  std::vector<LinearAgent> agents;
  std::vector<std::string> names;
};
NamedOscillators HeterogeneousOscillators(Eigen::Index count, double spread, std::uint64_t seed) {
  NamedOscillators o;
  Eigen::VectorXd x0;
  o.agents = test::Agents(test::Oscillators(count, spread, seed), &x0);
  for (Eigen::Index i = 0; i < count; ++i) o.names.push_back("a" + std::to_string(i));
  return o;
}

// On a long chain the homogeneous bound's coupling c = 1 / (2 lambda_2) is huge, and with P_i per
// heterogeneous agent it destabilizes the loop; the verified design must not report that as met.
TEST(VerifiedDesign, HeterogeneousChainGetsAVerifiedStableLoop) {
  const Eigen::Index count = 200;
  const NamedOscillators oscillators = HeterogeneousOscillators(count, 0.3, 1);
  const std::vector<LinearAgent>& agents = oscillators.agents;
  const std::vector<std::string>& names = oscillators.names;
  const Graph chain = PathGraph(count);
  const Eigen::VectorXd none = Eigen::VectorXd::Zero(count);
  ProtocolOptions protocol;
  protocol.protocol = Protocol::kConsensus;
  // Independent eigenvalues (Eigen's own, not LAPACK's) of a design's closed loop.
  auto rightmost = [&](const GainDesign& d) {
    const Eigen::MatrixXd A_cl(ClosedLoopMatrix(chain, none, agents, d, protocol));
    return Eigen::EigenSolver<Eigen::MatrixXd>(A_cl, false).eigenvalues().real().maxCoeff();
  };
  const GainDesign per_agent = DesignGains(GainDesignOptions{}, protocol, chain, none, agents, names);
  EXPECT_TRUE(per_agent.condition_met);  // the homogeneous bound's margin says met ...
  EXPECT_GT(rightmost(per_agent), 0);    // ... on a loop that is unstable
  const GainDesign verified = DesignVerifiedGains(GainDesignOptions{}, protocol, chain, none, agents, names);
  EXPECT_TRUE(verified.condition_met);
  EXPECT_TRUE(verified.verification.verified_stable());
  EXPECT_GT(verified.attempts.size(), 1u);
  const double independent = rightmost(verified);
  EXPECT_LT(independent, 0);
  EXPECT_NEAR(independent, verified.verification.rightmost_real, 1e-8);
}

// Beyond the dense check the design verifies its loop matrix-free, on the network kernels: the
// same rightmost eigenvalue as Arnoldi on the assembled A_cl (the dense comparison of the
// Krylov-Schur check is in linear_network_test.cpp and rightmost_arnoldi_test.cpp).
TEST(VerifiedDesign, MatrixFreeCheckAgreesWithTheAssembledLoop) {
  const Eigen::Index count = 1600;  // 3,200 states: past the dense check
  const NamedOscillators oscillators = HeterogeneousOscillators(count, 0.3, 2);
  const Graph graph = WattsStrogatzGraph(count, 6, 0.1, 3);
  const Eigen::VectorXd none = Eigen::VectorXd::Zero(count);
  ProtocolOptions protocol;
  const GainDesign d = DesignVerifiedGains(GainDesignOptions{}, protocol, graph, none, oscillators.agents, oscillators.names);
  ASSERT_TRUE(d.verification.verified_stable()) << d.verification.message;
  EXPECT_EQ(d.verification.method, "arnoldi");
  const Eigen::SparseMatrix<double> A_cl = ClosedLoopMatrix(graph, none, oscillators.agents, d, protocol);
  const ClosedLoopVerification assembled = VerifyClosedLoop(A_cl, 0);
  EXPECT_EQ(assembled.method, "arnoldi") << assembled.message;
  EXPECT_NEAR(assembled.rightmost_real, d.verification.rightmost_real, 1e-7);
}

// Where both forms of the Riccati design are verified stable on a dense check, the design keeps
// the form asked for and reports the other's decay rate beside its own.
TEST(VerifiedDesign, ReportsTheOtherFormsDecayRate) {
  const Eigen::Index count = 60;
  const NamedOscillators oscillators = HeterogeneousOscillators(count, 0.1, 4);
  const std::vector<LinearAgent>& agents = oscillators.agents;
  const std::vector<std::string>& names = oscillators.names;
  const Graph graph = BarabasiAlbertGraph(count, 2, 3);
  const Eigen::VectorXd none = Eigen::VectorXd::Zero(count);
  ProtocolOptions protocol;
  protocol.protocol = Protocol::kConsensus;
  double rate[2];
  std::vector<GainDesign> forms;
  for (int common = 0; common < 2; ++common) {
    GainDesignOptions o;
    o.common_gain = common == 1;
    const GainDesign& d = forms.emplace_back(DesignGains(o, protocol, graph, none, agents, names));
    const ClosedLoopVerification v = VerifyClosedLoop(ClosedLoopMatrix(graph, none, agents, d, protocol));
    ASSERT_TRUE(v.verified_stable()) << (common ? "common P: " : "P_i: ") << v.message;
    rate[common] = v.decay_rate;
  }
  ASSERT_GT(std::abs(rate[0] - rate[1]), 1e-3 * std::max(rate[0], rate[1]));  // the forms differ
  for (bool asked_common : {false, true}) {
    GainDesignOptions o;
    o.common_gain = asked_common;
    const GainDesign chosen = DesignVerifiedGains(o, protocol, graph, none, agents, names);
    EXPECT_NEAR(chosen.verification.decay_rate, rate[asked_common ? 1 : 0], 1e-9) << chosen.message;
    const GainDesign& asked = forms[asked_common ? 1 : 0];
    for (Eigen::Index i : {Eigen::Index{0}, count - 1}) EXPECT_LT((chosen.K[i] - asked.K[i]).norm(), 1e-12) << chosen.message;
    EXPECT_EQ(chosen.attempts.size(), 2u);
    const std::string other = fmt::format("{} decays at {:.4g}", asked_common ? "P_i per agent" : "one common P",
                                          rate[asked_common ? 0 : 1]);
    EXPECT_NE(chosen.message.find(other), std::string::npos) << chosen.message;
  }
}

TEST(Consensus, BadInputIsRefused) {
  const auto& p = Paper();
  ProtocolOptions protocol;
  protocol.protocol = Protocol::kConsensus;
  // Disconnected: nodes 0-1 joined, node 2 alone.
  const Graph split = Graph::FromEdges(3, {{0, 1, 1.0}}, false);
  try {
    DesignGains(GainDesignOptions{}, protocol, split, Eigen::VectorXd::Zero(3), p.learned_linear, p.names);
    FAIL() << "a disconnected graph was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("disconnected"), std::string::npos) << e.what();
  }
  // An uncontrollable agent: an unstable mode the input cannot reach.
  auto agents = p.learned_linear;
  agents[1].A << 0.5, 0, 0, -1;  // unstable mode x1 ...
  agents[1].B << 0, 1;           // ... that the input cannot reach
  try {
    DesignGains(GainDesignOptions{}, protocol, CompleteGraph(3), Eigen::VectorXd::Zero(3), agents, p.names);
    FAIL() << "an uncontrollable agent was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("osc2"), std::string::npos) << e.what();
  }
  // No leader, or one that is not an agent.
  EXPECT_THROW(LeaderPinning(3, {}), InputError);
  EXPECT_THROW(LeaderPinning(3, {5}), InputError);
}

TEST(Consensus, Paper16IsReportedInfeasibleInThePapersOwnSetting) {
  // eta_0 = 2 sqrt(3) is beyond what (16) allows for these oscillators (solvers/lmi.h).
  const auto& p = Paper();
  ProtocolOptions protocol;
  protocol.protocol = Protocol::kConsensus;
  GainDesignOptions o;
  o.method = GainDesignMethod::kPaper16;
  const GainDesign d = DesignGains(o, protocol, CompleteGraph(3), Eigen::VectorXd::Zero(3), p.learned_linear, p.names);
  EXPECT_FALSE(d.condition_met);
  EXPECT_FALSE(std::isnan(d.margin));
}

}  // namespace
}  // namespace mfdc

namespace mfdc {
namespace {

TEST(ClosedLoopVerification, ArnoldiProvesAnIsolatedUnstableEigenvalue) {
  // A diagonal operator: one eigenvalue at +0.5, the rest spread over [-1.01, -1] (gaps 2.5e-6). The
  // isolated one converges in the first rounds, however clustered the others are.
  const Eigen::Index dim = 4000;
  Eigen::VectorXd d(dim);
  for (Eigen::Index i = 0; i < dim; ++i) d[i] = -1.0 - 0.01 * static_cast<double>(i) / static_cast<double>(dim);
  d[17] = 0.5;
  ArnoldiOptions o;
  o.dense_max = 0;
  o.max_restarts = 2;
  const ClosedLoopVerification v = VerifyClosedLoopOperator(
      dim, [&](const double* x, double* y) {
        for (Eigen::Index i = 0; i < dim; ++i) y[i] = d[i] * x[i];
      },
      o);
  EXPECT_FALSE(v.stable) << v.message;
  EXPECT_EQ(v.method, "arnoldi") << v.message;
  EXPECT_NEAR(v.rightmost_real, 0.5, 1e-8) << v.message;
  EXPECT_NE(v.message.find("UNSTABLE"), std::string::npos) << v.message;
}

TEST(ClosedLoopVerification, UnconvergedArnoldiIsInconclusive) {
  // The same operator without the isolated eigenvalue: the cluster cannot converge in 2 rounds of
  // 5, and the check says so instead of calling the loop stable.
  const Eigen::Index dim = 4000;
  ArnoldiOptions o;
  o.dense_max = 0;
  o.max_restarts = 2;
  o.ncv = 5;
  const ClosedLoopVerification v = VerifyClosedLoopOperator(
      dim, [&](const double* x, double* y) {
        for (Eigen::Index i = 0; i < dim; ++i) y[i] = (-1.0 - 0.01 * static_cast<double>(i) / static_cast<double>(dim)) * x[i];
      },
      o);
  EXPECT_EQ(v.method, "arnoldi-unconverged") << v.message;
  EXPECT_FALSE(v.verified_stable());
  EXPECT_NE(v.message.find("not verified"), std::string::npos) << v.message;
}

TEST(ClosedLoopVerification, DenseUpTo3000States) {
  // 2,500 states: all eigenvalues by the dense solver (exact where Arnoldi may stall).
  const Eigen::Index dim = 2500;
  Eigen::SparseMatrix<double> A(dim, dim);
  for (Eigen::Index i = 0; i < dim; ++i) A.insert(i, i) = -1.0 - static_cast<double>(i) / static_cast<double>(dim);
  A.insert(0, 1) = 3.0;
  const ClosedLoopVerification v = VerifyClosedLoop(A);
  EXPECT_EQ(v.method, "dense");
  EXPECT_TRUE(v.stable);
  EXPECT_NEAR(v.rightmost_real, -1.0, 1e-12);
}

}  // namespace
}  // namespace mfdc
