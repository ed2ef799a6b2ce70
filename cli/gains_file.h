#pragma once
// gains.json: a designed controller, complete, as an agent runs it (`mfdc design` writes it,
// `mfdc control --gains` evaluates it on true agents).
//
// The law, for agent i (every key below is in the file):
//   u_i = u_ff_i + K_i ( sum_j a_ij ((x_j - x_ref_j) - (x_i - x_ref_i)) + a_0i (x_ref_i - x_i) )
//         + K_I_i z_i,
//   dz_i/dt = sum_j a_ij C (x_j - x_i) + a_0i (r - C x_i),
// K_i = agents[i].K (k x n, the coupling c included), K_I_i = agents[i].K_I (k x q) or none,
// u_ff_i = agents[i].u_ff or 0, x_ref_i = agents[i].x_ref or 0, a_ij = the weight of neighbour
// j in agents[i].neighbours (the agents i hears), a_0i = agents[i].pinning, r = reference, C the
// rows of `controlled` (the states the input drives). consensus: a_0i = 0, x_ref = u_ff = 0 and no
// z; tracking without feedforward: x_ref_i = C^T r for all i; with feedforward: x_ref_i, u_ff_i
// the agent's own steady state holding C x = r. This is the law `mfdc control` simulates
// (graphs/network_simulation.h, the protocol of graphs/consensus_design.h).

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "graphs/consensus_design.h"
#include "graphs/graph.h"

namespace mfdc::cli {

/// A controller for a network of named agents (index i = position in `names`).
struct DeployedController {
  Protocol protocol = Protocol::kConsensus;
  std::vector<std::string> names, states, inputs;
  std::vector<int> controlled;
  double reference = 0;           // r (tracking)
  Graph graph;                    // on the agents 0..N-1, named
  Eigen::VectorXd pinning;        // a_0i (tracking), else zeros
  GainDesign design;              // K per agent (coupling included), integral_gain (k_I, one input)
  std::vector<Eigen::VectorXd> x_ref, u_ff;  // feedforward steady states, else empty
  std::string design_message;
  ProtocolOptions ProtocolFor() const;  // the protocol options this controller runs
};

/// Writes `path` atomically, streaming the agents (one line each), so its size is bounded only by
/// the disk.
void WriteGainsFile(const std::string& path, const DeployedController& controller);

/// Reads a gains file for the agents `names` (a scenario's, in its order): the file's agents are
/// matched by name and reordered to `names`, the graph relabelled with them. Throws InputError
/// naming `path` and the JSON field: a missing or malformed key, an agent of `names` the file lacks
/// (or one more), a gain of the wrong shape for `num_states` states and `num_inputs` inputs, a
/// neighbour that is no agent.
DeployedController ReadGainsFile(const std::string& path, const std::vector<std::string>& names, Eigen::Index num_states,
                                 Eigen::Index num_inputs);

/// ReadGainsFile of the file's parsed JSON `j`, read from `path`.
DeployedController GainsFromJson(const nlohmann::json& j, const std::string& path, const std::vector<std::string>& names,
                                 Eigen::Index num_states, Eigen::Index num_inputs);

}  // namespace mfdc::cli
