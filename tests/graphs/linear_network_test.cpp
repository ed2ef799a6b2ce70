// The compact linear closed loop and the network integrators: the matrix-free operator equals the
// assembled sparse closed loop (two independent constructions), RK4 and Dormand-Prince 5(4) reach
// the matrix exponential's solution at their orders, the fused kernels agree with the general
// per-agent path, and a 100,000-agent network reaches consensus with its mean where the theory
// puts it.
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

namespace mfdc {
namespace {

AgentPopulation Oscillators(Eigen::Index N, double spread, std::uint64_t seed = 3) {
  AgentPopulation pop;
  pop.count = N;
  pop.A = (Eigen::Matrix2d() << -0.1, 2, -2, -0.1).finished();
  pop.B = Eigen::Vector2d(1, 0);
  pop.spread = spread;
  pop.seed = seed;
  return pop;
}

std::vector<LinearAgent> Agents(const AgentPopulation& pop, Eigen::VectorXd* x0) {
  std::vector<LinearAgent> agents;
  x0->resize(2 * pop.count);
  for (Eigen::Index i = 0; i < pop.count; ++i) {
    Eigen::Matrix<double, 2, 2, Eigen::RowMajor> A;
    pop.Draw(i, A.data(), x0->data() + 2 * i);
    agents.push_back({A, pop.B});
  }
  return agents;
}

NetworkSystem System(const Graph& g, const LinearNetwork& net, const ProtocolOptions& protocol, const Eigen::VectorXd& pinning) {
  NetworkSystem s;
  s.graph = &g;
  s.pinning = pinning;
  s.r = Eigen::VectorXd::Constant(g.num_nodes(), 1.0 / static_cast<double>(g.num_nodes()));
  s.n = 2;
  s.k = 1;
  s.protocol = protocol;
  s.controlled = {0};
  s.linear = &net;
  return s;
}

// A leader-tracking network of 40 oscillators (f = M x + c, the reference in c) as the compact
// linear network and as the general per-agent path of the same agents. Not copyable: the
// network keeps a reference to the graph.
struct TrackingCase {
  Graph g = WattsStrogatzGraph(40, 4, 0.2, 2);
  Eigen::VectorXd x0;
  std::vector<LinearAgent> agents = Agents(Oscillators(40, 0.3), &x0);
  ProtocolOptions po = [] {
    ProtocolOptions p;
    p.protocol = Protocol::kTracking;
    return p;
  }();
  Eigen::VectorXd pinning = LeaderPinning(40, {0});
  GainDesign d = DesignGains(GainDesignOptions{}, po, g, pinning, agents, std::vector<std::string>(40, "a"));
  LinearNetwork net = ClosedLoopNetwork(g, pinning, agents, d, po);
  NetworkSystem compact = System(g, net, po, pinning);
  NetworkSystem general;
  TrackingCase() {
    compact.design = d;
    general = compact;
    general.linear = nullptr;
    for (const auto& a : agents) {
      general.f.push_back([A = Eigen::Matrix2d(a.A), B = Eigen::Vector2d(a.B)](const double* x, const double* u, double* dx) {
        Eigen::Map<Eigen::Vector2d> out(dx);
        out = A * Eigen::Map<const Eigen::Vector2d>(x) + B * u[0];
      });
    }
  }
  TrackingCase(const TrackingCase&) = delete;
};

// The exact control effort int_0^T sum_i |u_i|^2 dt of the compact closed loop dx/dt = M x + c,
// u = C x + u0, by Van Loan's block exponential rather than any integrator: with z = [x; 1],
// dz/dt = F z and u = G z, the integral is z0^T W z0 with W = int_0^T e^{F^T t} G^T G e^{F t} dt
// = E22^T E12, where [[E11, E12], [0, E22]] = exp([[-F^T, G^T G], [0, F]] tau), for a short tau
// (the -F^T block grows like the fastest decay, which overflows over all of T), then doubled:
// W(2 tau) = W(tau) + e^{F^T tau} W(tau) e^{F tau}. M, c, C and u0 are read off the network by
// evaluating it at 0 and at unit vectors.
double ExactEffort(const LinearNetwork& net, const Eigen::VectorXd& x0, double T) {
  const Eigen::Index m = x0.size(), k = net.num_agents() * net.k();
  Eigen::MatrixXd F = Eigen::MatrixXd::Zero(m + 1, m + 1), G(k, m + 1);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(m), f(m), u(k);
  for (Eigen::Index col = 0; col <= m; ++col) {
    if (col < m) x[col] = 1;
    net.Apply(x.data(), f.data());
    net.Inputs(x.data(), u.data());
    F.block(0, col, m, 1) = f;
    G.col(col) = u;
    if (col < m) x[col] = 0;
  }
  // Columns 0..m-1 so far hold f(e_j) = M e_j + c and u(e_j); column m holds c and u0.
  for (Eigen::Index col = 0; col < m; ++col) {
    F.block(0, col, m, 1) -= F.block(0, m, m, 1);
    G.col(col) -= G.col(m);
  }
  const Eigen::Index q = m + 1;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(2 * q, 2 * q);
  H.topLeftCorner(q, q) = -F.transpose();
  H.topRightCorner(q, q) = G.transpose() * G;
  H.bottomRightCorner(q, q) = F;
  const int doublings = std::max(0, static_cast<int>(std::ceil(std::log2(H.cwiseAbs().colwise().sum().maxCoeff() * T))));
  const Eigen::MatrixXd E = (H * std::ldexp(T, -doublings)).exp();
  Eigen::MatrixXd Phi = E.bottomRightCorner(q, q), W = Phi.transpose() * E.topRightCorner(q, q);
  for (int d = 0; d < doublings; ++d) {
    W += Phi.transpose() * W * Phi;
    Phi = Phi * Phi;
  }
  Eigen::VectorXd z0(q);
  z0 << x0, 1.0;
  return z0.dot(W * z0);
}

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
TEST(NetworkIntegrators, ReachTheMatrixExponentialAtTheirOrders) {
  const Graph g = WattsStrogatzGraph(30, 4, 0.3, 5);
  Eigen::VectorXd x0;
  const auto agents = Agents(Oscillators(30, 0.3), &x0);
  GainDesign d;
  d.K.assign(30, Eigen::RowVector2d(1.0, 0.1));
  ProtocolOptions po;
  const Eigen::VectorXd pinning = Eigen::VectorXd::Zero(30);
  const LinearNetwork net = ClosedLoopNetwork(g, pinning, agents, d, po);
  const Eigen::MatrixXd A_cl(ClosedLoopMatrix(g, pinning, agents, d, po));
  const double T = 5;
  const Eigen::VectorXd exact = (A_cl * T).exp() * x0;
  const NetworkSystem s = System(g, net, po, pinning);
  NetworkSimulationOptions o;
  o.t_end = T;
  o.record_states = true;
  o.record_every = 1000000;
  auto final_error = [&](const NetworkSimulationOptions& opt, Eigen::Index* evaluations = nullptr) {
    const NetworkTrajectory tr = SimulateNetwork(opt, s, x0);
    EXPECT_FALSE(tr.diverged) << tr.message;
    EXPECT_DOUBLE_EQ(tr.t[tr.t.size() - 1], T);
    if (evaluations) *evaluations = tr.evaluations;
    return (tr.x.row(tr.t.size() - 1).transpose() - exact).cwiseAbs().maxCoeff();
  };
  // RK4: halving the step divides the error by about 2^4.
  o.step = 0.05;
  const double e1 = final_error(o);
  o.step = 0.025;
  const double e2 = final_error(o);
  EXPECT_GT(e1 / e2, 13.0);
  EXPECT_LT(e1 / e2, 19.0);
  // Dormand-Prince: the global error follows the tolerance.
  o.integrator = Integrator::kDormandPrince45;
  double previous = HUGE_VAL;
  for (const double tol : {1e-5, 1e-7, 1e-9}) {
    o.rtol = tol;
    o.atol = tol * 1e-3;
    const double e = final_error(o);
    EXPECT_LT(e, 50 * tol) << "rtol " << tol;
    EXPECT_LT(e, previous);
    previous = e;
  }
  // Taylor: the global error follows the tolerance too, with fewer evaluations than
  // Dormand-Prince at each (its step is set by ||A_cl||, not by the order of a pair). Its norm
  // bound is the assembled matrix's infinity norm itself (no row has a cancellation here).
  EXPECT_NEAR(net.InfinityNormBound(), A_cl.cwiseAbs().rowwise().sum().maxCoeff(), 1e-12);
  previous = HUGE_VAL;
  for (const double tol : {1e-4, 1e-6, 1e-8, 1e-10}) {
    o.rtol = tol;
    o.atol = tol * 1e-3;
    o.integrator = Integrator::kTaylor;
    Eigen::Index taylor = 0, dp45 = 0;
    const double e = final_error(o, &taylor);
    EXPECT_LT(e, 10 * tol * exact.cwiseAbs().maxCoeff()) << "rtol " << tol;
    EXPECT_LT(e, previous) << "rtol " << tol;
    previous = e;
    o.integrator = Integrator::kDormandPrince45;
    final_error(o, &dp45);
    EXPECT_LT(taylor, dp45) << "rtol " << tol;
  }
}


TEST(NetworkIntegrators, TaylorFollowsTheAffineClosedLoop) {
  // Tracking a leader: f = M x + c with the reference in c. Taylor's first term takes f, the later
  // ones M alone. The final state against Dormand-Prince at a tight tolerance; the control effort
  // (trapezoidal over the steps) against Horner RK4's, trapezoidal on the same grid; the general
  // per-agent path refuses the integrator.
  const TrackingCase c;
  const NetworkSystem& s = c.compact;
  const Eigen::VectorXd& x0 = c.x0;
  NetworkSimulationOptions o;
  o.t_end = 10;
  o.record_every = 1000000;
  o.integrator = Integrator::kDormandPrince45;
  o.rtol = 1e-11;
  o.atol = 1e-14;
  const NetworkTrajectory ref = SimulateNetwork(o, s, x0);
  o.integrator = Integrator::kTaylor;
  o.rtol = 1e-8;
  o.atol = 1e-11;
  const NetworkTrajectory a = SimulateNetwork(o, s, x0);
  ASSERT_FALSE(a.diverged) << a.message;
  EXPECT_LT((a.x.bottomRows(1) - ref.x.bottomRows(1)).cwiseAbs().maxCoeff(), 1e-7) << a.message;
  EXPECT_GT(a.steps, 2);  // several steps, each starting from the affine f

  o.max_step = 1e-4;
  const NetworkTrajectory fine = SimulateNetwork(o, s, x0);
  NetworkSimulationOptions r4 = o;
  r4.integrator = Integrator::kRk4;
  r4.step = 1e-4;
  const NetworkTrajectory rk = SimulateNetwork(r4, s, x0);
  EXPECT_NEAR(fine.control_effort, rk.control_effort, 1e-7 * rk.control_effort) << fine.message;

  try {
    SimulateNetwork(o, c.general, x0);
    ADD_FAILURE() << "taylor on nonlinear agents ran";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("NetworkSimulationOptions::integrator taylor needs linear agents"), std::string::npos) << e.what();
  }
}

TEST(NetworkIntegrators, CompactPathEqualsGeneralPath) {
  // The fused kernel of LinearNetwork and the per-agent evaluators of the general path step the
  // same system: trajectories equal to rounding, for RK4 and for Dormand-Prince (same steps).
  const TrackingCase c;
  const NetworkSystem &compact = c.compact, &general = c.general;
  const Eigen::VectorXd& x0 = c.x0;
  for (const Integrator integrator : {Integrator::kRk4, Integrator::kDormandPrince45}) {
    NetworkSimulationOptions o;
    o.integrator = integrator;
    o.t_end = 10;
    o.step = 0.01;
    o.record_every = 50;
    const NetworkTrajectory a = SimulateNetwork(o, compact, x0), b = SimulateNetwork(o, general, x0);
    if (integrator == Integrator::kRk4) {
      // Same steps, same arithmetic up to the order of a few sums.
      ASSERT_EQ(a.t.size(), b.t.size());
      EXPECT_LT((a.x - b.x).cwiseAbs().maxCoeff(), 1e-12);
      EXPECT_LT((a.u - b.u).cwiseAbs().maxCoeff(), 1e-12);
      // The efforts differ by method (Horner's trapezoid, the stage form's RK4 weights): both are
      // checked against the exact effort in ControlEffortConvergesToTheExactIntegral.
      EXPECT_LT((a.summary - b.summary).cwiseAbs().maxCoeff(), 1e-12);
    } else {
      // Adaptive steps: rounding-level differences in the error estimate move the step sizes (the
      // records fall at slightly different times), so compare the final states, to the tolerance.
      EXPECT_LT((a.x.bottomRows(1) - b.x.bottomRows(1)).cwiseAbs().maxCoeff(), 1e-6);
      EXPECT_NEAR(static_cast<double>(a.steps), static_cast<double>(b.steps), 0.05 * static_cast<double>(a.steps));
    }
  }
}

TEST(NetworkIntegrators, ControlEffortConvergesToTheExactIntegral) {
  // The tracking loop's effort int |u|^2 dt over 10 s against the exact value (ExactEffort). RK4
  // in Horner form (the compact path) takes the trapezoid rule: second order, so halving the step
  // divides the error by about 4. RK4 in stage form (the per-agent path) integrates the effort as
  // one more state: fourth order, about 16. Dormand-Prince does the same with its 5th-order
  // weights, so it meets its tolerance. Most of the effort is spent in the first fast transient,
  // which is why the steps are short.
  const TrackingCase c;
  const double T = 10, exact = ExactEffort(c.net, c.x0, T);
  ASSERT_GT(exact, 0);
  NetworkSimulationOptions o;
  o.t_end = T;
  o.record_every = 1000000;
  auto effort_error = [&](const NetworkSystem& s, Integrator integrator, double step) {
    o.integrator = integrator;
    o.step = step;
    const NetworkTrajectory tr = SimulateNetwork(o, s, c.x0);
    EXPECT_FALSE(tr.diverged) << tr.message;
    return std::abs(tr.control_effort - exact) / exact;
  };
  const double horner_coarse = effort_error(c.compact, Integrator::kRk4, 1e-3);
  const double horner_fine = effort_error(c.compact, Integrator::kRk4, 5e-4);
  EXPECT_LT(horner_fine, 2.5e-3);
  EXPECT_GT(horner_coarse / horner_fine, 3.5);
  EXPECT_LT(horner_coarse / horner_fine, 4.5);
  const double stages_coarse = effort_error(c.general, Integrator::kRk4, 1e-3);
  const double stages_fine = effort_error(c.general, Integrator::kRk4, 5e-4);
  EXPECT_LT(stages_fine, 2e-6);
  EXPECT_GT(stages_coarse / stages_fine, 12.0);
  EXPECT_LT(stages_coarse / stages_fine, 22.0);
  o.rtol = 1e-10;
  o.atol = 1e-13;
  for (const NetworkSystem* s : {&c.compact, &c.general})
    EXPECT_LT(effort_error(*s, Integrator::kDormandPrince45, 0.01), 1e-8);
  o.integrator = Integrator::kTaylor;  // trapezoidal over its steps: as fine as --max-step makes them
  o.rtol = 1e-12;
  o.atol = 1e-15;
  o.max_step = 5e-4;
  const NetworkTrajectory taylor = SimulateNetwork(o, c.compact, c.x0);
  EXPECT_NEAR(taylor.control_effort, exact, 1.1 * horner_fine * exact) << taylor.message;
}

TEST(NetworkIntegrators, DivergenceIsReportedNotHidden) {
  const Graph g = RingGraph(20);
  Eigen::VectorXd x0;
  const auto agents = Agents(Oscillators(20, 0.0), &x0);
  GainDesign d;
  d.K.assign(20, Eigen::RowVector2d(-3.0, 0.0));  // positive feedback on the disagreement
  ProtocolOptions po;
  const Eigen::VectorXd pinning = Eigen::VectorXd::Zero(20);
  const LinearNetwork net = ClosedLoopNetwork(g, pinning, agents, d, po);
  NetworkSimulationOptions o;
  o.t_end = 200;
  o.step = 0.01;
  for (const Integrator integrator : {Integrator::kRk4, Integrator::kDormandPrince45, Integrator::kTaylor}) {
    o.integrator = integrator;
    const NetworkTrajectory tr = SimulateNetwork(o, System(g, net, po, pinning), x0);
    EXPECT_TRUE(tr.diverged) << tr.message;
    EXPECT_NE(tr.message.find("diverged"), std::string::npos) << tr.message;
    EXPECT_TRUE(tr.disagreement.allFinite());
    EXPECT_TRUE(tr.summary.allFinite());
  }
}

TEST(NetworkIntegrators, ANonFiniteStateIsReportedWhereverItIs) {
  // RK4 on the general path tests max |y_p| after every step, eight values at a time and the rest
  // one by one: 41 two-state agents are ten groups of eight values and two more, so agent 5 is in
  // a group and agent 40 after them. A NaN or an inf there stops the run with its message.
  const Graph g = RingGraph(41);
  for (const double bad_value : {std::numeric_limits<double>::quiet_NaN(), HUGE_VAL}) {
    for (const int bad : {5, 40}) {
      NetworkSystem s;
      s.graph = &g;
      s.r = Eigen::VectorXd::Constant(41, 1.0 / 41);
      s.n = 2;
      s.k = 1;
      s.protocol.protocol = Protocol::kConsensus;
      s.design.K.assign(41, Eigen::RowVector2d(0.5, 0.2));
      for (int i = 0; i < 41; ++i) {
        s.f.push_back([i, bad, bad_value](const double* x, const double* u, double* dx) {
          dx[0] = i == bad ? bad_value : -0.1 * x[0] + 2 * x[1] + u[0];
          dx[1] = -2 * x[0] - 0.1 * x[1];
        });
      }
      NetworkSimulationOptions o;
      o.t_end = 1;
      o.step = 0.01;
      const NetworkTrajectory tr = SimulateNetwork(o, s, Eigen::VectorXd::Constant(82, 0.5));
      EXPECT_TRUE(tr.diverged) << "agent " << bad << ": " << tr.message;
      EXPECT_NE(tr.message.find("a state is not finite"), std::string::npos) << tr.message;
      EXPECT_EQ(tr.steps, 1) << tr.message;
      EXPECT_TRUE(tr.summary.allFinite());
    }
  }
}

TEST(NetworkIntegrators, HundredThousandAgentsReachConsensus) {
  // Identical oscillators on a small world, K = [1 0] (stabilizes A - lambda B K for every
  // lambda > 0: trace -0.2 - lambda < 0, det 4.01 + 0.1 lambda > 0). The graph is undirected, so
  // the mean state obeys d(mean)/dt = A mean exactly: it must end at exp(A T) mean(x0), while the
  // disagreement dies out.
  const Eigen::Index N = 100000;
  const Graph g = WattsStrogatzGraph(N, 6, 0.1, 11);
  const AgentPopulation pop = Oscillators(N, 0.0, 4);
  LinearNetwork net(g, 2, 1, g.InDegrees());
  net.SetInputMatrix(pop.B);
  net.SetGain(Eigen::RowVector2d(1.0, 0.0));
  Eigen::VectorXd x0(2 * N);
  for (Eigen::Index i = 0; i < N; ++i) pop.Draw(i, net.A().data() + 4 * i, x0.data() + 2 * i);
  ProtocolOptions po;
  const NetworkSystem s = System(g, net, po, Eigen::VectorXd::Zero(N));
  NetworkSimulationOptions o;
  o.integrator = Integrator::kDormandPrince45;
  o.t_end = 30;
  o.rtol = 1e-7;
  o.atol = 1e-10;
  o.record_states = false;
  const NetworkTrajectory tr = SimulateNetwork(o, s, x0);
  ASSERT_FALSE(tr.diverged) << tr.message;
  const Eigen::Index last = tr.t.size() - 1;
  EXPECT_LT(tr.disagreement[last] / tr.disagreement[0], 1e-3);
  const Eigen::Vector2d mean0(x0(Eigen::seq(0, Eigen::last, 2)).mean(), x0(Eigen::seq(1, Eigen::last, 2)).mean());
  const Eigen::Vector2d expected = (pop.A * 30.0).exp() * mean0;
  EXPECT_NEAR(tr.summary(last, 0), expected[0], 1e-8 + 1e-5 * std::abs(mean0.norm()));
  EXPECT_NEAR(tr.summary(last, 3), expected[1], 1e-8 + 1e-5 * std::abs(mean0.norm()));
  // Every agent is then near the mean: the spread over agents is below the initial one by the
  // disagreement's factor.
  EXPECT_LT(tr.summary(last, 2) - tr.summary(last, 1), 1e-2 * (tr.summary(0, 2) - tr.summary(0, 1)));
}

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
