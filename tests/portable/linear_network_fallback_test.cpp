// The near/far kernel (graphs/internal/linear_network_kernels.h) built on core/simd.h's portable
// fallback, plain arrays and loops (this target defines MFDC_NO_VECTOR_EXTENSIONS), against the
// library's build of the same kernel on the compiler's vector extensions: the same arithmetic lane
// by lane, so the derivatives and efforts must agree to rounding (in practice bit for bit), on a
// ring lattice (the eight-agent groups), a grid (the four-agent groups) and a small world (far
// values too).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/integrators.h"
#include "core/scenario.h"
#include "core/simd.h"
#include "graphs/graph_generators.h"
#include "graphs/internal/linear_network_kernels.h"
#include "graphs/linear_network.h"

static_assert(MFDC_VECTOR_EXTENSIONS == 0, "this test is the portable build of the kernel");

namespace mfdc {
namespace {

double MaxAbs(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

TEST(PortableKernel, AgreesWithTheVectorBuildOnRingLatticeGridAndSmallWorld) {
  struct Case {
    const char* name;
    Graph g;
  };
  for (const Case& c : {Case{"ring lattice", WattsStrogatzGraph(20003, 6, 0.0, 1)},
                        Case{"grid", GridGraph(150, 200)},
                        Case{"small world", WattsStrogatzGraph(30001, 6, 0.1, 3)}}) {
    SCOPED_TRACE(c.name);
    const Graph& g = c.g;
    const std::int64_t N = g.num_nodes();
    LinearNetwork net(g, 2, 1, g.InDegrees(), NeighbourLayout::kNearFar);
    AgentPopulation pop;
    pop.count = N;
    pop.A = (Eigen::Matrix2d() << -0.1, 2, -2, -0.1).finished();
    pop.B = Eigen::Vector2d(1, 0.3);
    pop.spread = 0.3;
    std::vector<double> x(static_cast<size_t>(2 * N));
    for (std::int64_t i = 0; i < N; ++i) pop.Draw(i, net.A().data() + 4 * i, x.data() + 2 * i);
    net.SetInputMatrix(pop.B);
    net.SetGain(Eigen::RowVector2d(0.5, 0.2));
    ASSERT_TRUE(net.near_far());
    std::vector<double> far(static_cast<size_t>(net.far_values()));
    net.PrepareEvaluation(x.data(), far.data());

    std::vector<double> vector_dx(x.size()), scalar_op_dx(x.size()), lanes_op_dx(x.size());
    double vector_effort = 0, scalar_op_effort = 0, lanes_op_effort = 0;
    for (std::int64_t begin = 0; begin < N; begin += net.block()) {
      const std::int64_t end = std::min(N, begin + net.block());
      // The library's build (graphs/linear_network.cpp, vector extensions).
      vector_effort += net.EvaluateBlock(x.data(), far.data(), begin, end, vector_dx.data() + 2 * begin);
      // This translation unit's: an op taking one value, and one taking eight (StageLanes).
      double* out = scalar_op_dx.data();
      scalar_op_effort += net.EvaluateNearFarBlockWith(x.data(), far.data(), begin, end,
                                                       [out](std::int64_t p, double f) { out[p] = f; }).effort;
      double* lanes_out = lanes_op_dx.data();
      lanes_op_effort += net.EvaluateNearFarBlockWith(x.data(), far.data(), begin, end,
                                                      [lanes_out](std::int64_t p, auto f) { StoreLanes(lanes_out + p, f); })
                             .effort;
    }
    const double scale = MaxAbs(vector_dx);
    ASSERT_GT(scale, 0.1);
    double worst = 0, worst_lanes = 0;
    for (size_t p = 0; p < x.size(); ++p) {
      worst = std::max(worst, std::abs(vector_dx[p] - scalar_op_dx[p]));
      worst_lanes = std::max(worst_lanes, std::abs(vector_dx[p] - lanes_op_dx[p]));
    }
    EXPECT_LE(worst, 1e-15 * scale);
    EXPECT_LE(worst_lanes, 1e-15 * scale);
    EXPECT_NEAR(scalar_op_effort, vector_effort, 1e-15 * vector_effort);
    EXPECT_NEAR(lanes_op_effort, vector_effort, 1e-15 * vector_effort);

    // Against the row kernel (the graph read by compressed rows, no near/far values): the same
    // f, its sums in another order.
    LinearNetwork by_rows(g, 2, 1, g.InDegrees(), NeighbourLayout::kRows);
    std::copy(net.A().data(), net.A().data() + 4 * N, by_rows.A().data());
    by_rows.SetInputMatrix(pop.B);
    by_rows.SetGain(Eigen::RowVector2d(0.5, 0.2));
    std::vector<double> rows_dx(x.size());
    by_rows.Apply(x.data(), rows_dx.data());
    double worst_rows = 0;
    for (size_t p = 0; p < x.size(); ++p) worst_rows = std::max(worst_rows, std::abs(rows_dx[p] - scalar_op_dx[p]));
    EXPECT_LT(worst_rows, 1e-13 * scale);
  }
}

}  // namespace
}  // namespace mfdc
