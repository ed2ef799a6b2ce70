#pragma once
// The closed loop of a seeded population (core/scenario.h AgentPopulation) under the consensus
// protocol with one common gain, simulated over MPI ranks: each rank holds only its block of
// agents (distributed/partition.h), its rows of the graph and the halo of what its agents need of
// their neighbours on other ranks (distributed/halo_exchange.h): K x_j, k values per agent, when
// the gain has fewer rows than states (the paper's oscillators: one of two), else x_j.
//
// For owned agent i: dx_i/dt = A_i x_i + B K (sum_j a_ij x_j - d_i x_i), A_i drawn by
// AgentPopulation::Draw for the owned agents only, B and K common (linear_network.h's closed loop
// on the rank's local graph: owned rows, halo columns). Fixed-step RK4 (core/integrators.h
// FusedRk4Step) or adaptive Dormand-Prince 5(4) (core/dormand_prince.h, the driver the
// single-process network uses, its error norm summed over all ranks: one allreduce per attempted
// step, so every rank takes the same steps), each stage
//   start the halo exchange of the stage state, evaluate the interior agents,
//   finish the exchange, evaluate the boundary agents,
// so the transfers overlap the interior work. RK4 per step: 4 exchanges, no collective; DP45 per
// attempted step: 6 exchanges and one allreduce. The records
// are summary statistics reduced over ranks: per state the mean, min and max over all N agents,
// and the disagreement ||eta||_2 = sqrt(sum_i |x_i - xbar|^2) with xbar = (1/N) sum_i x_i
// (eqs. 16-17 with r = 1/N, the undirected graphs' left eigenvector); 3 allreduces per record.
// Divergence (|x| above the bound or not finite) is checked at the records.

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "core/scenario.h"
#include "distributed/halo_exchange.h"
#include "distributed/partition.h"
#include "graphs/graph.h"
#include "graphs/linear_network.h"
#include "graphs/network_simulation.h"

namespace mfdc {

/// What the halo carries of each neighbour on another rank: K x_j (k values: fewer bytes when the
/// gain has fewer rows than states) or its states x_j (n values: on one shared-memory node the
/// simpler boundary kernel makes a step faster; docs/performance.md, Over MPI ranks).
enum class HaloContent { kProjected, kStates };

class DistributedNetwork {
 public:
  /// This rank's part of the closed loop of `population` on `graph` (undirected, unit or
  /// weighted) with gain K (k x n) common to all agents (K = 0: the open loop). Collective;
  /// `graph` is needed during construction only. `halo`: kProjected takes effect when k < n.
  /// Throws InputError (on every rank) for sizes that do not match, NumericalError when an agent
  /// cannot be drawn (FirstErrorOnAnyRank).
  DistributedNetwork(const Graph& graph, const Partition& partition, const AgentPopulation& population,
                     const Eigen::Ref<const Eigen::MatrixXd>& K, HaloContent halo = HaloContent::kProjected);
  /// Per-agent gains K_i = gain_of(agent, A_i) (k x n; `agent` in the original numbering), called
  /// on the owning rank right after each owned agent's draw, from several threads at once. The
  /// halo then carries states. An exception of gain_of (an agent that is not stabilizable, say)
  /// becomes an error on every rank as for the draws: InputError and NumericalError alike are
  /// reported as NumericalError with the message of the lowest failing agent of the first rank.
  using AgentGainFunction = std::function<Eigen::MatrixXd(std::int64_t agent, const Eigen::Ref<const Eigen::MatrixXd>& A)>;
  struct PerAgentGains {
    AgentGainFunction gain_of;
  };
  DistributedNetwork(const Graph& graph, const Partition& partition, const AgentPopulation& population,
                     const PerAgentGains& gains);
  ~DistributedNetwork();

  const Partition& partition() const { return partition_; }
  HaloExchange& halo() const { return *halo_; }
  /// The closed loop on the local graph (num_local agents; the halo agents' rows are empty).
  const LinearNetwork& local_network() const { return *network_; }
  /// Initial local state (HaloExchange::local_size() values; the halo part zero until an exchange).
  const Eigen::VectorXd& initial_state() const { return x0_; }
  std::int64_t num_agents() const { return partition_.num_agents(); }
  int n() const { return network_->n(); }

  /// f of owned local agents [begin, end) into dx (n values each); returns sum |u_i|^2. A range
  /// lies within the interior agents (neighbours' states all owned: LinearNetwork's kernel) or
  /// within the boundary agents, which with a projected halo (k < n) take K x_j of their halo
  /// neighbours j: u_i = sum_{j owned} a_ij K x_j + sum_{j halo} a_ij z_j - d_i K x_i.
  double EvaluateAgents(const double* x, std::int64_t begin, std::int64_t end, double* dx) const;
  /// Whether the halo carries K x_j (k values per agent) rather than x_j (n values).
  bool projected_halo() const { return projected_; }

  /// Bytes all ranks send per exchange (one per right-hand side: 4 per RK4 step, 6 per DP45
  /// attempt) and the bytes of the whole network state (N n doubles). Collective.
  std::int64_t HaloBytesPerExchange() const;
  std::int64_t StateBytes() const { return num_agents() * n() * static_cast<std::int64_t>(sizeof(double)); }

 private:
  Partition partition_;
  std::unique_ptr<HaloExchange> halo_;
  std::unique_ptr<LinearNetwork> network_;
  Eigen::VectorXd x0_;
  void Build(const Graph& graph, const AgentPopulation& pop, const Eigen::MatrixXd* common_K,
             const AgentGainFunction* gain_of, HaloContent halo);
  template <int kN, int kK>
  double EvaluateBoundary(const double* x, std::int64_t begin, std::int64_t end, double* dx) const;
  double EvaluateBoundaryPairs(const double* x, std::int64_t begin, std::int64_t end, double* dx) const;

  bool projected_ = false;
  Eigen::VectorXd degree_;       // d_i of the local rows
  std::vector<int> halo_start_;  // projected halo, per boundary agent: its first halo entry
};

struct DistributedRun {
  /// t, summary (R x 3n: mean, min, max of each state), disagreement, control_effort (reduced
  /// over ranks), steps, evaluations, diverged, message; x and u stay empty.
  NetworkTrajectory trajectory;
  /// The rank's owned agents' final states, in global order (Size(rank) n values).
  Eigen::VectorXd final_owned;
  double seconds = 0;        // wall time of the integration on this rank
  double seconds_wait = 0;   // of which waiting for halo exchanges to finish
};

/// Integrates the distributed closed loop from its initial state. Options as
/// NetworkSimulationOptions (record_every in accepted steps; record_states must be false: there
/// are no per-agent records). Collective. Throws InputError (every rank alike) for invalid options
/// or record_states.
DistributedRun SimulateDistributed(const NetworkSimulationOptions& options, const DistributedNetwork& network);

/// Every rank's `owned` (its block's values in global order), concatenated in rank order on
/// rank 0 (the whole network's vector); empty on the other ranks. Collective.
Eigen::VectorXd GatherToRoot(const Eigen::VectorXd& owned);

/// The first non-empty message over ranks (rank order), the same on every rank; empty when no
/// rank has one. Collective: lets every rank agree to stop when one met an error.
std::string FirstErrorOnAnyRank(const std::string& mine);

}  // namespace mfdc
