// The external excitation of the network simulator: with e_i(t) added to every agent's input,
// SimulateNetwork (compact linear path and general per-agent path, RK4) equals an independent
// dense RK4 simulation of dx = A_cl x + B_blk e(t) built here from the graph's Laplacian, and
// Dormand-Prince agrees with a fine RK4 to its tolerance (both check the stage times).
#include <gtest/gtest.h>

#include <cmath>

#include "core/excitation.h"
#include "graphs/consensus_design.h"
#include "graphs/graph.h"
#include "graphs/linear_network.h"
#include "graphs/network_simulation.h"

namespace mfdc {
namespace {

struct ExcitedCase {
  Graph graph;
  std::vector<LinearAgent> agents;
  GainDesign design;
  ProtocolOptions protocol;
  MultisineExcitation excitation;
  Eigen::VectorXd x0;
  int n = 0, k = 0;
};

// N agents on a ring with n states and k inputs, heterogeneous A_i; weighted edges and per-agent
// Riccati gains, or (plain) unit weights and one given gain: the linear network's fastest kernel.
ExcitedCase MakeCase(int N, int n, int k, bool plain = false) {
  ExcitedCase c;
  c.n = n;
  c.k = k;
  std::vector<Edge> edges;
  for (int i = 0; i < N; ++i) edges.push_back({i, (i + 1) % N, plain ? 1.0 : 1.0 + 0.25 * i});
  c.graph = Graph::FromEdges(N, edges, /*directed=*/false);
  c.x0.resize(N * n);
  for (int i = 0; i < N; ++i) {
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
    for (int r = 0; r < n; ++r) {
      A(r, r) = -0.1 - 0.05 * i;
      if (r + 1 < n) {
        A(r, r + 1) = 2.0 + 0.2 * i;
        A(r + 1, r) = -2.0 + 0.1 * r;
      }
    }
    Eigen::MatrixXd B = Eigen::MatrixXd::Zero(n, k);
    for (int q = 0; q < k; ++q) B(q, q) = 1.0 + 0.1 * q;
    c.agents.push_back({A, B});
    for (int r = 0; r < n; ++r) c.x0[i * n + r] = std::cos(1.0 + i + 2.0 * r);
  }
  c.protocol.protocol = Protocol::kConsensus;
  GainDesignOptions go;
  if (plain) {
    go.method = GainDesignMethod::kGiven;
    go.given_gain = Eigen::VectorXd::LinSpaced(n * k, 0.6, 0.2);
  }
  c.design = DesignGains(go, c.protocol, c.graph, Eigen::VectorXd::Zero(N), c.agents,
                         std::vector<std::string>(static_cast<size_t>(N), "a"));
  c.excitation.amplitude = 0.8;
  c.excitation.components = 6;
  c.excitation.seed = 11;
  return c;
}

NetworkSystem CompactSystem(const ExcitedCase& c, const LinearNetwork& net) {
  NetworkSystem s;
  const Eigen::Index N = c.graph.num_nodes();
  s.graph = &c.graph;
  s.pinning = Eigen::VectorXd::Zero(N);
  s.r = Eigen::VectorXd::Constant(N, 1.0 / static_cast<double>(N));
  s.n = c.n;
  s.k = c.k;
  s.design = c.design;
  s.protocol = c.protocol;
  s.controlled = ControlledStates(c.agents[0].B);
  s.linear = &net;
  s.excitation = c.excitation;
  return s;
}

NetworkSystem GeneralSystem(const ExcitedCase& c, const LinearNetwork& net) {
  NetworkSystem s = CompactSystem(c, net);
  s.linear = nullptr;
  for (const auto& a : c.agents) {
    s.f.push_back([A = a.A, B = a.B](const double* x, const double* u, double* dx) {
      Eigen::Map<Eigen::VectorXd>(dx, A.rows()) =
          A * Eigen::Map<const Eigen::VectorXd>(x, A.cols()) + B * Eigen::Map<const Eigen::VectorXd>(u, B.cols());
    });
  }
  return s;
}

// The dense reference: A_cl = blkdiag(A_i) - blkdiag(B_i K_i) (L kron I_n), B_blk = blkdiag(B_i),
// classical RK4 with the excitation evaluated at t, t + h/2, t + h/2, t + h.
Eigen::MatrixXd DenseRk4(const ExcitedCase& c, double t_end, double h, Eigen::Index record_every) {
  const Eigen::Index N = c.graph.num_nodes(), n = c.n, k = c.k;
  const Eigen::MatrixXd L = Eigen::MatrixXd(c.graph.Laplacian());
  Eigen::MatrixXd A_cl = Eigen::MatrixXd::Zero(N * n, N * n), B_blk = Eigen::MatrixXd::Zero(N * n, N * k);
  for (Eigen::Index i = 0; i < N; ++i) {
    const auto& a = c.agents[static_cast<size_t>(i)];
    A_cl.block(i * n, i * n, n, n) += a.A;
    const Eigen::MatrixXd BK = a.B * c.design.K[static_cast<size_t>(i)];
    for (Eigen::Index j = 0; j < N; ++j) A_cl.block(i * n, j * n, n, n) -= L(i, j) * BK;
    B_blk.block(i * n, i * k, n, k) = a.B;
  }
  auto e = [&](double t) {
    Eigen::VectorXd v(N * k);
    for (Eigen::Index i = 0; i < N; ++i)
      for (int r = 0; r < k; ++r) v[i * k + r] = c.excitation.Value(i, r, t);
    return v;
  };
  auto f = [&](double t, const Eigen::VectorXd& x) -> Eigen::VectorXd { return A_cl * x + B_blk * e(t); };
  const auto steps = static_cast<Eigen::Index>(std::llround(t_end / h));
  Eigen::MatrixXd rows(steps / record_every + 1, N * n);
  Eigen::VectorXd x = c.x0;
  rows.row(0) = x.transpose();
  for (Eigen::Index s = 0; s < steps; ++s) {
    const double t = static_cast<double>(s) * h;
    const Eigen::VectorXd k1 = f(t, x), k2 = f(t + h / 2, x + h / 2 * k1), k3 = f(t + h / 2, x + h / 2 * k2),
                          k4 = f(t + h, x + h * k3);
    x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    if ((s + 1) % record_every == 0) rows.row((s + 1) / record_every) = x.transpose();
  }
  return rows;
}

void ExpectMatchesDenseReference(int N, int n, int k, bool plain = false) {
  const ExcitedCase c = MakeCase(N, n, k, plain);
  const LinearNetwork net = ClosedLoopNetwork(c.graph, Eigen::VectorXd::Zero(N), c.agents, c.design, c.protocol);
  NetworkSimulationOptions o;
  o.t_end = 8;
  o.step = 0.01;
  o.record_every = 20;
  const Eigen::MatrixXd reference = DenseRk4(c, o.t_end, o.step, o.record_every);
  const NetworkTrajectory compact = SimulateNetwork(o, CompactSystem(c, net), c.x0);
  const NetworkTrajectory general = SimulateNetwork(o, GeneralSystem(c, net), c.x0);
  ASSERT_FALSE(compact.diverged) << compact.message;
  ASSERT_EQ(compact.x.rows(), reference.rows());
  ASSERT_EQ(general.x.rows(), reference.rows());
  const double scale = reference.cwiseAbs().maxCoeff();
  EXPECT_LT((compact.x - reference).cwiseAbs().maxCoeff(), 1e-10 * scale);
  EXPECT_LT((general.x - reference).cwiseAbs().maxCoeff(), 1e-10 * scale);
  EXPECT_LT((compact.x - general.x).cwiseAbs().maxCoeff(), 1e-12 * scale);
  // The recorded u is the protocol's input alone, -K_i sum_j l_ij x_j, not u + e.
  const Eigen::MatrixXd L = Eigen::MatrixXd(c.graph.Laplacian());
  const Eigen::Index last = reference.rows() - 1;
  for (Eigen::Index i = 0; i < N; ++i) {
    Eigen::VectorXd lx = Eigen::VectorXd::Zero(n);
    for (Eigen::Index j = 0; j < N; ++j) lx += L(i, j) * reference.row(last).segment(j * n, n).transpose();
    const Eigen::VectorXd u = -c.design.K[static_cast<size_t>(i)] * lx;
    for (int r = 0; r < k; ++r) {
      EXPECT_NEAR(compact.u(last, i * k + r), u[r], 1e-9);
      EXPECT_NEAR(general.u(last, i * k + r), u[r], 1e-9);
    }
  }
  // The excitation matters: without it the run is a different one.
  NetworkSystem quiet = CompactSystem(c, net);
  quiet.excitation.amplitude = 0;
  const NetworkTrajectory unexcited = SimulateNetwork(o, quiet, c.x0);
  EXPECT_GT((unexcited.x - reference).cwiseAbs().maxCoeff(), 0.05);
}

TEST(NetworkExcitation, RingOfFourMatchesDenseReference) { ExpectMatchesDenseReference(4, 2, 1); }

TEST(NetworkExcitation, PlainRingMatchesDenseReference) { ExpectMatchesDenseReference(4, 2, 1, /*plain=*/true); }

TEST(NetworkExcitation, SeveralInputsMatchDenseReference) { ExpectMatchesDenseReference(5, 3, 2); }

TEST(NetworkExcitation, DormandPrinceAgreesWithRk4) {
  // A wrong stage time costs dp45 an O(h) error per step: far above these tolerances.
  const ExcitedCase c = MakeCase(4, 2, 1);
  const LinearNetwork net = ClosedLoopNetwork(c.graph, Eigen::VectorXd::Zero(4), c.agents, c.design, c.protocol);
  NetworkSimulationOptions o;
  o.t_end = 6;
  o.step = 2e-3;
  const NetworkTrajectory rk4 = SimulateNetwork(o, CompactSystem(c, net), c.x0);
  o.integrator = Integrator::kDormandPrince45;
  o.rtol = 1e-10;
  o.atol = 1e-12;
  for (const NetworkSystem& s : {CompactSystem(c, net), GeneralSystem(c, net)}) {
    const NetworkTrajectory dp = SimulateNetwork(o, s, c.x0);
    ASSERT_FALSE(dp.diverged) << dp.message;
    EXPECT_DOUBLE_EQ(dp.t[dp.t.size() - 1], 6.0);
    EXPECT_LT((dp.x.bottomRows(1) - rk4.x.bottomRows(1)).cwiseAbs().maxCoeff(), 1e-8);
  }
}

TEST(NetworkExcitation, TaylorRefusesTheTimeDependentInput) {
  // Its series is that of an autonomous system: with e_i(t) it would integrate the wrong one.
  const ExcitedCase c = MakeCase(4, 2, 1);
  const LinearNetwork net = ClosedLoopNetwork(c.graph, Eigen::VectorXd::Zero(4), c.agents, c.design, c.protocol);
  NetworkSimulationOptions o;
  o.t_end = 1;
  o.integrator = Integrator::kTaylor;
  try {
    SimulateNetwork(o, CompactSystem(c, net), c.x0);
    FAIL() << "expected InputError";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("NetworkSimulationOptions::integrator taylor takes no external input (MultisineExcitation::amplitude 0.8"), std::string::npos)
        << e.what();
  }
}

TEST(NetworkExcitation, InvalidExcitationIsRefused) {
  const ExcitedCase c = MakeCase(4, 2, 1);
  const LinearNetwork net = ClosedLoopNetwork(c.graph, Eigen::VectorXd::Zero(4), c.agents, c.design, c.protocol);
  NetworkSystem s = CompactSystem(c, net);
  s.excitation.components = 0;
  NetworkSimulationOptions o;
  o.t_end = 1;
  o.step = 0.1;
  try {
    SimulateNetwork(o, s, c.x0);
    FAIL() << "expected InputError";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("MultisineExcitation::components = 0"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace mfdc
