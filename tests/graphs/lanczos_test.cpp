#include "graphs/lanczos.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>

#include "core/error.h"
#include "graphs/graph_generators.h"
#include "graphs/laplacian_spectrum.h"

namespace mfdc {
namespace {

Eigen::VectorXd DenseEigenvalues(const Eigen::SparseMatrix<double>& m) {
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(Eigen::MatrixXd(m), Eigen::EigenvaluesOnly)
      .eigenvalues();
}

TEST(Lanczos, ExtremesOfWeightedRandomGraphMatchDense) {
  // Random weights so that no closed form or symmetry helps.
  const Graph shape = ErdosRenyiGraph(600, 0.02, 5);
  ASSERT_TRUE(shape.IsConnected());
  std::vector<Edge> edges = shape.Edges();
  for (std::size_t k = 0; k < edges.size(); ++k)
    edges[k].weight = 0.5 + std::fmod(0.618034 * k, 1.0);
  const Graph g = Graph::FromEdges(600, edges, false);
  const Eigen::VectorXd exact = DenseEigenvalues(g.Laplacian());

  LanczosOptions o;
  o.deflate_constant = true;
  const LanczosSummary deflated = LanczosExtremeEigenvalues(LaplacianOperator(g), o);
  ASSERT_EQ(deflated.status, LanczosStatus::kConverged) << deflated.message;
  EXPECT_NEAR(deflated.smallest, exact[1], 1e-9 * exact[1]);
  EXPECT_NEAR(deflated.largest, exact[599], 1e-9 * exact[599]);
  // The residual bound bounds the error (Paige), up to rounding.
  EXPECT_LE(std::abs(deflated.smallest - exact[1]), deflated.smallest_residual + 1e-13);
  EXPECT_LE(std::abs(deflated.largest - exact[599]), deflated.largest_residual + 1e-13);

  // Without deflation the bottom is the Laplacian's eigenvalue 0.
  const LanczosSummary plain = LanczosExtremeEigenvalues(LaplacianOperator(g), LanczosOptions());
  ASSERT_TRUE(plain.termination() == Termination::kSuccess) << plain.message;
  EXPECT_NEAR(plain.smallest, 0.0, 1e-9 * exact[599]);
  EXPECT_NEAR(plain.largest, exact[599], 1e-9 * exact[599]);
}

TEST(Lanczos, StoredOperatorTakesTheSamePath) {
  const Graph g = WattsStrogatzGraph(400, 4, 0.3, 9);
  const Eigen::VectorXd a0 = LeaderPinning(400, {17});
  Eigen::SparseMatrix<double> m = g.Laplacian();
  for (Eigen::Index i = 0; i < 400; ++i) m.coeffRef(i, i) += a0[i];
  const Eigen::VectorXd exact = DenseEigenvalues(m);
  const LanczosSummary free = LanczosExtremeEigenvalues(LaplacianOperator(g, a0));
  const LanczosSummary stored =
      LanczosExtremeEigenvalues(LaplacianOperator(Eigen::SparseMatrix<double, Eigen::RowMajor>(m)));
  ASSERT_TRUE(free.termination() == Termination::kSuccess && stored.termination() == Termination::kSuccess);
  EXPECT_NEAR(free.smallest, exact[0], 1e-9 * exact[0]);
  EXPECT_NEAR(stored.smallest, exact[0], 1e-9 * exact[0]);
  EXPECT_NEAR(free.largest, exact[399], 1e-9 * exact[399]);
}

TEST(Lanczos, InvariantSubspaceOfCompleteAndStarGraphs) {
  // Deflated, K_n has the single eigenvalue n and the star the two eigenvalues 1 and n: the
  // recurrence breaks down after one or two steps with exact Ritz values.
  LanczosOptions o;
  o.deflate_constant = true;
  const LanczosSummary complete =
      LanczosExtremeEigenvalues(LaplacianOperator(CompleteGraph(300)), o);
  EXPECT_EQ(complete.status, LanczosStatus::kInvariantSubspace) << complete.message;
  EXPECT_LE(complete.iterations, 2);
  EXPECT_NEAR(complete.smallest, 300.0, 1e-10);
  EXPECT_NEAR(complete.largest, 300.0, 1e-10);
  const LanczosSummary star = LanczosExtremeEigenvalues(LaplacianOperator(StarGraph(5000)), o);
  EXPECT_EQ(star.status, LanczosStatus::kInvariantSubspace) << star.message;
  EXPECT_NEAR(star.smallest, 1.0, 1e-10);
  EXPECT_NEAR(star.largest, 5000.0, 1e-8);
}

TEST(Lanczos, ReportsNonConvergence) {
  LanczosOptions o;
  o.deflate_constant = true;
  o.max_iterations = 5;
  const LanczosSummary s = LanczosExtremeEigenvalues(LaplacianOperator(PathGraph(500)), o);
  EXPECT_EQ(s.status, LanczosStatus::kMaxIterations);
  EXPECT_NE(s.termination(), Termination::kSuccess);
  EXPECT_EQ(s.iterations, 5);
  EXPECT_NE(s.message.find("not converged"), std::string::npos) << s.message;

  LaplacianSpectrumOptions spectrum;
  spectrum.dense_max_nodes = 0;
  spectrum.lanczos_max_iterations = 5;
  EXPECT_THROW(ComputeLaplacianSpectrum(PathGraph(500), spectrum), NumericalError);
}

TEST(Lanczos, OptionsValidation) {
  std::string error;
  LanczosOptions o;
  EXPECT_TRUE(o.IsValid(&error));
  o.max_iterations = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("max_iterations = 0"), std::string::npos) << error;
}

TEST(PinnedSpectrum, LanczosMatchesDenseOnSmallWorld) {
  const Graph g = WattsStrogatzGraph(800, 6, 0.1, 13);
  const Eigen::VectorXd a0 = LeaderPinning(800, {0, 400}, 2.0);
  LaplacianSpectrumOptions sparse;
  sparse.dense_max_nodes = 0;
  const double dense_value = SmallestPinnedEigenvalue(g, a0);
  const double lanczos_value = SmallestPinnedEigenvalue(g, a0, sparse);
  EXPECT_GT(dense_value, 0.0);
  EXPECT_NEAR(lanczos_value, dense_value, 1e-8 * dense_value);
}

}  // namespace
}  // namespace mfdc
