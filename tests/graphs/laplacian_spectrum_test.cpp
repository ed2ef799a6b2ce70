#include "graphs/laplacian_spectrum.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <numbers>
#include <string>

#include "core/error.h"
#include "graphs/graph_generators.h"
#include "graphs/graph_spec.h"
#include "graphs/laplacian_operator.h"

namespace mfdc {
namespace {

constexpr double kPi = std::numbers::pi;

LaplacianSpectrumOptions Dense() { return {}; }
LaplacianSpectrumOptions Sparse() {
  LaplacianSpectrumOptions o;
  o.dense_max_nodes = 0;  // Lanczos at every size
  return o;
}

template <typename Error, typename F>
std::string ErrorMessage(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected the error";
  return {};
}

// lambda_2 of the standard shapes against closed forms, by both methods.
class ClosedForms : public ::testing::TestWithParam<bool> {
 protected:
  LaplacianSpectrumOptions options() const { return GetParam() ? Sparse() : Dense(); }
  SpectrumMethod method() const {
    return GetParam() ? SpectrumMethod::kLanczos : SpectrumMethod::kDenseSymmetric;
  }
};

TEST_P(ClosedForms, Path) {
  const Eigen::Index n = 60;
  const LaplacianSpectrum s = ComputeLaplacianSpectrum(PathGraph(n), options());
  EXPECT_EQ(s.method, method());
  EXPECT_NEAR(s.lambda_2, 2 - 2 * std::cos(kPi / n), 1e-12);
  EXPECT_NEAR(s.lambda_max, 2 - 2 * std::cos(kPi * (n - 1) / n), 1e-11);
}

TEST_P(ClosedForms, Ring) {
  const Eigen::Index n = 75;
  const LaplacianSpectrum s = ComputeLaplacianSpectrum(RingGraph(n), options());
  EXPECT_NEAR(s.lambda_2, 2 - 2 * std::cos(2 * kPi / n), 1e-12);
  EXPECT_NEAR(s.lambda_max, 2 - 2 * std::cos(2 * kPi * 37 / n),
              1e-11);  // largest at k = (n - 1) / 2
}

TEST_P(ClosedForms, Complete) {
  const Eigen::Index n = 30;
  const LaplacianSpectrum s = ComputeLaplacianSpectrum(CompleteGraph(n), options());
  EXPECT_NEAR(s.lambda_2, static_cast<double>(n), 1e-10);
  EXPECT_NEAR(s.lambda_max, static_cast<double>(n), 1e-10);
}

TEST_P(ClosedForms, Star) {
  const Eigen::Index n = 25;
  const LaplacianSpectrum s = ComputeLaplacianSpectrum(StarGraph(n), options());
  EXPECT_NEAR(s.lambda_2, 1.0, 1e-10);
  EXPECT_NEAR(s.lambda_max, static_cast<double>(n), 1e-10);
}

TEST_P(ClosedForms, Grid) {
  // L of the R x C grid is the Kronecker sum of the paths' Laplacians.
  for (auto [r, c] : {std::pair<Eigen::Index, Eigen::Index>{7, 11}, {9, 4}}) {
    const LaplacianSpectrum s = ComputeLaplacianSpectrum(GridGraph(r, c), options());
    EXPECT_NEAR(s.lambda_2, std::min(2 - 2 * std::cos(kPi / r), 2 - 2 * std::cos(kPi / c)), 1e-12);
    EXPECT_NEAR(s.lambda_max,
                (2 - 2 * std::cos(kPi * (r - 1) / r)) + (2 - 2 * std::cos(kPi * (c - 1) / c)),
                1e-11);
  }
}

INSTANTIATE_TEST_SUITE_P(DenseAndLanczos, ClosedForms, ::testing::Bool(),
                         [](const auto& info) { return info.param ? "Lanczos" : "Dense"; });

TEST(LaplacianSpectrum, DenseAndLanczosAgreeOnWattsStrogatz) {
  const Graph g = WattsStrogatzGraph(1000, 6, 0.1, 3);
  const LaplacianSpectrum dense = ComputeLaplacianSpectrum(g, Dense());
  const LaplacianSpectrum sparse = ComputeLaplacianSpectrum(g, Sparse());
  ASSERT_EQ(dense.method, SpectrumMethod::kDenseSymmetric);
  ASSERT_EQ(sparse.method, SpectrumMethod::kLanczos);
  EXPECT_NEAR(sparse.lambda_2, dense.lambda_2, 1e-8 * dense.lambda_2);
  EXPECT_NEAR(sparse.lambda_max, dense.lambda_max, 1e-8 * dense.lambda_max);
  EXPECT_GT(sparse.lanczos_operations, 0);
  EXPECT_EQ(dense.eigenvalues.size(), 1000);
  EXPECT_EQ(sparse.eigenvalues.size(), 0);
}

TEST(LaplacianSpectrum, UndirectedConsensusQuantities) {
  const Eigen::Index n = 49;
  for (const LaplacianSpectrumOptions& o : {Dense(), Sparse()}) {
    const LaplacianSpectrum s = ComputeLaplacianSpectrum(WattsStrogatzGraph(n, 4, 0.3, 8), o);
    EXPECT_EQ(s.beta, s.lambda_2);
    EXPECT_NEAR(s.r.sum(), 1.0, 1e-14);
    EXPECT_NEAR(s.r.maxCoeff(), 1.0 / n, 1e-16);
    EXPECT_NEAR(s.r_norm, 1 / std::sqrt(static_cast<double>(n)), 1e-15);
    EXPECT_EQ(s.sing_T, 1.0);
    EXPECT_EQ(s.sing_T_inv, 1.0);
    EXPECT_NEAR(s.eta_0, 2 * std::sqrt(static_cast<double>(n)), 1e-12);
    EXPECT_TRUE(s.symmetric);
  }
}

TEST(LaplacianSpectrum, DenseEigenvaluesMatchTheLaplacian) {
  // Weighted graph: the dense eigenvalues must be those of L (trace and sum of squares check).
  const Graph g =
      Graph::FromEdges(4, {{0, 1, 2.0}, {1, 2, 0.5}, {2, 3, 1.5}, {3, 0, 1.0}, {0, 2, 3.0}}, false);
  const LaplacianSpectrum s = ComputeLaplacianSpectrum(g);
  const Eigen::MatrixXd l(g.Laplacian());
  EXPECT_NEAR(s.eigenvalues.real().sum(), l.trace(), 1e-12);
  EXPECT_NEAR(s.eigenvalues.real().squaredNorm(), (l * l).trace(), 1e-10);
  EXPECT_NEAR(s.eigenvalues[0].real(), 0.0, 1e-12);
  EXPECT_EQ(s.lambda_2, s.eigenvalues[1].real());
}

TEST(LaplacianSpectrum, DisconnectedGraphRefused) {
  // Two rings side by side.
  std::vector<Edge> edges;
  for (Eigen::Index i = 0; i < 5; ++i) edges.push_back({i, (i + 1) % 5, 1.0});
  for (Eigen::Index i = 0; i < 4; ++i) edges.push_back({5 + i, 5 + (i + 1) % 4, 1.0});
  const Graph g = Graph::FromEdges(9, edges, false);
  for (const LaplacianSpectrumOptions& o : {Dense(), Sparse()}) {
    const std::string msg = ErrorMessage<InputError>([&] { ComputeLaplacianSpectrum(g, o); });
    EXPECT_NE(msg.find("graph is disconnected (lambda_2 = 0): consensus is impossible"),
              std::string::npos)
        << msg;
    EXPECT_NE(msg.find("components: 2 (sizes 5, 4)"), std::string::npos) << msg;
  }
  EXPECT_THROW(AlgebraicConnectivity(g), InputError);
}

TEST(LaplacianSpectrum, NumericallyDisconnectedGraphRefused) {
  // Two complete graphs joined by one edge of weight 1e-14: connected, but lambda_2 ~ 1e-15.
  std::vector<Edge> edges = CompleteGraph(5).Edges();
  for (const Edge& e : CompleteGraph(5).Edges()) edges.push_back({e.from + 5, e.to + 5, 1.0});
  edges.push_back({0, 5, 1e-14});
  const Graph g = Graph::FromEdges(10, edges, false);
  ASSERT_TRUE(g.IsConnected());
  const std::string msg = ErrorMessage<NumericalError>([&] { ComputeLaplacianSpectrum(g); });
  EXPECT_NE(msg.find("numerically disconnected"), std::string::npos) << msg;
}

TEST(LaplacianSpectrum, DirectedRingIsNormal) {
  // L = I - P with P the cyclic shift: eigenvalues 1 - exp(2 pi i k / N), unitary (Fourier) T.
  const Eigen::Index n = 12;
  std::vector<Edge> edges;
  for (Eigen::Index i = 0; i < n; ++i) edges.push_back({i, (i + 1) % n, 1.0});
  const Graph g = Graph::FromEdges(n, edges, true);
  const LaplacianSpectrum s = ComputeLaplacianSpectrum(g);
  EXPECT_EQ(s.method, SpectrumMethod::kDenseGeneral);
  EXPECT_FALSE(s.symmetric);
  EXPECT_NEAR((s.r - Eigen::VectorXd::Constant(n, 1.0 / n)).cwiseAbs().maxCoeff(), 0.0, 1e-12);
  EXPECT_NEAR(s.beta, 1 - std::cos(2 * kPi / n), 1e-12);
  EXPECT_NEAR(s.lambda_max, 2.0, 1e-12);  // |1 - (-1)| at k = N / 2
  EXPECT_NEAR(s.sing_T * s.sing_T_inv, 1.0, 1e-10);
  EXPECT_NEAR(s.eta_0, 2 * std::sqrt(static_cast<double>(n)), 1e-9);
  // The eigenvalues sum to trace(L) = N and all but one have positive real part.
  EXPECT_NEAR(s.eigenvalues.sum().real(), static_cast<double>(n), 1e-10);
  EXPECT_NEAR(s.eigenvalues.sum().imag(), 0.0, 1e-10);
}

TEST(LaplacianSpectrum, DirectedTwoAgentsClosedForm) {
  // 0 -> 1 with weight w: L = [0 0; -w w], T = [1/sqrt2 0; 1/sqrt2 1] (unit columns),
  // cond(T) = 1 + sqrt2, r = (1, 0), eta_0 = 2 * 2 * (1 + sqrt2) * 1.
  const double w = 2.5;
  const LaplacianSpectrum s = ComputeLaplacianSpectrum(Graph::FromEdges(2, {{0, 1, w}}, true));
  EXPECT_NEAR(s.beta, w, 1e-14);
  EXPECT_NEAR(s.r[0], 1.0, 1e-14);
  EXPECT_NEAR(s.r[1], 0.0, 1e-14);
  EXPECT_NEAR(s.sing_T, std::sqrt(1 + 1 / std::sqrt(2.0)), 1e-12);
  EXPECT_NEAR(s.sing_T_inv, 1 / std::sqrt(1 - 1 / std::sqrt(2.0)), 1e-12);
  EXPECT_NEAR(s.eta_0, 4 * (1 + std::sqrt(2.0)), 1e-11);
}

TEST(LaplacianSpectrum, DirectedLeftEigenvectorClosedForm) {
  // Agents 0 and 1 hear each other (a_01 = 2, a_10 = 1); agent 2 hears 0 (a_20 = 1).
  // L = [2 -2 0; -1 1 0; -1 0 1]: eigenvalues 0, 1, 3; r^T L = 0 gives r = (1/3, 2/3, 0).
  const Graph g = Graph::FromEdges(3, {{1, 0, 2.0}, {0, 1, 1.0}, {0, 2, 1.0}}, true);
  const LaplacianSpectrum s = ComputeLaplacianSpectrum(g);
  EXPECT_NEAR(s.r[0], 1.0 / 3, 1e-13);
  EXPECT_NEAR(s.r[1], 2.0 / 3, 1e-13);
  EXPECT_NEAR(s.r[2], 0.0, 1e-13);
  EXPECT_NEAR(s.beta, 1.0, 1e-13);
  EXPECT_NEAR(s.lambda_max, 3.0, 1e-13);
  const Eigen::MatrixXd l(g.Laplacian());
  EXPECT_NEAR((s.r.transpose() * l).norm(), 0.0, 1e-13);
  EXPECT_NEAR(s.eta_0, 2 * 3 * s.sing_T * s.sing_T_inv * std::sqrt(5.0) / 3, 1e-12);
}

TEST(LaplacianSpectrum, DirectedSymmetricWeightsUseSymmetricPath) {
  const Graph g =
      Graph::FromEdges(4, {{0, 1, 1}, {1, 0, 1}, {1, 2, 1}, {2, 1, 1}, {2, 3, 1}, {3, 2, 1}}, true);
  const LaplacianSpectrum s = ComputeLaplacianSpectrum(g);
  EXPECT_TRUE(s.directed);
  EXPECT_TRUE(s.symmetric);
  EXPECT_NEAR(s.lambda_2, 2 - 2 * std::cos(kPi / 4), 1e-13);
  EXPECT_NEAR(s.eta_0, 4.0, 1e-13);
}

TEST(LaplacianSpectrum, DefectiveDirectedLaplacianRefused) {
  // 0 -> 1 -> 2: L = [0 0 0; -1 1 0; 0 -1 1] has eigenvalue 1 twice with one eigenvector.
  const Graph g = Graph::FromEdges(3, {{0, 1, 1}, {1, 2, 1}}, true);
  ASSERT_TRUE(g.IsConnected());
  const std::string msg = ErrorMessage<NumericalError>([&] { ComputeLaplacianSpectrum(g); });
  EXPECT_NE(msg.find("not diagonalizable"), std::string::npos) << msg;
  // Distinct weights make the same chain diagonalizable (eigenvalues 0, 1, 2).
  EXPECT_NO_THROW(ComputeLaplacianSpectrum(Graph::FromEdges(3, {{0, 1, 1}, {1, 2, 2}}, true)));
}

TEST(LaplacianSpectrum, DirectedWithoutSpanningTreeRefused) {
  const Graph g = Graph::FromEdges(3, {{0, 1, 1}, {2, 1, 1}}, true);
  const std::string msg = ErrorMessage<InputError>([&] { ComputeLaplacianSpectrum(g); });
  EXPECT_NE(msg.find("graph is disconnected"), std::string::npos) << msg;
  EXPECT_NE(msg.find("components: 2 root groups"), std::string::npos) << msg;
}

TEST(LaplacianSpectrum, LargeDirectedGraphRefusedClearly) {
  std::vector<Edge> edges;
  for (Eigen::Index i = 0; i < 50; ++i) edges.push_back({i, (i + 1) % 50, 1.0});
  LaplacianSpectrumOptions o;
  o.directed_max_nodes = 40;
  const std::string msg = ErrorMessage<InputError>(
      [&] { ComputeLaplacianSpectrum(Graph::FromEdges(50, edges, true), o); });
  EXPECT_NE(msg.find("directed_max_nodes = 40"), std::string::npos) << msg;
}

TEST(LaplacianSpectrum, TooFewAgentsAndBadOptions) {
  EXPECT_THROW(ComputeLaplacianSpectrum(PathGraph(1)), InputError);
  LaplacianSpectrumOptions o;
  o.lanczos_tolerance = 0;
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("lanczos_tolerance = 0"), std::string::npos) << error;
  EXPECT_THROW(ComputeLaplacianSpectrum(PathGraph(5), o), InputError);
  EXPECT_TRUE(LaplacianSpectrumOptions().IsValid(&error));
}

TEST(LaplacianSpectrum, AlgebraicConnectivityMatchesSpectrum) {
  const Graph g = BarabasiAlbertGraph(300, 2, 4);
  EXPECT_EQ(AlgebraicConnectivity(g), ComputeLaplacianSpectrum(g).lambda_2);
  EXPECT_THROW(AlgebraicConnectivity(Graph::FromEdges(2, {{0, 1, 1}}, true)), InputError);
}

// Path with the leader pinned at agent 0: L + e_0 e_0^T is the Dirichlet-Neumann path, whose
// eigenvalues are 2 - 2 cos((2j - 1) pi / (2N + 1)), j = 1..N.
TEST(PinnedSpectrum, PathWithLeaderAtOneEnd) {
  const Eigen::Index n = 40;
  const Graph g = PathGraph(n);
  const Eigen::VectorXd a0 = LeaderPinning(n, {0});
  const double expected = 2 - 2 * std::cos(kPi / (2 * n + 1));
  for (const LaplacianSpectrumOptions& o : {Dense(), Sparse()}) {
    const LaplacianSpectrum s = ComputeLaplacianSpectrum(g, a0, o);
    EXPECT_TRUE(s.has_pinning);
    EXPECT_NEAR(s.pinned_min_eigenvalue, expected, 1e-12);
    EXPECT_NEAR(SmallestPinnedEigenvalue(g, a0, o), expected, 1e-12);
  }
  const LaplacianSpectrum dense = ComputeLaplacianSpectrum(g, a0);
  for (Eigen::Index j = 1; j <= n; ++j) {
    EXPECT_NEAR(dense.pinned_eigenvalues[j - 1].real(),
                2 - 2 * std::cos((2 * j - 1) * kPi / (2 * n + 1)), 1e-12);
  }
}

TEST(PinnedSpectrum, PinningChecks) {
  const Graph g = RingGraph(6);
  const std::string zeros =
      ErrorMessage<InputError>([&] { ComputeLaplacianSpectrum(g, Eigen::VectorXd::Zero(6)); });
  EXPECT_NE(zeros.find("all zeros"), std::string::npos) << zeros;
  EXPECT_THROW(ComputeLaplacianSpectrum(g, Eigen::VectorXd::Ones(5)), InputError);
  EXPECT_THROW(SmallestPinnedEigenvalue(g, -Eigen::VectorXd::Ones(6)), InputError);
  // Directed chain 0 -> 1 -> 2 with the leader at 2 reaches no one else.
  const Graph chain = Graph::FromEdges(3, {{0, 1, 1}, {1, 2, 1}}, true);
  const std::string unreached =
      ErrorMessage<InputError>([&] { SmallestPinnedEigenvalue(chain, LeaderPinning(3, {2})); });
  EXPECT_NE(unreached.find("reaches only 1 of 3"), std::string::npos) << unreached;
}

TEST(PinnedSpectrum, DefectiveLaplacianStillGivesTrackingEigenvalue) {
  // Chain 0 -> 1 -> 2 with the leader at 0: L + diag(1, 0, 0) is lower triangular with unit
  // diagonal (a 3 x 3 Jordan block), so every eigenvalue is 1 (computed to ~eps^(1/3)).
  const Graph chain = Graph::FromEdges(3, {{0, 1, 1}, {1, 2, 1}}, true);
  EXPECT_NEAR(SmallestPinnedEigenvalue(chain, LeaderPinning(3, {0})), 1.0, 1e-4);
}

TEST(LaplacianSpectrum, OneAgentCanTrackButNotReachConsensus) {
  // One agent pinned to the leader: L = 0, L + diag(a_0) = a_0. Consensus needs two agents.
  const Graph one = PathGraph(1);
  const LaplacianSpectrum s = ComputeLaplacianSpectrum(one, Eigen::VectorXd::Constant(1, 2.5));
  EXPECT_EQ(s.num_nodes, 1);
  EXPECT_DOUBLE_EQ(s.pinned_min_eigenvalue, 2.5);
  EXPECT_DOUBLE_EQ(s.r[0], 1.0);
  try {
    ComputeLaplacianSpectrum(one);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "consensus needs at least 2 agents (N = 1)");
  }
}

}  // namespace
}  // namespace mfdc

