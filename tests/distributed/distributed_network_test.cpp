#include "distributed/distributed_network.h"

#include <gtest/gtest.h>

#include <cmath>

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

// The same closed loop in one process: every agent drawn, SimulateNetwork's integrators. Gain K
// common to all agents, or with `gain_of` agent i's K_i = gain_of(i, A_i).
NetworkTrajectory SingleProcess(const Graph& graph, const AgentPopulation& pop, const Eigen::MatrixXd& K,
                                const NetworkSimulationOptions& o,
                                const DistributedNetwork::AgentGainFunction& gain_of = nullptr) {
  const Eigen::Index N = pop.count;
  LinearNetwork net(graph, 2, 1, graph.InDegrees());
  net.SetInputMatrix(pop.B);
  net.SetGain(K);
  Eigen::VectorXd x0(2 * N);
  for (Eigen::Index i = 0; i < N; ++i) pop.Draw(i, net.A().data() + 4 * i, x0.data() + 2 * i);
  if (gain_of) {
    std::vector<double> gains(static_cast<size_t>(2 * N));
    for (Eigen::Index i = 0; i < N; ++i) {
      const Eigen::MatrixXd Ki = gain_of(i, net.AgentA(i));
      gains[static_cast<size_t>(2 * i)] = Ki(0, 0);
      gains[static_cast<size_t>(2 * i + 1)] = Ki(0, 1);
    }
    net.SetGains(std::move(gains));
  }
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
  // One double per halo agent and exchange (K x_j: the gain has one row), over all ranks.
  EXPECT_TRUE(net.projected_halo());
  EXPECT_EQ(net.HaloBytesPerExchange(), MpiContext::AllreduceSum(net.halo().num_halo() * 8));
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
  // The trapezoid rule's error estimate, summed over the ranks (a difference of near sums: in
  // units of the effort).
  EXPECT_GT(single.control_effort_error, 0);
  EXPECT_NEAR(d.control_effort_error, single.control_effort_error, 1e-12 * single.control_effort);
  // The consensus protocol did something: the disagreement fell over the run.
  EXPECT_LT(d.disagreement[d.t.size() - 1], 0.9 * d.disagreement[0]);
  // The halo of whole states: twice the bytes, the same trajectory.
  o.record_states = false;
  const DistributedNetwork states(graph, partition, pop, K, HaloContent::kStates);
  EXPECT_FALSE(states.projected_halo());
  EXPECT_EQ(states.HaloBytesPerExchange(), 2 * net.HaloBytesPerExchange());
  const DistributedRun run_states = SimulateDistributed(o, states);
  EXPECT_LT(RelativeDifference(run_states.trajectory.summary, single.summary), 1e-12);
  const Eigen::VectorXd all_states = GatherToRoot(run_states.final_owned);
  if (MpiContext::Rank() == 0) {
    EXPECT_LT(RelativeDifference(all_states, all), 1e-12);
    ASSERT_EQ(all.size(), 4000);
    EXPECT_LT(RelativeDifference(all, single.x.row(single.x.rows() - 1).transpose()), 1e-12);
  } else {
    EXPECT_EQ(all.size(), 0);
  }
}

TEST(DistributedNetwork, MetisPartitionOfAWeightedRandomGraphEqualsTheSingleProcessRun) {
  const AgentPopulation pop = Oscillators(1500, 9);
  // Weights 0.5 .. 1.4: the boundary agents take the general (weighted) kernel.
  std::vector<Edge> edges = MakeGraph("er:p=0.004", pop.count, 3).Edges();
  for (size_t e = 0; e < edges.size(); ++e) edges[e].weight = 0.5 + 0.1 * static_cast<double>(e % 10);
  const Graph graph = Graph::FromEdges(pop.count, edges, false);
  const Eigen::MatrixXd K = (Eigen::MatrixXd(1, 2) << 0.3, 0.1).finished();
  const Partition partition = PartitionMetis(graph, MpiContext::Size());
  const Graph renumbered = partition.order.empty() ? graph : RenumberedGraph(graph, partition.order);
  NetworkSimulationOptions o;
  o.t_end = 0.2;
  o.step = 1e-3;
  o.record_every = 50;
  o.record_states = false;
  const DistributedNetwork net(renumbered, partition, pop, K);
  const DistributedRun run = SimulateDistributed(o, net);
  const Eigen::VectorXd all = GatherToRoot(run.final_owned);
  o.record_states = true;
  const NetworkTrajectory single = SingleProcess(graph, pop, K, o);
  EXPECT_LT(RelativeDifference(run.trajectory.summary, single.summary), 1e-12);
  EXPECT_LT(RelativeDifference(run.trajectory.disagreement, single.disagreement), 1e-12);
  if (MpiContext::Rank() == 0) {
    // Position g of the gathered state is agent order[g].
    ASSERT_EQ(all.size(), 3000);
    Eigen::VectorXd by_agent(3000);
    for (Eigen::Index g = 0; g < 1500; ++g) by_agent.segment<2>(2 * partition.Original(g)) = all.segment<2>(2 * g);
    EXPECT_LT(RelativeDifference(by_agent, single.x.row(single.x.rows() - 1).transpose()), 1e-12);
  }
}


