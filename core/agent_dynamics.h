#pragma once
// The true dynamics of one agent, dx/dt = f(x, u): a linear system (A, B), eq. (13) and (20)-(22),
// or one of the built-in nonlinear oscillators used to check that identification recovers
// nonlinear terms.
//
//   linear       dx/dt = A x + B u
//   duffing      dx1/dt = x2,  dx2/dt = -delta x2 - alpha x1 - beta x1^3 + gain u
//   van-der-pol  dx1/dt = x2,  dx2/dt = mu (1 - x1^2) x2 - x1 + gain u
//   pendulum     dx1/dt = x2,  dx2/dt = -omega2 sin(x1) - damping x2 + gain u

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>

#include "core/enum_names.h"

namespace mfdc {

struct AgentDynamics {
  enum class Type { kLinear, kDuffing, kVanDerPol, kPendulum };
  Type type = Type::kLinear;
  Eigen::MatrixXd A, B;  // kLinear: n x n and n x k
  // Nonlinear oscillators (two states, one input). Defaults give a lightly damped, clearly
  // nonlinear response for inputs of amplitude ~1.
  double alpha = 1.0, beta = 1.0, delta = 0.2;  // duffing
  double mu = 1.0;                              // van der pol
  double omega2 = 4.0, damping = 0.1;           // pendulum
  double gain = 1.0;                            // input gain of the nonlinear oscillators

  int num_states() const;
  int num_inputs() const;
  void Evaluate(const double* x, const double* u, double* dx) const;

  /// True coefficients of each state's equation by canonical term name (for checking
  /// identification), e.g. {"x1": {"x1": -0.1, "x2": 2, "u": 1}, ...} over the given names.
  nlohmann::json TrueCoefficients(const std::vector<std::string>& states, const std::vector<std::string>& inputs) const;

  /// {"model": "linear", "A": [[...]], "B": [[...]]} or {"model": "duffing", "alpha": ..}.
  /// Throws InputError naming `where` (e.g. "scenario.json: agents[2]") and the key.
  static AgentDynamics FromJson(const nlohmann::json& j, const std::string& where);
  nlohmann::json ToJson() const;
};
/// The "model" key's values.
template <>
struct EnumNames<AgentDynamics::Type> {
  using Type = AgentDynamics::Type;
  static constexpr EnumName<Type> kTable[] = {{Type::kLinear, "linear"},
                                              {Type::kDuffing, "duffing"},
                                              {Type::kVanDerPol, "van-der-pol"},
                                              {Type::kPendulum, "pendulum"}};
};

}  // namespace mfdc
