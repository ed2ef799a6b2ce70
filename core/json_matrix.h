#pragma once
// Matrices in JSON as a list of rows, e.g. [[1, 0], [0, 1]]: scenario agents, network.json's
// inner couplings and true dynamics.

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>

namespace mfdc {

/// Parses a list of equal-length rows of finite numbers; throws InputError naming `where` (and the
/// row or entry) otherwise.
Eigen::MatrixXd MatrixFromJson(const nlohmann::json& j, const std::string& where);

/// The rows of M as nested arrays (a negative zero written as 0).
nlohmann::json MatrixToJson(const Eigen::Ref<const Eigen::MatrixXd>& M);

}  // namespace mfdc