TEST(DistributedNetwork, PerAgentGainsFromTheOwningRankEqualTheSingleProcessRun) {
  const AgentPopulation pop = Oscillators(1200, 11);
  const Graph graph = MakeGraph("ws:k=4,p=0.2", pop.count, 6);
  // A gain that depends on the agent's own A_i, as a per-agent design does.
  auto gain_of = [](std::int64_t, const Eigen::Ref<const Eigen::MatrixXd>& A) {
    return Eigen::MatrixXd((Eigen::MatrixXd(1, 2) << 0.3 + 0.5 * A(0, 1) / 2.0, 0.1 - A(1, 1)).finished());
  };
  const DistributedNetwork net(graph, PartitionContiguous(graph, MpiContext::Size()), pop,
                               DistributedNetwork::PerAgentGains{gain_of});
  EXPECT_FALSE(net.projected_halo());
  NetworkSimulationOptions o;
  o.t_end = 0.2;
  o.step = 1e-3;
  o.record_every = 40;
  o.record_states = false;
  const DistributedRun run = SimulateDistributed(o, net);
  const Eigen::VectorXd all = GatherToRoot(run.final_owned);

  o.record_states = true;
  const NetworkTrajectory single = SingleProcess(graph, pop, Eigen::MatrixXd::Zero(1, 2), o, gain_of);
  EXPECT_LT(RelativeDifference(run.trajectory.summary, single.summary), 1e-12);
  EXPECT_NEAR(run.trajectory.control_effort, single.control_effort, 1e-12 * single.control_effort);
  if (MpiContext::Rank() == 0) {
    EXPECT_LT(RelativeDifference(all, single.x.row(single.x.rows() - 1).transpose()), 1e-12);
  }
  // A failing gain on one agent fails the construction on every rank, naming it.
  auto failing = [&](std::int64_t agent, const Eigen::Ref<const Eigen::MatrixXd>& A) -> Eigen::MatrixXd {
    if (agent == 700) throw InputError("agent 700 is not stabilizable");
    return gain_of(agent, A);
  };
  try {
    DistributedNetwork(graph, PartitionContiguous(graph, MpiContext::Size()), pop, DistributedNetwork::PerAgentGains{failing});
    ADD_FAILURE() << "no error";
  } catch (const NumericalError& e) {
    EXPECT_NE(std::string(e.what()).find("agent 700"), std::string::npos) << e.what();
  }
}


TEST(DistributedNetwork, TaylorOverRanksTakesTheSingleProcessTerms) {
  // The stopping norm is global (one allreduce per term) and the step comes from the largest row
  // sum over the ranks, so the ranks sum the same terms as one process: the same steps and
  // evaluations, the same solution to rounding.
  const AgentPopulation pop = Oscillators(3000, 7);
  const Graph graph = MakeGraph("ws:k=6,p=0.1", pop.count, 5);
  const Eigen::MatrixXd K = (Eigen::MatrixXd(1, 2) << 0.5, 0.2).finished();
  NetworkSimulationOptions o;
  o.t_end = 5;
  o.integrator = Integrator::kTaylor;
  o.rtol = 1e-8;
  o.atol = 1e-11;
  o.record_states = false;
  const DistributedNetwork net(graph, PartitionContiguous(graph, MpiContext::Size()), pop, K);
  const DistributedRun run = SimulateDistributed(o, net);
  const Eigen::VectorXd all = GatherToRoot(run.final_owned);
  const NetworkTrajectory& d = run.trajectory;
  ASSERT_FALSE(d.diverged) << d.message;
  EXPECT_NE(d.message.find("taylor:"), std::string::npos) << d.message;

  o.record_states = true;
  const NetworkTrajectory single = SingleProcess(graph, pop, K, o);
  EXPECT_EQ(d.steps, single.steps);
  EXPECT_EQ(d.evaluations, single.evaluations);
  EXPECT_GT(d.steps, 2);
  ASSERT_EQ(d.t.size(), single.t.size());
  EXPECT_LT(RelativeDifference(d.t, single.t), 1e-14);
  EXPECT_LT(RelativeDifference(d.summary, single.summary), 1e-11);
  EXPECT_NEAR(d.control_effort, single.control_effort, 1e-11 * single.control_effort);
  EXPECT_GT(single.control_effort_error, 0);
  EXPECT_NEAR(d.control_effort_error, single.control_effort_error, 1e-11 * single.control_effort);
  if (MpiContext::Rank() == 0) {
    ASSERT_EQ(all.size(), 6000);
    EXPECT_LT(RelativeDifference(all, single.x.row(single.x.rows() - 1).transpose()), 1e-11);
  }
}

