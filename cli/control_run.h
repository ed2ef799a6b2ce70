#pragma once
// One closed-loop study, as `mfdc control` runs it and `mfdc paper` reuses it for Fig. 3: learned
// models (loaded or identified from each agent's simulated log), gain design on them, closed-loop
// verification, and simulation on the true and the learned dynamics side by side.

#include <nlohmann/json.hpp>
#include <memory>
#include <string>
#include <vector>

#include "core/scenario.h"
#include "core/sparse_model.h"
#include "graphs/consensus_design.h"
#include "graphs/graph.h"
#include "graphs/network_simulation.h"
#include "solvers/sindy.h"

namespace mfdc::cli {

struct ControlRunOptions {
  ProtocolOptions protocol;
  GainDesignOptions design;
  NetworkSimulationOptions simulation;
  bool simulate_true = true, simulate_learned = true;
};

struct ControlRunResult {
  GainDesign design;
  std::shared_ptr<LinearNetwork> network_true, network_learned;  // linear agents: the compact closed loops
  ClosedLoopVerification verify_true, verify_learned;
  NetworkSystem system_true, system_learned;
  NetworkTrajectory true_run, learned_run;
  TrajectoryMetrics metrics_true, metrics_learned;
  double learned_vs_true_max_abs = 0;
  nlohmann::json seconds = nlohmann::json::object();
  nlohmann::json Metrics(const Graph& graph, const Scenario& scenario) const;
  bool ok() const;
  std::string Problem() const;  // why not ok
};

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
/// then learned) or, when the states were not recorded, their mean, min and max over agents.
void WriteTrajectories(const std::string& path, const ControlRunResult& run, const Scenario& scenario);

}  // namespace mfdc::cli
