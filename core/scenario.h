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
// Segments: {"type": "random", "t_start": 0, "t_end": 25, "hold": 0.5, "amplitude": 1, "seed": 7}
// (piecewise constant, uniform in [-amplitude, amplitude], redrawn every `hold` seconds, a
// different stream per agent and input), {"type": "sinusoid", "t_start", "t_end", "amplitude",
// "frequency" (Hz), "phase" (rad), "offset"}, {"type": "step", "t_start", "t_end", "value"},
// {"type": "zero", "t_start", "t_end"}. Outside every segment the input is 0.

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/agent_dynamics.h"

namespace mfdc {

struct InputSegment {
  enum class Type { kZero, kStep, kSinusoid, kRandom };
  Type type = Type::kZero;
  double t_start = 0, t_end = 0;
  double amplitude = 1, hold = 1, frequency = 1, phase = 0, offset = 0, value = 0;
  std::uint64_t seed = 1;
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

struct Scenario {
  double sample_time = 5e-5;
  double duration = 50;
  int substeps = 1;
  double noise_std = 0;
  std::uint64_t noise_seed = 1;
  double identification_t_end = 0;  // 0: the whole log
  InputSchedule inputs;
  std::vector<ScenarioAgent> agents;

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