namespace mfdc {
namespace {

// Paths and ring lattices above dense_max_nodes: lambda_3 / lambda_2 ~ 4 with lambda_2 ~ 1e-6 of
// lambda_max, where plain Lanczos stalled; shift-invert (grounded Laplacian, sparse Cholesky) gets
// lambda_2 against the closed forms.
TEST(LaplacianSpectrum, ShiftInvertLambda2OfLongPath) {
  const Eigen::Index n = 3000;
  const LaplacianSpectrum s = ComputeLaplacianSpectrum(PathGraph(n));
  ASSERT_EQ(s.method, SpectrumMethod::kLanczos);
  const double exact = 2 - 2 * std::cos(std::numbers::pi / static_cast<double>(n));
  EXPECT_NEAR(s.lambda_2, exact, 1e-10 * exact) << s.message;
  EXPECT_NEAR(s.lambda_max, 2 - 2 * std::cos(std::numbers::pi * static_cast<double>(n - 1) / static_cast<double>(n)),
              1e-9);
}

TEST(LaplacianSpectrum, ShiftInvertLambda2OfRingLattice) {
  const Eigen::Index n = 10000;
  const Graph g = MakeGraph("ws:k=6,p=0", n, 1);
  const LaplacianSpectrum s = ComputeLaplacianSpectrum(g);
  ASSERT_EQ(s.method, SpectrumMethod::kLanczos);
  double exact = 0;  // sum_{j=1..k/2} 2 (1 - cos(2 pi j / n))
  for (int j = 1; j <= 3; ++j) exact += 2 * (1 - std::cos(2 * std::numbers::pi * j / static_cast<double>(n)));
  EXPECT_NEAR(s.lambda_2, exact, 1e-10 * exact) << s.message;
}

// A ring's top end is as clustered as its bottom: Lanczos stalls at a residual of about 1e-2 on
// lambda_max = 4 for 3,000 agents. Gershgorin's bound 2 max d_i = 4 meets the largest Ritz value,
// so lambda_max is known to 1e-4 all the same.
TEST(LaplacianSpectrum, RingLambdaMaxBracketedByGershgorin) {
  const Eigen::Index n = 3000;
  const LaplacianSpectrum s = ComputeLaplacianSpectrum(MakeGraph("ring", n, 1));
  ASSERT_EQ(s.method, SpectrumMethod::kLanczos);
  EXPECT_LE(s.lambda_max, 4.0);
  EXPECT_NEAR(s.lambda_max, 4.0, 4e-4) << s.message;
  const double exact_2 = 2 - 2 * std::cos(2 * std::numbers::pi / static_cast<double>(n));
  EXPECT_NEAR(s.lambda_2, exact_2, 1e-10 * exact_2) << s.message;
}

TEST(LaplacianSpectrum, ShiftInvertPinnedPath) {
  // L + e_1 e_1^T of a path (leader pinned to the first agent): eigenvalues 2 - 2 cos((2j - 1) pi / (2n + 1)).
  const Eigen::Index n = 3000;
  const Eigen::VectorXd a0 = LeaderPinning(n, {0}, 1.0);
  const double value = SmallestPinnedEigenvalue(PathGraph(n), a0);
  const double exact = 2 - 2 * std::cos(std::numbers::pi / static_cast<double>(2 * n + 1));
  EXPECT_NEAR(value, exact, 1e-9 * exact);  // 3e-10 relative, 8e-17 absolute (rounding: eps ||M|| = 9e-16)
}

TEST(LaplacianSpectrum, NonConvergenceAdviceNamesNoLibraryField) {
  LaplacianSpectrumOptions o;
  o.dense_max_nodes = 0;
  o.lanczos_max_iterations = 3;
  const std::string message = ErrorMessage<NumericalError>([&] { ComputeLaplacianSpectrum(PathGraph(400), o); });
  EXPECT_NE(message.find("not converged"), std::string::npos) << message;
  EXPECT_EQ(message.find("lanczos_max_iterations"), std::string::npos) << message;
  EXPECT_EQ(message.find("lanczos_tolerance"), std::string::npos) << message;
}

}  // namespace
}  // namespace mfdc
