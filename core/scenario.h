#pragma once
// A simulation scenario: agents (true dynamics and initial states), the input applied to them as
// a list of time segments, the sample time h and measurement noise. `SimulateAgent` produces the
// log an agent's sensors would record: fixed-step RK4 with zero-order-hold input.
//
// File format (JSON):
//   {"format": "mfdc-scenario/1",
//    "sample_time": 5e-5, "duration": 50, "substeps": 1,
//    "states": ["x1", "x2"], "inputs": ["u"],            (column names; agents may override)
//    "inputs_schedule": [ segment, ... ],                 (applied to every input of every agent)
//    "noise": {"std": 0, "seed": 1},                      (Gaussian, added to the logged states)
//    "identification": {"t_end": 25},                     (optional: training window for `paper`)
//    "agents": [{"name": "osc1", "model": "linear", "A": [[..]], "B": [[..]], "x0": [1, 0]}, ...]}
// or, instead of "agents", a seeded population of linear agents (a few hundred bytes for any size):
//    "population": {"count": 1000000, "A": [[..]], "B": [[..]], "spread": 0.3, "seed": 1,
//                   "x0_amplitude": 1}
// Agent i ("agent<i>") has A_i(r, c) = A(r, c) (1 + spread U), B_i = B and x0 uniform in
// [-x0_amplitude, x0_amplitude], U uniform in [-1, 1] from a counter-based generator of
// (seed, i, draw, entry): any agent is drawn on its own, in any order, on any machine. A draw
// that is unstable or uncontrollable is redrawn (draw 1, 2, ...).
// Segments: {"type": "random", "t_start": 0, "t_end": 25, "hold": 0.5, "amplitude": 1, "seed": 7}
// (piecewise constant, uniform in [-amplitude, amplitude], redrawn every `hold` seconds, a
// different stream per agent and input), {"type": "sinusoid", "t_start", "t_end", "amplitude",
// "frequency" (Hz), "phase" (rad), "offset"}, {"type": "step", "t_start", "t_end", "value"},
// {"type": "zero", "t_start", "t_end"}. Outside every segment the input is 0.

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "core/agent_dynamics.h"

namespace mfdc {

struct InputSegment {
  enum class Type { kZero, kStep, kSinusoid, kRandom };
  Type type = Type::kZero;
  double t_start = 0, t_end = 0;
  double amplitude = 1, hold = 1, frequency = 1, phase = 0, offset = 0, value = 0;
  std::uint64_t seed = 1;
};
template <>
struct EnumNames<InputSegment::Type> {
  using Type = InputSegment::Type;
  static constexpr EnumName<Type> kTable[] = {
      {Type::kZero, "zero"}, {Type::kStep, "step"}, {Type::kSinusoid, "sinusoid"}, {Type::kRandom, "random"}};
};

class InputSchedule {
 public:
  InputSchedule() = default;
  explicit InputSchedule(std::vector<InputSegment> segments) : segments_(std::move(segments)) {}
  /// Value of input `input` of agent `agent` at time t (the first segment with t_start <= t < t_end,
  /// the last segment also owning its t_end). Random values are a pure function of (seed, agent,
  /// input, hold index), so any sample can be evaluated on its own.
  double Value(double t, int agent, int input) const;
  const std::vector<InputSegment>& segments() const { return segments_; }

 private:
  std::vector<InputSegment> segments_;
};

struct ScenarioAgent {
  std::string name;
  AgentDynamics dynamics;
  Eigen::VectorXd x0;
  std::vector<std::string> states, inputs;  // column names
};

/// The seeded population of "population" above.
struct AgentPopulation {
  Eigen::Index count = 0;
  Eigen::MatrixXd A, B;  // the base agent, n x n and n x k
  double spread = 0.3;
  double x0_amplitude = 1;
  std::uint64_t seed = 1;
  /// Agent i's A_i (row-major, n^2 values) and x0 (n values); returns the number of redraws.
  /// Throws NumericalError when 100 draws give no stable, controllable agent.
  int Draw(Eigen::Index i, double* A_row_major, double* x0) const;
  /// Agent i as an explicit scenario agent.
  ScenarioAgent Agent(Eigen::Index i, const std::vector<std::string>& states,
                      const std::vector<std::string>& inputs) const;
};

struct Scenario {
  double sample_time = 5e-5;
  double duration = 50;
  int substeps = 1;
  double noise_std = 0;
  std::uint64_t noise_seed = 1;
  double identification_t_end = 0;  // 0: the whole log
  InputSchedule inputs;
  /// The agents. A population of at most kExpandedPopulation agents is also expanded here, so
  /// every command works on it; larger ones stay compact (NumAgents() > agents.size()) and only
  /// the commands that take populations accept them.
  std::vector<ScenarioAgent> agents;
  std::optional<AgentPopulation> population;
  std::vector<std::string> state_names, input_names;  // the scenario-level column names
  static constexpr Eigen::Index kExpandedPopulation = 20000;
  /// "substeps" is an integer in 1..kMaxSubsteps: RK4 steps per sample.
  static constexpr int kMaxSubsteps = 1000;

  Eigen::Index NumAgents() const { return population ? population->count : static_cast<Eigen::Index>(agents.size()); }
  /// Throws InputError (naming `what`) when the agents are a compact population only.
  void RequireExpanded(const std::string& what) const;

  /// Number of samples: round(duration / sample_time) + 1.
  Eigen::Index NumSamples() const;

  /// Parses and validates; throws InputError naming `source` and the key path.
  static Scenario FromJson(const nlohmann::json& j, const std::string& source);
  static Scenario Load(const std::string& path);
  nlohmann::json ToJson() const;
};

/// The log of agent `index`: columns t, states..., inputs... (samples x (1 + n + k)). States are
/// integrated with `substeps` RK4 steps per sample with the input held at its value at the
/// start of the sample (zero-order hold); noise, if any, is added to the logged states only.
/// Only the first num_samples samples when num_samples > 0. Throws NumericalError when the
/// trajectory diverges (non-finite or above 1e12).
Eigen::MatrixXd SimulateAgent(const Scenario& scenario, int index, Eigen::Index num_samples = -1);

/// Column names of that log.
std::vector<std::string> AgentLogColumns(const ScenarioAgent& agent);

}  // namespace mfdc
