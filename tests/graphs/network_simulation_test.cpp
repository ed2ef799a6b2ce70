// The network integrators (graphs/network_simulation.h): RK4 and Dormand-Prince 5(4) reach the
// matrix exponential's solution at their orders, Taylor follows the affine closed loop, the fused
// kernels agree with the general per-agent path, the control effort converges to its exact
// integral, divergence and non-finite states are reported, and a 100,000-agent network reaches
// consensus with its mean where the theory puts it.
//
// The simulator's records against their definitions: every record's per-state mean, min and max
// over the agents and its disagreement, recomputed in long double from the recorded states. The
// network is large enough that the records' chunks run in parallel and end in a partial group of
// lanes, on the compact linear path (two values per agent) and on the general one with integral
// action (three values per agent, of which two are states).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "graphs/graph_generators.h"
#include "graphs/linear_network.h"
#include "graphs/network_simulation.h"
#include "tests/graphs/network_cases.h"

namespace mfdc {
namespace {

using test::Agents;
using test::ExactEffort;
using test::Oscillators;
using test::System;
using test::TrackingCase;

// 40,003 agents: above the 32,768 below which a record runs on one thread, five chunks of 8,192,
// and not a multiple of the four lanes.
constexpr Eigen::Index kAgents = 40'003;

// Per record, from the recorded states: mean, min, max of each state, and the disagreement,
// sqrt(sum_i |x_i - sum_j r_j x_j|^2) (consensus) or sqrt(sum_i (x_i0 - ref)^2) (tracking).
void ExpectRecordsMatchStates(const NetworkTrajectory& tr, const Eigen::VectorXd& r, bool tracking, double reference) {
  const Eigen::Index N = r.size(), n = 2;
  ASSERT_EQ(tr.x.cols(), N * n);
  ASSERT_GE(tr.t.size(), 3);
  for (Eigen::Index row = 0; row < tr.t.size(); ++row) {
    long double weighted[2] = {0, 0};
    for (Eigen::Index c = 0; c < n; ++c) {
      long double sum = 0;
      double lo = HUGE_VAL, hi = -HUGE_VAL;
      for (Eigen::Index i = 0; i < N; ++i) {
        const double v = tr.x(row, i * n + c);
        sum += v;
        weighted[c] += static_cast<long double>(r[i]) * v;
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
      const double mean = static_cast<double>(sum / N);
      EXPECT_NEAR(tr.summary(row, 3 * c), mean, 1e-14 * (std::abs(hi) + std::abs(lo))) << "record " << row << " state " << c;
      EXPECT_EQ(tr.summary(row, 3 * c + 1), lo) << "record " << row << " state " << c;
      EXPECT_EQ(tr.summary(row, 3 * c + 2), hi) << "record " << row << " state " << c;
    }
    long double squares = 0;
    for (Eigen::Index i = 0; i < N; ++i) {
      if (tracking) {
        squares += std::pow(static_cast<long double>(tr.x(row, i * n)) - reference, 2);
      } else {
        for (Eigen::Index c = 0; c < n; ++c) squares += std::pow(static_cast<long double>(tr.x(row, i * n + c)) - weighted[c], 2);
      }
    }
    const double disagreement = static_cast<double>(std::sqrt(squares));
    EXPECT_GT(disagreement, 0);
    EXPECT_NEAR(tr.disagreement[row], disagreement, 1e-12 * disagreement) << "record " << row;
  }
}

struct RecordedPopulation {
  Graph g = WattsStrogatzGraph(kAgents, 6, 0.1, 5);
  AgentPopulation pop;
  std::vector<Eigen::Matrix2d> A;
  Eigen::VectorXd x0, r;
  RecordedPopulation() {
    pop.count = kAgents;
    pop.A = (Eigen::Matrix2d() << -0.1, 2, -2, -0.1).finished();
    pop.B = Eigen::Vector2d(1, 0);
    pop.spread = 0.3;
    x0.resize(2 * kAgents);
    A.resize(static_cast<size_t>(kAgents));
    for (Eigen::Index i = 0; i < kAgents; ++i) {
      Eigen::Matrix<double, 2, 2, Eigen::RowMajor> a;
      pop.Draw(i, a.data(), x0.data() + 2 * i);
      A[static_cast<size_t>(i)] = a;
    }
    // Weights that differ from agent to agent (sum 1), so a weight paired with the wrong agent
    // shows in the weighted mean.
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> unit(0.5, 1.5);
    r.resize(kAgents);
    for (Eigen::Index i = 0; i < kAgents; ++i) r[i] = unit(rng);
    r /= r.sum();
  }
  // The system's graph, weights and sizes; the protocol and the agents are the test's.
  NetworkSystem System() const {
    NetworkSystem s;
    s.graph = &g;
    s.r = r;
    s.n = 2;
    s.k = 1;
    return s;
  }
};

NetworkSimulationOptions EveryStep() {
  NetworkSimulationOptions o;
  o.t_end = 0.04;
  o.step = 0.01;
  o.record_every = 1;
  o.record_states = true;
  return o;
}

TEST(NetworkRecords, CompactConsensusRecordsEqualTheirDefinitions) {
  const RecordedPopulation p;
  LinearNetwork net(p.g, 2, 1, p.g.InDegrees());
  for (Eigen::Index i = 0; i < kAgents; ++i) {
    Eigen::Map<Eigen::Matrix<double, 2, 2, Eigen::RowMajor>>(net.A().data() + 4 * i) = p.A[static_cast<size_t>(i)];
  }
  net.SetInputMatrix(p.pop.B);
  net.SetGain(Eigen::RowVector2d(0.5, 0.2));
  NetworkSystem s = p.System();
  s.protocol.protocol = Protocol::kConsensus;
  s.linear = &net;
  const NetworkTrajectory tr = SimulateNetwork(EveryStep(), s, p.x0);
  ASSERT_FALSE(tr.diverged) << tr.message;
  ExpectRecordsMatchStates(tr, p.r, false, 0.0);
}

TEST(NetworkRecords, GeneralTrackingWithIntegralActionRecordsEqualTheirDefinitions) {
  // Integral action adds a third value per agent, which the records skip.
  const RecordedPopulation p;
  NetworkSystem s = p.System();
  s.protocol.protocol = Protocol::kTracking;
  s.protocol.reference = 1.0;
  s.protocol.integral = true;
  s.controlled = {0};
  s.pinning = Eigen::VectorXd::Zero(kAgents);
  s.pinning[0] = 1.0;
  s.design.K.assign(static_cast<size_t>(kAgents), Eigen::RowVector2d(0.5, 0.2));
  s.design.integral_gain = Eigen::VectorXd::Constant(kAgents, 0.1);
  for (const Eigen::Matrix2d& a : p.A) {
    s.f.push_back([a, b = Eigen::Vector2d(p.pop.B)](const double* x, const double* u, double* dx) {
      Eigen::Map<Eigen::Vector2d> out(dx);
      out = a * Eigen::Map<const Eigen::Vector2d>(x) + b * u[0];
    });
  }
  const NetworkTrajectory tr = SimulateNetwork(EveryStep(), s, p.x0);
  ASSERT_FALSE(tr.diverged) << tr.message;
  ExpectRecordsMatchStates(tr, p.r, true, 1.0);
}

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

}  // namespace
}  // namespace mfdc
