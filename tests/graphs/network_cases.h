#pragma once
// Closed-loop networks of oscillators shared by the tests of graphs/linear_network.h and
// graphs/network_simulation.h: a seeded population, its agents, the system the simulator takes, a
// leader-tracking case on both paths, and the exact control effort by Van Loan's exponential.

#include <Eigen/Core>
#include <unsupported/Eigen/MatrixFunctions>
#include <cmath>
#include <string>
#include <vector>

#include "core/scenario.h"
#include "graphs/consensus_design.h"
#include "graphs/graph_generators.h"
#include "graphs/linear_network.h"
#include "graphs/network_simulation.h"

namespace mfdc::test {

inline AgentPopulation Oscillators(Eigen::Index N, double spread, std::uint64_t seed = 3) {
  AgentPopulation pop;
  pop.count = N;
  pop.A = (Eigen::Matrix2d() << -0.1, 2, -2, -0.1).finished();
  pop.B = Eigen::Vector2d(1, 0);
  pop.spread = spread;
  pop.seed = seed;
  return pop;
}

inline std::vector<LinearAgent> Agents(const AgentPopulation& pop, Eigen::VectorXd* x0) {
  std::vector<LinearAgent> agents;
  x0->resize(2 * pop.count);
  for (Eigen::Index i = 0; i < pop.count; ++i) {
    Eigen::Matrix<double, 2, 2, Eigen::RowMajor> A;
    pop.Draw(i, A.data(), x0->data() + 2 * i);
    agents.push_back({A, pop.B});
  }
  return agents;
}

inline NetworkSystem System(const Graph& g, const LinearNetwork& net, const ProtocolOptions& protocol, const Eigen::VectorXd& pinning) {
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
inline double ExactEffort(const LinearNetwork& net, const Eigen::VectorXd& x0, double T) {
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

}  // namespace mfdc::test
