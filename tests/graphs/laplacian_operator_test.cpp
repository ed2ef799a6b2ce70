// The two forms of M = L + diag(a_0) (graphs/laplacian_operator.h), matrix-free from the graph
// (by rows, and through the near/far layout from kNearFarMinAgents agents on) and stored, against
// the assembled sparse matrix.
#include "graphs/laplacian_operator.h"

#include <gtest/gtest.h>

#include <Eigen/SparseCore>

#include "graphs/graph_generators.h"
#include "graphs/graph.h"

namespace mfdc {
namespace {

TEST(LaplacianOperator, MatrixFreeAndStoredAgree) {
  const Graph g = WattsStrogatzGraph(500, 6, 0.2, 2);
  const Eigen::VectorXd a0 = LeaderPinning(500, {3, 77}, 0.5);
  Eigen::SparseMatrix<double> m = g.Laplacian();
  for (Eigen::Index i = 0; i < 500; ++i) m.coeffRef(i, i) += a0[i];
  const LaplacianOperator matrix_free(g, a0);
  const LaplacianOperator stored{Eigen::SparseMatrix<double, Eigen::RowMajor>(m)};
  const Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(500, -1.0, 2.0).array().sin();
  Eigen::VectorXd y_free(500), y_stored(500);
  matrix_free.perform_op(x.data(), y_free.data());
  stored.perform_op(x.data(), y_stored.data());
  const Eigen::VectorXd expected = m * x;
  EXPECT_LE((y_free - expected).cwiseAbs().maxCoeff(), 1e-13);
  EXPECT_LE((y_stored - expected).cwiseAbs().maxCoeff(), 1e-13);
  EXPECT_EQ(matrix_free.rows(), 500);
  // Gershgorin: max_i (d_i + a0_i) + sum_j a_ij.
  EXPECT_DOUBLE_EQ(matrix_free.GershgorinBound(), (2 * g.InDegrees() + a0).maxCoeff());
  EXPECT_DOUBLE_EQ(stored.GershgorinBound(), matrix_free.GershgorinBound());
}

// The matrix-free Laplacian with a leader's pinning through the layout against the stored
// L + diag(a_0), on a small world and on a graph that is nearly all far.
TEST(LaplacianOperator, NearFarProductEqualsTheStoredLaplacian) {
  // 200,003 agents: the last block ends in fewer than eight agents, taken one by one.
  for (const Graph& g : {WattsStrogatzGraph(200003, 6, 0.1, 5), ErdosRenyiGraph(100000, 6e-5, 8)}) {
    const Eigen::Index N = g.num_nodes();
    Eigen::VectorXd pinning = Eigen::VectorXd::Zero(N);
    pinning[7] = 2.5;
    pinning[N - 3] = 1.0;
    const LaplacianOperator matrix_free(g, pinning);
    ASSERT_TRUE(matrix_free.near_far());
    Eigen::SparseMatrix<double, Eigen::RowMajor> M = g.Laplacian();
    for (Eigen::Index i : {Eigen::Index{7}, N - 3}) M.coeffRef(i, i) += pinning[i];
    const LaplacianOperator stored(M);
    ASSERT_FALSE(stored.near_far());
    Eigen::VectorXd x = Eigen::VectorXd::Random(N), y_free(N), y_stored(N);
    matrix_free.perform_op(x.data(), y_free.data());
    stored.perform_op(x.data(), y_stored.data());
    EXPECT_LT((y_free - y_stored).lpNorm<Eigen::Infinity>(), 1e-13 * y_stored.lpNorm<Eigen::Infinity>());
  }
}

}  // namespace
}  // namespace mfdc