TEST(DistributedNetwork, Dp45OverRanksTakesTheSingleProcessStepsAndMeetsItsTolerance) {
  const AgentPopulation pop = Oscillators(3000, 7);
  const Graph graph = MakeGraph("ws:k=6,p=0.1", pop.count, 5);
  const Eigen::MatrixXd K = (Eigen::MatrixXd(1, 2) << 0.5, 0.2).finished();
  NetworkSimulationOptions o;
  o.t_end = 2;
  o.integrator = Integrator::kDormandPrince45;
  o.rtol = 1e-7;
  o.atol = 1e-10;
  o.record_states = false;
  const DistributedNetwork net(graph, PartitionContiguous(graph, MpiContext::Size()), pop, K);
  const DistributedRun run = SimulateDistributed(o, net);
  const Eigen::VectorXd all = GatherToRoot(run.final_owned);
  const NetworkTrajectory& d = run.trajectory;
  EXPECT_FALSE(d.diverged) << d.message;

  o.record_states = true;
  const NetworkTrajectory single = SingleProcess(graph, pop, K, o);
  // The global error norm differs from the single process's only in the order of its sums, so
  // the ranks accept and reject the same steps.
  EXPECT_EQ(d.steps, single.steps);
  EXPECT_EQ(d.rejected_steps, single.rejected_steps);
  EXPECT_EQ(d.evaluations, single.evaluations);
  EXPECT_GT(d.steps, 10);
  ASSERT_EQ(d.t.size(), single.t.size());
  // The step sizes follow the last digits of the error norm (h ~ err^(-1/5)): the times drift
  // apart by about 1e-11, the solutions by far less than the tolerance.
  EXPECT_LT(RelativeDifference(d.t, single.t), 1e-9);
  EXPECT_LT(RelativeDifference(d.summary, single.summary), 1e-9);
  EXPECT_NEAR(d.control_effort, single.control_effort, 1e-10 * single.control_effort);
  // Dormand-Prince integrates the effort as a state: no trapezoid rule to estimate.
  EXPECT_TRUE(std::isnan(d.control_effort_error) && std::isnan(single.control_effort_error));

  // Both meet the tolerance: against fixed-step RK4 at h = 2e-4 (error ~1e-13 here).
  NetworkSimulationOptions fine;
  fine.t_end = o.t_end;
  fine.step = 2e-4;
  fine.record_every = 10000;
  const NetworkTrajectory reference = SingleProcess(graph, pop, K, fine);
  if (MpiContext::Rank() == 0) {
    ASSERT_EQ(all.size(), 6000);
    const Eigen::VectorXd single_final = single.x.row(single.x.rows() - 1).transpose();
    EXPECT_LT(RelativeDifference(all, single_final), 1e-10);
    const Eigen::VectorXd exact = reference.x.row(reference.x.rows() - 1).transpose();
    EXPECT_LT(RelativeDifference(all, exact), 1e-5);
    EXPECT_GT(RelativeDifference(all, exact), 0.0);
  }
}

TEST(DistributedNetwork, RefusesPerAgentRecordsAndMoreRanksThanAgents) {
  const AgentPopulation pop = Oscillators(50, 1);
  const Graph graph = MakeGraph("ring", 50, 1);
  const Eigen::MatrixXd K = (Eigen::MatrixXd(1, 2) << 0.3, 0.1).finished();
  const DistributedNetwork net(graph, PartitionContiguous(graph, MpiContext::Size()), pop, K);
  NetworkSimulationOptions o;
  o.t_end = 0.1;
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
