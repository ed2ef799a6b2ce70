#pragma once
// network.json, as `control --logs DIR` writes it beside the agents' logs (cli/control_run.h,
// WriteNetworkLogs) and `network-identify --logs DIR` reads it: the inner couplings Gamma_i of
// the consensus closed loop dx_i = A_i x_i + B_i e_i + sum_j a_ij Gamma_i (x_j - x_i), and the
// true agents {A_i, B_i} the identified ones are compared with. The other keys (agents, states,
// sample_time, excitation, ...) describe the run and are not read here (network-identify checks
// `agents` against its logs).

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace mfdc {

struct NetworkFile {
  /// "inner_coupling": one n x n matrix for every agent, or a list of one per agent, null (nullopt
  /// here) for an agent whose gain is not linear; empty when the file has none.
  std::vector<std::optional<Eigen::MatrixXd>> inner_coupling;
  /// "true_dynamics": per agent {"A": n x n, "B": n x k}, or null for a nonlinear agent (nullopt
  /// here); empty when the file has none.
  struct Linear {
    Eigen::MatrixXd A, B;
  };
  std::vector<std::optional<Linear>> true_dynamics;
};

/// Reads the keys above from the parsed file (ParseJson, core/json_input.h); `source` names the
/// file in messages. Throws InputError "source: inner_coupling[i]: ..." for a value that is not an
/// object, a matrix that is not a list of equal rows of finite numbers, or a true agent without
/// "A" and "B" or of mismatched shapes.
NetworkFile NetworkFileFromJson(const nlohmann::json& j, const std::string& source);

}  // namespace mfdc
