// The near/far layout of the neighbour sums (graphs/near_far_adjacency.h): every row rebuilt from
// the layout equals the graph's row, the width is the one the graph's rows call for, and the
// network evaluated and simulated through it agrees with the row kernel (two independent paths
// over the same closed loop).
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "core/error.h"
#include "core/large_buffer.h"
#include "core/scenario.h"
#include "graphs/graph_generators.h"
#include "graphs/laplacian_operator.h"
#include "graphs/linear_network.h"
#include "graphs/near_far_adjacency.h"
#include "graphs/network_simulation.h"

namespace mfdc {
namespace {

// Rebuilds every row from the layout (stencil entries by the masks, then far slots with their
// gathered sources) and compares it with the graph's row; checks the degrees.
void ExpectRowsRebuilt(const Graph& g, const NearFarAdjacency& L) {
  const auto& adj = g.adjacency();
  const Eigen::Index N = g.num_nodes();
  ASSERT_LE(L.num_offsets(), NearFarAdjacency::kMaxOffsets);
  for (int s = 0; s < L.num_offsets(); ++s) {
    ASSERT_NE(L.offsets()[s], 0);
    ASSERT_LE(std::abs(L.offsets()[s]), NearFarAdjacency::kNearReach);
    if (s > 0) {
      ASSERT_LT(L.offsets()[s - 1], L.offsets()[s]);
    }
  }
  std::vector<double> far(static_cast<size_t>(L.far_entries()));
  L.Gather([](std::int64_t j) { return static_cast<double>(j); }, nullptr, 0, far.data());
  std::vector<std::vector<std::int64_t>> rows(static_cast<size_t>(N));
  for (Eigen::Index i = 0; i < N; ++i) {
    ASSERT_LT(L.row_mask()[i], 1U << L.num_offsets()) << "row " << i;
    for (int s = 0; s < L.num_offsets(); ++s) {
      if (L.row_mask()[i] >> s & 1U) rows[static_cast<size_t>(i)].push_back(i + L.offsets()[s]);
    }
  }
  const std::int64_t blocks = (N + L.block() - 1) / L.block();
  ASSERT_EQ(L.block_start(0), 0);
  ASSERT_EQ(L.block_start(blocks), L.far_entries());
  for (std::int64_t b = 0; b < blocks; ++b) {
    ASSERT_LE(L.block_start(b), L.block_start(b + 1));
    for (std::int64_t q = L.block_start(b); q < L.block_start(b + 1); ++q) {
      const std::int64_t i = b * L.block() + L.far_target()[q];
      ASSERT_LT(i, N);
      rows[static_cast<size_t>(i)].push_back(static_cast<std::int64_t>(far[static_cast<size_t>(q)]));
    }
  }
  for (Eigen::Index i = 0; i < N; ++i) {
    std::vector<std::int64_t> expected;
    for (Graph::Adjacency::InnerIterator it(adj, i); it; ++it) expected.push_back(it.col());
    auto& got = rows[static_cast<size_t>(i)];
    std::sort(got.begin(), got.end());
    ASSERT_EQ(got, expected) << "row " << i;
    ASSERT_EQ(L.degree()[i], static_cast<int>(expected.size())) << "row " << i;
  }
}

TEST(NearFarAdjacency, RebuildsEveryRowOfRingGridSmallWorldAndRandomGraphs) {
  const Graph ring = WattsStrogatzGraph(5000, 6, 0.0, 1);
  const NearFarAdjacency ring_layout(ring.adjacency(), 512);
  EXPECT_EQ(std::vector<std::int16_t>(ring_layout.offsets(), ring_layout.offsets() + ring_layout.num_offsets()),
            (std::vector<std::int16_t>{-3, -2, -1, 1, 2, 3}));
  // The seam's six edges, (0, 4997) ... (2, 4999), are within reach but at offsets of their own
  // (+-4997 .. 4999): each serves too few entries to join the stencil, so their 12 entries are far.
  EXPECT_EQ(ring_layout.far_entries(), 12);
  ExpectRowsRebuilt(ring, ring_layout);

  const Graph grid = GridGraph(60, 70);
  const NearFarAdjacency grid_layout(grid.adjacency(), 1000);
  EXPECT_EQ(grid_layout.num_offsets(), 4);
  EXPECT_EQ(grid_layout.far_entries(), 0);
  ExpectRowsRebuilt(grid, grid_layout);

  // 10 % rewired: about 0.1 x 3 N rewired edges, both their entries far unless the new end lands
  // at a lattice offset by chance.
  const Graph ws = WattsStrogatzGraph(100000, 6, 0.1, 7);
  const NearFarAdjacency ws_layout(ws.adjacency(), 2048);
  EXPECT_EQ(ws_layout.num_offsets(), 6);
  EXPECT_GT(ws_layout.far_entries(), 50000);
  EXPECT_LT(ws_layout.far_entries(), 70000);
  ExpectRowsRebuilt(ws, ws_layout);

  // Erdos-Renyi: no offset is common; every entry is far.
  const Graph er = ErdosRenyiGraph(200000, 3e-5, 5);
  const NearFarAdjacency er_layout(er.adjacency(), 2048);
  EXPECT_EQ(er_layout.num_offsets(), 0);
  EXPECT_EQ(er_layout.far_entries(), er.adjacency().nonZeros());
  ExpectRowsRebuilt(er, er_layout);
}

TEST(NearFarAdjacency, RefusesWeightsAndBadBlocks) {
  const Graph weighted = Graph::FromEdges(3, {{0, 1, 2.0}, {1, 2, 1.0}}, false);
  EXPECT_FALSE(NearFarAdjacency::Applicable(weighted.adjacency()));
  EXPECT_THROW(NearFarAdjacency(weighted.adjacency(), 16), InputError);
  const Graph ring = RingGraph(10);
  EXPECT_TRUE(NearFarAdjacency::Applicable(ring.adjacency()));
  EXPECT_THROW(NearFarAdjacency(ring.adjacency(), 0), InputError);
  EXPECT_THROW(NearFarAdjacency(ring.adjacency(), 70000), InputError);
  EXPECT_THROW(LinearNetwork(ring, 2, 1, ring.InDegrees(), NeighbourLayout::kNearFar, kMaxNetworkBlockAgents + 1), InputError);
  EXPECT_THROW(LinearNetwork(ring, 2, 1, ring.InDegrees(), NeighbourLayout::kNearFar, -1), InputError);
}

TEST(NearFarAdjacency, NetworkBlocksGrowWhileTheNetworkKeepsSixtyFourOfThem) {
  EXPECT_EQ(NetworkBlockAgents(10), 2048);
  EXPECT_EQ(NetworkBlockAgents(262143), 2048);
  EXPECT_EQ(NetworkBlockAgents(262144), 4096);
  EXPECT_EQ(NetworkBlockAgents(524288), 8192);
  EXPECT_EQ(NetworkBlockAgents(1000000), 8192);
  EXPECT_EQ(NetworkBlockAgents(std::int64_t{1} << 40), kMaxNetworkBlockAgents);
}

// The baseline's heterogeneous oscillators on `g`, laid out as asked.
struct OscillatorNetwork {
  LinearNetwork net;
  Eigen::VectorXd x0;
  OscillatorNetwork(const Graph& g, NeighbourLayout layout, std::int64_t block = 0)
      : net(g, 2, 1, g.InDegrees(), layout, block), x0(2 * g.num_nodes()) {
    AgentPopulation pop;
    pop.count = g.num_nodes();
    pop.A = (Eigen::Matrix2d() << -0.1, 2, -2, -0.1).finished();
    pop.B = Eigen::Vector2d(1, 0);
    pop.spread = 0.3;
    for (Eigen::Index i = 0; i < pop.count; ++i) pop.Draw(i, net.A().data() + 4 * i, x0.data() + 2 * i);
    net.SetInputMatrix(pop.B);
    net.SetGain(Eigen::RowVector2d(0.5, 0.2));
  }
};

NetworkTrajectory Simulate(const Graph& g, const LinearNetwork& net, const Eigen::VectorXd& x0, Integrator integrator) {
  NetworkSystem s;
  s.graph = &g;
  s.pinning = Eigen::VectorXd::Zero(g.num_nodes());
  s.r = Eigen::VectorXd::Constant(g.num_nodes(), 1.0 / static_cast<double>(g.num_nodes()));
  s.n = 2;
  s.k = 1;
  s.protocol.protocol = Protocol::kConsensus;
  s.linear = &net;
  NetworkSimulationOptions o;
  o.integrator = integrator;
  o.t_end = 2;
  o.step = 1e-2;
  o.rtol = 1e-8;
  o.atol = 1e-11;
  o.record_every = 50;
  o.record_states = true;
  return SimulateNetwork(o, s, x0);
}

TEST(NearFarAdjacency, NetworkEvaluatesAndSimulatesAsTheRowKernel) {
  // A grid of 30,000 agents has only near entries (its rows are 200 apart); the others have both.
  // 30,001 agents: the last block ends in a group of fewer than four, taken one by one. The small
  // world also in blocks of the largest size (a network of these sizes takes the smallest), of 24
  // (three groups of eight agents a block, the eight-agent kernel's states from the blocks on
  // either side) and of 6 (fewer agents than a group of eight: one by one).
  struct Case {
    Graph g;
    bool far;
    std::vector<std::int64_t> blocks;
  };
  for (const Case& c : {Case{WattsStrogatzGraph(30001, 6, 0.1, 3), true, {0, kMaxNetworkBlockAgents, 24, 6}},
                        Case{GridGraph(150, 200), false, {0}}, Case{ErdosRenyiGraph(100000, 6e-5, 2), true, {0}}}) {
    const Graph& g = c.g;
    const OscillatorNetwork by_rows(g, NeighbourLayout::kRows);
    ASSERT_FALSE(by_rows.net.near_far());
    const Eigen::Index M = by_rows.x0.size();
    Eigen::VectorXd f_rows(M), y_rows(M);
    by_rows.net.Apply(by_rows.x0.data(), f_rows.data());
    LinearNetworkOperator(by_rows.net).perform_op(by_rows.x0.data(), y_rows.data());
    std::vector<NetworkTrajectory> rows_runs;
    const Integrator integrators[] = {Integrator::kRk4, Integrator::kDormandPrince45, Integrator::kTaylor};
    for (Integrator integrator : integrators) rows_runs.push_back(Simulate(g, by_rows.net, by_rows.x0, integrator));
    for (std::int64_t block : c.blocks) {
      const OscillatorNetwork near_far(g, NeighbourLayout::kNearFar, block);
      ASSERT_TRUE(near_far.net.near_far());
      ASSERT_EQ(near_far.net.block(), block == 0 ? kMinNetworkBlockAgents : block);
      EXPECT_EQ(near_far.net.far_values() > 0, c.far);
      Eigen::VectorXd f_near_far(M), y_near_far(M);
      near_far.net.Apply(near_far.x0.data(), f_near_far.data());
      EXPECT_LT((f_rows - f_near_far).lpNorm<Eigen::Infinity>(), 1e-13 * f_rows.lpNorm<Eigen::Infinity>());
      LinearNetworkOperator(near_far.net).perform_op(near_far.x0.data(), y_near_far.data());
      EXPECT_LT((y_rows - y_near_far).lpNorm<Eigen::Infinity>(), 1e-13 * y_rows.lpNorm<Eigen::Infinity>());
      for (size_t r = 0; r < rows_runs.size(); ++r) {
        const NetworkTrajectory& a = rows_runs[r];
        const NetworkTrajectory b = Simulate(g, near_far.net, near_far.x0, integrators[r]);
        ASSERT_FALSE(a.diverged) << a.message;
        ASSERT_EQ(a.evaluations, b.evaluations);
        const Eigen::Index last = a.t.size() - 1;
        EXPECT_LT((a.x.row(last) - b.x.row(last)).lpNorm<Eigen::Infinity>(), 1e-11 * a.x.row(last).lpNorm<Eigen::Infinity>());
        EXPECT_NEAR(a.control_effort, b.control_effort, 1e-11 * a.control_effort);
      }
    }
  }
}

TEST(NearFarAdjacency, PerAgentGainsOrWeightsKeepTheRowKernel) {
  const Graph g = WattsStrogatzGraph(2000, 4, 0.1, 3);
  OscillatorNetwork per_agent(g, NeighbourLayout::kNearFar);
  ASSERT_TRUE(per_agent.net.near_far());
  per_agent.net.SetGains(std::vector<double>(2 * 2000, 0.3));
  EXPECT_FALSE(per_agent.net.near_far());
  EXPECT_EQ(per_agent.net.far_values(), 0);
  const Graph weighted = Graph::FromEdges(4, {{0, 1, 2.0}, {1, 2, 1.0}, {2, 3, 1.0}}, false);
  const OscillatorNetwork w(weighted, NeighbourLayout::kNearFar);
  EXPECT_FALSE(w.net.near_far());
}

}  // namespace
}  // namespace mfdc
