#include "distributed/distributed_network.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "distributed/mpi_context.h"
#include "graphs/graph_spec.h"

namespace mfdc {
namespace {

AgentPopulation Oscillators(Eigen::Index count, std::uint64_t seed) {
  AgentPopulation pop;
  pop.count = count;
  pop.A = (Eigen::Matrix2d() << -0.1, 2, -2, -0.1).finished();
  pop.B = Eigen::Vector2d(1, 0);
  pop.spread = 0.3;
  pop.seed = seed;
  return pop;
}

double RelativeDifference(const Eigen::Ref<const Eigen::MatrixXd>& a, const Eigen::Ref<const Eigen::MatrixXd>& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(1e-300, b.cwiseAbs().maxCoeff());
}

// The same closed loop in one process: every agent drawn, SimulateNetwork's fused RK4.
NetworkTrajectory SingleProcess(const Graph& graph, const AgentPopulation& pop, const Eigen::MatrixXd& K,
                                const NetworkSimulationOptions& o) {
  const Eigen::Index N = pop.count;
  LinearNetwork net(graph, 2, 1, graph.InDegrees());
  net.SetInputMatrix(pop.B);
  net.SetGain(K);
  Eigen::VectorXd x0(2 * N);
  for (Eigen::Index i = 0; i < N; ++i) pop.Draw(i, net.A().data() + 4 * i, x0.data() + 2 * i);
  NetworkSystem s;
  s.graph = &graph;
  s.pinning = Eigen::VectorXd::Zero(N);
  s.r = Eigen::VectorXd::Constant(N, 1.0 / static_cast<double>(N));
  s.n = 2;
  s.k = 1;
  s.linear = &net;
  s.protocol.protocol = Protocol::kConsensus;
  return SimulateNetwork(o, s, x0);
}

TEST(DistributedNetwork, Rk4OverRanksEqualsTheSingleProcessRun) {
  const AgentPopulation pop = Oscillators(2000, 4);
  const Graph graph = MakeGraph("ws:k=6,p=0.1", pop.count, 2);
  const Eigen::MatrixXd K = (Eigen::MatrixXd(1, 2) << 0.3, 0.1).finished();
  NetworkSimulationOptions o;
  o.t_end = 0.3;
  o.step = 1e-3;
  o.record_every = 30;
  o.record_states = false;
  const Partition partition = PartitionContiguous(graph, MpiContext::Size());
  const DistributedNetwork net(graph, partition, pop, K);
  EXPECT_EQ(net.StateBytes(), 2000 * 2 * 8);
  // 4 exchanges of two doubles per halo agent, over all ranks.
  EXPECT_EQ(net.HaloBytesPerStep(), 4 * MpiContext::AllreduceSum(net.halo().num_halo() * 16));
  const DistributedRun run = SimulateDistributed(o, net);
  const Eigen::VectorXd all = GatherToRoot(run.final_owned);

  o.record_states = true;
  const NetworkTrajectory single = SingleProcess(graph, pop, K, o);
  const NetworkTrajectory& d = run.trajectory;
  ASSERT_EQ(d.t.size(), single.t.size());
  EXPECT_EQ(d.steps, single.steps);
  EXPECT_EQ(d.evaluations, single.evaluations);
  EXPECT_FALSE(d.diverged);
  EXPECT_LT(RelativeDifference(d.t, single.t), 1e-15);
  EXPECT_LT(RelativeDifference(d.summary, single.summary), 1e-12);
  EXPECT_LT(RelativeDifference(d.disagreement, single.disagreement), 1e-12);
  EXPECT_NEAR(d.control_effort, single.control_effort, 1e-12 * single.control_effort);
  // The consensus protocol did something: the disagreement fell over the run.
  EXPECT_LT(d.disagreement[d.t.size() - 1], 0.9 * d.disagreement[0]);
  if (MpiContext::Rank() == 0) {
    ASSERT_EQ(all.size(), 4000);
    EXPECT_LT(RelativeDifference(all, single.x.row(single.x.rows() - 1).transpose()), 1e-12);
  } else {
    EXPECT_EQ(all.size(), 0);
  }
}

TEST(DistributedNetwork, RefusesDp45PerAgentRecordsAndMoreRanksThanAgents) {
  const AgentPopulation pop = Oscillators(50, 1);
  const Graph graph = MakeGraph("ring", 50, 1);
  const Eigen::MatrixXd K = (Eigen::MatrixXd(1, 2) << 0.3, 0.1).finished();
  const DistributedNetwork net(graph, PartitionContiguous(graph, MpiContext::Size()), pop, K);
  NetworkSimulationOptions o;
  o.t_end = 0.1;
  o.record_states = false;
  o.integrator = Integrator::kDormandPrince45;
  EXPECT_THROW(SimulateDistributed(o, net), InputError);
  o.integrator = Integrator::kRk4;
  o.record_states = true;
  EXPECT_THROW(SimulateDistributed(o, net), InputError);
  // One agent cannot be split over two ranks.
  const Graph one = Graph::FromEdges(1, {}, false);
  EXPECT_THROW(PartitionContiguous(one, MpiContext::Size()), InputError);
  // A gain of the wrong shape is refused on every rank before any exchange.
  EXPECT_THROW(DistributedNetwork(graph, PartitionContiguous(graph, MpiContext::Size()), pop, Eigen::MatrixXd::Ones(2, 2)),
               InputError);
}

TEST(DistributedNetwork, FirstErrorIsAgreedOnEveryRank) {
  const int rank = MpiContext::Rank();
  EXPECT_EQ(FirstErrorOnAnyRank(""), "");
  EXPECT_EQ(FirstErrorOnAnyRank(rank == MpiContext::Size() - 1 ? "last rank failed" : ""), "last rank failed");
}

}  // namespace
}  // namespace mfdc
