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

namespace mfdc {
namespace {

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

}  // namespace
}  // namespace mfdc
