#include "core/agent_dynamics.h"

#include <fmt/format.h>

#include <cmath>

#include "core/echo.h"
#include "core/error.h"
#include "core/json_input.h"
#include "core/json_matrix.h"

namespace mfdc {

int AgentDynamics::num_states() const { return type == Type::kLinear ? static_cast<int>(A.rows()) : 2; }
int AgentDynamics::num_inputs() const { return type == Type::kLinear ? static_cast<int>(B.cols()) : 1; }

void AgentDynamics::Evaluate(const double* x, const double* u, double* dx) const {
  switch (type) {
    case Type::kLinear: {
      const Eigen::Index n = A.rows(), k = B.cols();
      for (Eigen::Index i = 0; i < n; ++i) {
        double s = 0;
        for (Eigen::Index j = 0; j < n; ++j) s += A(i, j) * x[j];
        for (Eigen::Index j = 0; j < k; ++j) s += B(i, j) * u[j];
        dx[i] = s;
      }
      return;
    }
    case Type::kDuffing:
      dx[0] = x[1];
      dx[1] = -delta * x[1] - alpha * x[0] - beta * x[0] * x[0] * x[0] + gain * u[0];
      return;
    case Type::kVanDerPol:
      dx[0] = x[1];
      dx[1] = mu * (1 - x[0] * x[0]) * x[1] - x[0] + gain * u[0];
      return;
    case Type::kPendulum:
      dx[0] = x[1];
      dx[1] = -omega2 * std::sin(x[0]) - damping * x[1] + gain * u[0];
      return;
  }
}

nlohmann::json AgentDynamics::TrueCoefficients(const std::vector<std::string>& s, const std::vector<std::string>& in) const {
  nlohmann::json j = nlohmann::json::object();
  auto put = [&](int state, const std::string& term, double value) {
    if (value != 0.0) j[s[static_cast<size_t>(state)]][term] = value;
  };
  for (const auto& name : s) j[name] = nlohmann::json::object();
  switch (type) {
    case Type::kLinear:
      for (Eigen::Index i = 0; i < A.rows(); ++i) {
        for (Eigen::Index c = 0; c < A.cols(); ++c) put(static_cast<int>(i), s[static_cast<size_t>(c)], A(i, c));
        for (Eigen::Index c = 0; c < B.cols(); ++c) put(static_cast<int>(i), in[static_cast<size_t>(c)], B(i, c));
      }
      break;
    case Type::kDuffing:
      put(0, s[1], 1.0);
      put(1, s[1], -delta);
      put(1, s[0], -alpha);
      put(1, fmt::format("{}^3", s[0]), -beta);
      put(1, in[0], gain);
      break;
    case Type::kVanDerPol:
      put(0, s[1], 1.0);
      put(1, s[1], mu);
      put(1, fmt::format("{}^2*{}", s[0], s[1]), -mu);
      put(1, s[0], -1.0);
      put(1, in[0], gain);
      break;
    case Type::kPendulum:
      put(0, s[1], 1.0);
      put(1, fmt::format("sin({})", s[0]), -omega2);
      put(1, s[1], -damping);
      put(1, in[0], gain);
      break;
  }
  return j;
}

AgentDynamics AgentDynamics::FromJson(const nlohmann::json& j, const std::string& where) {
  RequireObject(j, where);
  AgentDynamics d;
  const std::string model = j.contains("model") ? String(j["model"], Member(where, "model")) : "linear";
  const auto type = FindEnum<Type>(model);
  if (!type) throw InputError(fmt::format("{}.model: expected {}, found '{}'", where, EnumChoices<Type>(), Echo(model)));
  d.type = *type;
  if (d.type == Type::kLinear) {
    if (!j.contains("A") || !j.contains("B")) throw InputError(fmt::format("{}: a linear agent needs 'A' and 'B'", where));
    d.A = MatrixFromJson(j["A"], where + ".A");
    d.B = MatrixFromJson(j["B"], where + ".B");
    if (d.A.rows() != d.A.cols()) throw InputError(fmt::format("{}.A: is {}x{}, expected square", where, d.A.rows(), d.A.cols()));
    if (d.B.rows() != d.A.rows()) {
      throw InputError(fmt::format("{}.B: has {} rows, expected {} (the rows of A)", where, d.B.rows(), d.A.rows()));
    }
  }
  d.alpha = NumberOr(j, "alpha", d.alpha, where);
  d.beta = NumberOr(j, "beta", d.beta, where);
  d.delta = NumberOr(j, "delta", d.delta, where);
  d.mu = NumberOr(j, "mu", d.mu, where);
  d.omega2 = NumberOr(j, "omega2", d.omega2, where);
  d.damping = NumberOr(j, "damping", d.damping, where);
  d.gain = NumberOr(j, "gain", d.gain, where);
  return d;
}

nlohmann::json AgentDynamics::ToJson() const {
  nlohmann::json j;
  switch (type) {
    case Type::kLinear:
      j["model"] = NameOf(type);
      j["A"] = MatrixToJson(A);
      j["B"] = MatrixToJson(B);
      break;
    case Type::kDuffing: j = {{"model", NameOf(type)}, {"alpha", alpha}, {"beta", beta}, {"delta", delta}, {"gain", gain}}; break;
    case Type::kVanDerPol: j = {{"model", NameOf(type)}, {"mu", mu}, {"gain", gain}}; break;
    case Type::kPendulum: j = {{"model", NameOf(type)}, {"omega2", omega2}, {"damping", damping}, {"gain", gain}}; break;
  }
  return j;
}

}  // namespace mfdc
