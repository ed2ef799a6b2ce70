#pragma once
// One closed-loop study, as `mfdc control` runs it and `mfdc paper` reuses it for Fig. 3: learned
// models (loaded or identified from each agent's simulated log), gain design on them, closed-loop
// verification, and simulation on the true and the learned dynamics side by side.

#include <nlohmann/json.hpp>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/excitation.h"
#include "core/scenario.h"
#include "core/sparse_model.h"
#include "graphs/consensus_design.h"
#include "graphs/graph.h"
#include "graphs/network_simulation.h"
#include "cli/gains_file.h"
#include "solvers/sindy.h"

namespace mfdc::cli {

/// The most fixed RK4 steps (t_end / step) a control run takes, checked before any work: past it
/// the run would take hours (a --t-end far past the dynamics, or a stiff loop at a long step);
/// dp45 chooses its own steps.
inline constexpr double kMaxRk4Steps = 1e8;

struct ControlRunOptions {
  ProtocolOptions protocol;
  GainDesignOptions design;
  NetworkSimulationOptions simulation;
  bool simulate_true = true, simulate_learned = true;
  /// External input added to every agent's input in both runs (true and learned); default
  /// amplitude 0: none.
  MultisineExcitation excitation;
  /// A controller to evaluate (a gains file) instead of designing one; null: design on the
  /// learned models (DesignVerifiedGains). Its graph must be the run's.
  const DeployedController* controller = nullptr;
  /// rk4: whether the step came from the user. The step is checked against the closed loop's
  /// spectrum (RK4 is stable where |1 + z + z^2/2 + z^3/6 + z^4/24| <= 1, z = h lambda); a step
  /// too long is refused when the user gave it, else shortened (and said so).
  bool step_given = true;
};

/// The RK4 step that is stable on a closed loop: `step` itself when every eigenvalue h lambda of
/// `verification` (all of them: dense) lies in RK4's stability region, or when h ||A_cl||_inf <=
/// 2.5 (the half disk of radius 2.5 in the left half plane lies inside that region); else
/// 2.5 / max(|lambda|) (dense) or 2.5 / ||A_cl||_inf.
double StableRk4Step(double step, const Eigen::SparseMatrix<double>& A_cl, const ClosedLoopVerification& verification);

struct ControlRunResult {
  GainDesign design;
  std::shared_ptr<LinearNetwork> network_true, network_learned;  // linear agents: the compact closed loops
  ClosedLoopVerification verify_true, verify_learned;
  NetworkSimulationOptions simulation;  // as run (the RK4 step may be shorter than asked)
  NetworkSystem system_true, system_learned;
  NetworkTrajectory true_run, learned_run;
  TrajectoryMetrics metrics_true, metrics_learned;
  double learned_vs_true_max_abs = 0;
  nlohmann::json seconds = nlohmann::json::object();
  nlohmann::json Metrics(const Graph& graph, const Scenario& scenario) const;
  bool ok() const;
  std::string Problem() const;  // why not ok
  /// The run the summary figures come from: the true one, or the learned one when only the
  /// learned agents were simulated (--dynamics learned).
  bool ShowsTrue() const { return true_run.t.size() > 0 || learned_run.t.size() == 0; }
  const NetworkTrajectory& shown_run() const { return ShowsTrue() ? true_run : learned_run; }
  const TrajectoryMetrics& shown_metrics() const { return ShowsTrue() ? metrics_true : metrics_learned; }
};

/// v as JSON, or null when it is not finite (NaN, inf): what metrics.json and design.json write.
nlohmann::json FiniteOrNull(double v);

/// MakeGraph (graphs/graph_spec.h) on the N agents of `agents_source` (a scenario or a models
/// folder): a refusal that depends on the number of agents (a ring of 2) says where N came from.
Graph MakeGraphForAgents(const std::string& spec, Eigen::Index N, std::uint64_t seed, const std::vector<std::string>& names,
                         const std::string& agents_source);

/// The linear part of a learned dynamics model: A from the coefficients of the state terms,
/// B from the input terms. *nonlinear is set when other terms (constant, higher degree) are active.
LinearAgent LinearPart(const SparseModel& model, bool* nonlinear);

/// Learned models of the scenario's agents: from DIR/<name>.json when models_dir is given
/// (checked against the scenario's state and input names), else identified from each agent's
/// simulated log (training window identification.t_end) with `identify`. Explicit agents only
/// (Scenario::RequireExpanded).
std::vector<SparseModel> LearnedModels(const Scenario& scenario, const std::string& models_dir, const IdentifyOptions& identify);

/// `learned` empty (--dynamics true): the design uses the true models, which must be linear.
ControlRunResult RunControl(const ControlRunOptions& options, const Scenario& scenario, const Graph& graph,
                            const std::vector<SparseModel>& learned);

/// The same study on a compact population (Scenario::population) of any size, true dynamics only:
/// agents drawn in parallel straight into the LinearNetwork, the design with a given gain or
/// Riccati (common or per agent), verification matrix-free, summary statistics recorded.
ControlRunResult RunPopulationControl(const ControlRunOptions& options, const Scenario& scenario, const Graph& graph);

/// Writes DIR/trajectories.csv: t, the disagreement, then each agent's states and inputs (true,
/// then learned) or, when the states were not recorded or `per_agent` is false, their mean, min
/// and max over agents. Only every row_stride-th record (and the last) is written.
void WriteTrajectories(const std::string& path, const ControlRunResult& run, const Scenario& scenario,
                       Eigen::Index row_stride = 1, bool per_agent = true);

struct NetworkLogOptions {
  /// Standard deviation of the Gaussian noise added to the logged states (not to t or e), drawn
  /// counter-based per (seed, agent, sample, state) so the logs reproduce. Default 0.
  double noise_std = 0;
  std::uint64_t noise_seed = 1;  // default 1
  bool IsValid(std::string* error) const;
};

/// The true run's closed-loop logs for network identification, written atomically into `dir`
/// (created when missing; existing files replaced), the agents' files in parallel:
///   agent_<i>.csv  i = 0..N-1: t, the agent's states (plus noise), e (e1, e2, .. for several
///                  inputs): one row per recorded sample, values "{:.17g}"; e is the excitation
///                  e_i(t) the simulation added, not the protocol's input.
///   graph.csv      from,to,weight: one line per a_ij != 0 (from j, to i), agents 0..N-1, i.e. an
///                  edge list ReadEdgeList(path, N, {}, /*directed=*/true) reads back.
///   network.json   agents, states, inputs, sample_time (time between rows; null for dp45),
///                  excitation, noise, protocol, inner_coupling (per agent Gamma_i = B_i K_i,
///                  n x n, the gain as simulated, coupling included) and true_dynamics (per agent
///                  {"A", "B"}, null for a nonlinear agent), nested row-major arrays, so that the
///                  consensus closed loop is dx_i = A_i x_i + B_i e_i(t) + sum_j a_ij Gamma_i (x_j - x_i).
/// Needs the true run's states of every agent (NetworkSimulationOptions::record_states) and an
/// excitation; throws InputError otherwise.
void WriteNetworkLogs(const std::string& dir, const NetworkLogOptions& options, const ControlRunResult& run,
                      const Scenario& scenario, const Graph& graph, const NetworkSimulationOptions& simulation);

}  // namespace mfdc::cli
