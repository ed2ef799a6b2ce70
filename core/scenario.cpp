#include "core/scenario.h"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <set>

#include "core/atomic_file.h"
#include "core/counter_random.h"
#include "core/echo.h"
#include "core/error.h"
#include "core/integrators.h"
#include "core/json_input.h"

namespace mfdc {

namespace {

// Random inputs come from a counter-based generator, so they can be evaluated at any sample.
constexpr auto Mix = SplitMix64;

double Uniform(std::uint64_t seed, std::uint64_t agent, std::uint64_t input, std::uint64_t index) {
  const std::uint64_t h = Mix(Mix(Mix(Mix(seed) ^ agent) ^ (input + 0x51ed27ULL)) ^ index);
  return static_cast<double>(h >> 11) * 0x1.0p-53;  // [0, 1)
}

std::vector<std::string> Names(const nlohmann::json& j, const char* key, std::vector<std::string> fallback,
                               const std::string& where) {
  return j.contains(key) ? StringList(j[key], Member(where, key), 1000) : fallback;
}

std::uint64_t Seed(const nlohmann::json& value, const std::string& where) {
  return static_cast<std::uint64_t>(Integer(value, where, 0, std::numeric_limits<long long>::max()));
}

}  // namespace

double InputSchedule::Value(double t, int agent, int input) const {
  for (size_t s = 0; s < segments_.size(); ++s) {
    const InputSegment& seg = segments_[s];
    const bool last = s + 1 == segments_.size();
    if (t < seg.t_start || t > seg.t_end || (t == seg.t_end && !last)) continue;
    const double tau = t - seg.t_start;
    switch (seg.type) {
      case InputSegment::Type::kZero: return 0.0;
      case InputSegment::Type::kStep: return seg.value;
      case InputSegment::Type::kSinusoid:
        return seg.offset + seg.amplitude * std::sin(2 * std::numbers::pi * seg.frequency * tau + seg.phase);
      case InputSegment::Type::kRandom: {
        // A tiny guard so a sample time that lands on a hold boundary up to rounding belongs to the new hold.
        const auto index = static_cast<std::uint64_t>(std::floor(tau / seg.hold + 1e-9));
        return seg.amplitude * (2 * Uniform(seg.seed, static_cast<std::uint64_t>(agent), static_cast<std::uint64_t>(input), index) - 1);
      }
    }
  }
  return 0.0;
}

Eigen::Index Scenario::NumSamples() const { return static_cast<Eigen::Index>(std::llround(duration / sample_time)) + 1; }

Scenario Scenario::FromJson(const nlohmann::json& j, const std::string& source) {
  const std::string top = source + ":";
  if (!j.is_object()) throw InputError(fmt::format("{}: expected a JSON object, found {}", source, Found(j)));
  if (!j.contains("format") || j["format"] != "mfdc-scenario/1") {
    throw InputError(fmt::format("{}: format: expected \"mfdc-scenario/1\", found {}", source,
                                 j.contains("format") ? Found(j["format"]) : "nothing"));
  }
  Scenario sc;
  sc.sample_time = NumberOr(j, "sample_time", sc.sample_time, top);
  sc.duration = NumberOr(j, "duration", sc.duration, top);
  if (j.contains("substeps")) sc.substeps = static_cast<int>(Integer(j["substeps"], Member(top, "substeps"), 1, kMaxSubsteps));
  if (!(sc.sample_time > 0)) throw InputError(fmt::format("{}: sample_time: expected > 0, found {}", source, sc.sample_time));
  if (!(sc.duration > 0)) throw InputError(fmt::format("{}: duration: expected > 0, found {}", source, sc.duration));
  if (sc.duration / sc.sample_time > 2e9) {
    throw InputError(fmt::format("{}: duration / sample_time: expected at most 2e9 samples, found {:.3g}", source,
                                 sc.duration / sc.sample_time));
  }
  if (j.contains("noise")) {
    const std::string where = Member(top, "noise");
    RequireObject(j["noise"], where);
    sc.noise_std = NumberOr(j["noise"], "std", 0.0, where);
    if (j["noise"].contains("seed")) sc.noise_seed = Seed(j["noise"]["seed"], Member(where, "seed"));
    if (sc.noise_std < 0) throw InputError(fmt::format("{}.std: expected >= 0, found {}", where, sc.noise_std));
  }
  if (j.contains("identification")) {
    const std::string where = Member(top, "identification");
    RequireObject(j["identification"], where);
    sc.identification_t_end = NumberOr(j["identification"], "t_end", 0.0, where);
    if (j["identification"].contains("t_end") && !(sc.identification_t_end > 0 && sc.identification_t_end <= sc.duration)) {
      throw InputError(fmt::format("{}.t_end: expected a time in (0, duration = {:g}], found {}", where, sc.duration,
                                   sc.identification_t_end));
    }
  }
  std::vector<InputSegment> segments;
  if (j.contains("inputs_schedule")) {
    if (!j["inputs_schedule"].is_array()) {
      throw InputError(
          fmt::format("{}: inputs_schedule: expected a list of segments, found {}", source, Found(j["inputs_schedule"])));
    }
    for (size_t s = 0; s < j["inputs_schedule"].size(); ++s) {
      const auto& js = j["inputs_schedule"][s];
      const std::string where = fmt::format("{}: inputs_schedule[{}]", source, s);
      RequireObject(js, where);
      InputSegment seg;
      const std::string type = js.contains("type") ? String(js["type"], Member(where, "type")) : "";
      const auto segment_type = FindEnum<InputSegment::Type>(type);
      if (!segment_type) {
        throw InputError(
            fmt::format("{}.type: expected {}, found '{}'", where, EnumChoices<InputSegment::Type>(), Echo(type)));
      }
      seg.type = *segment_type;
      seg.t_start = NumberOr(js, "t_start", 0.0, where);
      seg.t_end = NumberOr(js, "t_end", sc.duration, where);
      seg.amplitude = NumberOr(js, "amplitude", 1.0, where);
      seg.hold = NumberOr(js, "hold", 1.0, where);
      seg.frequency = NumberOr(js, "frequency", 1.0, where);
      seg.phase = NumberOr(js, "phase", 0.0, where);
      seg.offset = NumberOr(js, "offset", 0.0, where);
      seg.value = NumberOr(js, "value", 0.0, where);
      if (js.contains("seed")) seg.seed = Seed(js["seed"], Member(where, "seed"));
      if (!(seg.t_end > seg.t_start)) throw InputError(fmt::format("{}: t_end = {} must exceed t_start = {}", where, seg.t_end, seg.t_start));
      // The hold index of a sample must fit in 64 bits: at most 1e15 holds.
      if (!(seg.hold > 0 && (seg.t_end - seg.t_start) / seg.hold <= 1e15)) {
        throw InputError(fmt::format("{}.hold: expected > 0 and at least (t_end - t_start) / 1e15, found {}", where, seg.hold));
      }
      segments.push_back(seg);
    }
  }
  sc.inputs = InputSchedule(std::move(segments));
  const auto states = Names(j, "states", {"x1", "x2"}, top);
  const auto inputs = Names(j, "inputs", {"u"}, top);
  sc.state_names = states;
  sc.input_names = inputs;
  if (j.contains("population")) {
    if (j.contains("agents")) throw InputError(fmt::format("{}: give either 'agents' or 'population', not both", source));
    const auto& jp = j["population"];
    const std::string where = fmt::format("{}: population", source);
    RequireObject(jp, where);
    AgentPopulation pop;
    if (!jp.contains("count")) {
      throw InputError(fmt::format("{}.count: expected an integer in 1..2147483647, found nothing", where));
    }
    pop.count = static_cast<Eigen::Index>(Integer(jp["count"], Member(where, "count"), 1, 2147483647LL));
    nlohmann::json base = jp;
    base["model"] = "linear";
    const AgentDynamics d = AgentDynamics::FromJson(base, where);
    pop.A = d.A;
    pop.B = d.B;
    pop.spread = NumberOr(jp, "spread", pop.spread, where);
    pop.x0_amplitude = NumberOr(jp, "x0_amplitude", pop.x0_amplitude, where);
    if (!(pop.spread >= 0 && pop.spread < 1)) throw InputError(fmt::format("{}.spread = {}: expected a number in [0, 1)", where, pop.spread));
    if (!(pop.x0_amplitude >= 0)) throw InputError(fmt::format("{}.x0_amplitude = {}: expected >= 0", where, pop.x0_amplitude));
    if (jp.contains("seed")) pop.seed = Seed(jp["seed"], Member(where, "seed"));
    if (static_cast<Eigen::Index>(states.size()) != pop.A.rows() || static_cast<Eigen::Index>(inputs.size()) != pop.B.cols()) {
      throw InputError(fmt::format("{}: {} state and {} input names for agents with {} states and {} inputs", where, states.size(),
                                   inputs.size(), pop.A.rows(), pop.B.cols()));
    }
    sc.population = pop;
    if (pop.count <= kExpandedPopulation) {
      try {
        for (Eigen::Index i = 0; i < pop.count; ++i) sc.agents.push_back(pop.Agent(i, states, inputs));
      } catch (const NumericalError& e) {
        throw NumericalError(fmt::format("{}: {}", source, e.what()));  // a spread too wide for A
      }
    }
    return sc;
  }
  if (!j.contains("agents") || !j["agents"].is_array() || j["agents"].empty()) {
    throw InputError(fmt::format("{}: 'agents' must be a non-empty list (or give a 'population')", source));
  }
  std::set<std::string> seen;
  for (size_t a = 0; a < j["agents"].size(); ++a) {
    const auto& ja = j["agents"][a];
    const std::string where = fmt::format("{}: agents[{}]", source, a);
    RequireObject(ja, where);
    ScenarioAgent agent;
    agent.name = ja.contains("name") ? String(ja["name"], Member(where, "name")) : fmt::format("agent{}", a);
    if (!IsSafeFileName(agent.name)) {
      throw InputError(fmt::format("{}.name: expected {}, found '{}'", where, kSafeFileNameRule, Echo(agent.name)));
    }
    if (!seen.insert(agent.name).second) {
      throw InputError(fmt::format("{}.name: expected a name of its own, found '{}' twice", where, agent.name));
    }
    agent.dynamics = AgentDynamics::FromJson(ja, where);
    agent.states = Names(ja, "states", states, where);
    agent.inputs = Names(ja, "inputs", inputs, where);
    if (static_cast<int>(agent.states.size()) != agent.dynamics.num_states()) {
      throw InputError(fmt::format("{}: {} state names for a system with {} states", where, agent.states.size(),
                                   agent.dynamics.num_states()));
    }
    if (static_cast<int>(agent.inputs.size()) != agent.dynamics.num_inputs()) {
      throw InputError(fmt::format("{}: {} input names for a system with {} inputs", where, agent.inputs.size(),
                                   agent.dynamics.num_inputs()));
    }
    agent.x0 = Eigen::VectorXd::Zero(agent.dynamics.num_states());
    if (ja.contains("x0")) {
      const auto& x0 = ja["x0"];
      if (!x0.is_array() || static_cast<int>(x0.size()) != agent.dynamics.num_states()) {
        throw InputError(fmt::format("{}.x0: expected {} numbers", where, agent.dynamics.num_states()));
      }
      for (size_t i = 0; i < x0.size(); ++i) {
        if (!x0[i].is_number()) throw InputError(fmt::format("{}.x0[{}]: expected a number", where, i));
        agent.x0[static_cast<Eigen::Index>(i)] = x0[i].get<double>();
      }
    }
    sc.agents.push_back(std::move(agent));
  }
  return sc;
}

Scenario Scenario::Load(const std::string& path) {
  const nlohmann::json j = ReadJsonFile(path);
  try {
    return FromJson(j, path);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(fmt::format("{}: malformed scenario (json error {})", path, e.id));
  }
}

nlohmann::json Scenario::ToJson() const {
  nlohmann::json j;
  j["format"] = "mfdc-scenario/1";
  j["sample_time"] = sample_time;
  j["duration"] = duration;
  j["substeps"] = substeps;
  j["noise"] = {{"std", noise_std}, {"seed", noise_seed}};
  if (identification_t_end > 0) j["identification"] = {{"t_end", identification_t_end}};
  nlohmann::json segs = nlohmann::json::array();
  for (const auto& s : inputs.segments()) {
    nlohmann::json js = {{"type", NameOf(s.type)}, {"t_start", s.t_start}, {"t_end", s.t_end}};
    switch (s.type) {
      case InputSegment::Type::kZero: break;
      case InputSegment::Type::kStep: js["value"] = s.value; break;
      case InputSegment::Type::kSinusoid:
        js["amplitude"] = s.amplitude;
        js["frequency"] = s.frequency;
        js["phase"] = s.phase;
        js["offset"] = s.offset;
        break;
      case InputSegment::Type::kRandom:
        js["amplitude"] = s.amplitude;
        js["hold"] = s.hold;
        js["seed"] = s.seed;
        break;
    }
    segs.push_back(js);
  }
  j["inputs_schedule"] = segs;
  if (population) {
    const auto& p = *population;
    AgentDynamics base;  // the base agent's matrices in the agents' own JSON form, as FromJson reads them
    base.A = p.A;
    base.B = p.B;
    const nlohmann::json jb = base.ToJson();
    j["states"] = state_names;
    j["inputs"] = input_names;
    j["population"] = {{"count", p.count}, {"A", jb["A"]}, {"B", jb["B"]},
                       {"spread", p.spread}, {"seed", p.seed}, {"x0_amplitude", p.x0_amplitude}};
    return j;
  }
  nlohmann::json agents = nlohmann::json::array();
  for (const auto& a : this->agents) {
    nlohmann::json ja = a.dynamics.ToJson();
    ja["name"] = a.name;
    ja["x0"] = std::vector<double>(a.x0.data(), a.x0.data() + a.x0.size());
    ja["states"] = a.states;
    ja["inputs"] = a.inputs;
    agents.push_back(ja);
  }
  j["agents"] = agents;
  return j;
}

void Scenario::RequireExpanded(const std::string& what) const {
  if (static_cast<Eigen::Index>(agents.size()) != NumAgents()) {
    throw InputError(fmt::format("{}: a population of {} agents is kept compact (more than {}); {} needs explicit agents", what,
                                 NumAgents(), kExpandedPopulation, what));
  }
}

int AgentPopulation::Draw(Eigen::Index i, double* Ai, double* x0) const {
  const Eigen::Index n = A.rows(), k = B.cols();
  auto uniform = [&](std::uint64_t stream, Eigen::Index entry) {
    return 2 * Uniform(seed, static_cast<std::uint64_t>(i), stream, static_cast<std::uint64_t>(entry)) - 1;
  };
  for (int draw = 0; draw < 100; ++draw) {
    for (Eigen::Index r = 0; r < n; ++r)
      for (Eigen::Index c = 0; c < n; ++c) Ai[r * n + c] = A(r, c) * (1 + spread * uniform(0x9a7e0000ULL + static_cast<std::uint64_t>(draw), r * n + c));
    const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> M(Ai, n, n);
    bool stable, controllable;
    if (n == 2 && k == 1) {
      // Closed forms, no allocation (a million draws): both eigenvalues in the open left half
      // plane iff trace < 0 and det > 0; controllable iff det [B, A B] != 0 (relative to |B| |A B|).
      const double tr = M(0, 0) + M(1, 1), det = M(0, 0) * M(1, 1) - M(0, 1) * M(1, 0);
      stable = tr < 0 && det > 0;
      const double b0 = B(0, 0), b1 = B(1, 0), ab0 = M(0, 0) * b0 + M(0, 1) * b1, ab1 = M(1, 0) * b0 + M(1, 1) * b1;
      controllable = std::abs(b0 * ab1 - b1 * ab0) > 1e-12 * std::hypot(b0, b1) * std::hypot(ab0, ab1);
    } else {
      stable = Eigen::EigenSolver<Eigen::MatrixXd>(Eigen::MatrixXd(M), false).eigenvalues().real().maxCoeff() < 0;
      Eigen::MatrixXd ctrb(n, n * k);
      Eigen::MatrixXd AkB = B;
      for (Eigen::Index p = 0; p < n; ++p) {
        ctrb.middleCols(p * k, k) = AkB;
        AkB = M * AkB;
      }
      controllable = Eigen::FullPivLU<Eigen::MatrixXd>(ctrb).rank() == n;
    }
    if (!stable || !controllable) continue;
    for (Eigen::Index c = 0; c < n; ++c) x0[c] = x0_amplitude * uniform(0x7830ULL, c);
    return draw;
  }
  throw NumericalError(fmt::format("population agent {}: no stable, controllable draw in 100 (spread {:g} is too wide for A)", i, spread));
}

ScenarioAgent AgentPopulation::Agent(Eigen::Index i, const std::vector<std::string>& states,
                                     const std::vector<std::string>& inputs) const {
  ScenarioAgent a;
  a.name = fmt::format("agent{}", i);
  a.states = states;
  a.inputs = inputs;
  a.dynamics.type = AgentDynamics::Type::kLinear;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> Ai(A.rows(), A.cols());
  a.x0.resize(A.rows());
  Draw(i, Ai.data(), a.x0.data());
  a.dynamics.A = Ai;
  a.dynamics.B = B;
  return a;
}

std::vector<std::string> AgentLogColumns(const ScenarioAgent& agent) {
  std::vector<std::string> names{"t"};
  names.insert(names.end(), agent.states.begin(), agent.states.end());
  names.insert(names.end(), agent.inputs.begin(), agent.inputs.end());
  return names;
}

namespace {

// The sampling loop, on a fixed-size state for two-state agents (the common case: no loops, no
// heap) and a dynamic one otherwise.
template <typename Vector>
void SimulateInto(const Scenario& sc, int index, Eigen::Index m, Eigen::MatrixXd& log) {
  const ScenarioAgent& agent = sc.agents[static_cast<size_t>(index)];
  const int n = agent.dynamics.num_states(), k = agent.dynamics.num_inputs();
  Vector x = agent.x0;
  Eigen::VectorXd u(k);
  Rk4Workspace<Vector> work(n);
  const AgentDynamics& d = agent.dynamics;
  const bool linear2 = d.type == AgentDynamics::Type::kLinear && n == 2 && k == 1;
  const double a00 = linear2 ? d.A(0, 0) : 0, a01 = linear2 ? d.A(0, 1) : 0, a10 = linear2 ? d.A(1, 0) : 0,
               a11 = linear2 ? d.A(1, 1) : 0, b0 = linear2 ? d.B(0, 0) : 0, b1 = linear2 ? d.B(1, 0) : 0;
  const auto rhs = [&](const double* xs, const double* us, double* dx) {
    if (linear2) {
      dx[0] = a00 * xs[0] + a01 * xs[1] + b0 * us[0];
      dx[1] = a10 * xs[0] + a11 * xs[1] + b1 * us[0];
    } else {
      d.Evaluate(xs, us, dx);
    }
  };
  const double h = sc.sample_time, dt = h / sc.substeps;
  std::mt19937_64 rng(Mix(sc.noise_seed) ^ Mix(static_cast<std::uint64_t>(index) + 1));
  std::normal_distribution<double> noise(0.0, 1.0);
  for (Eigen::Index i = 0; i < m; ++i) {
    const double t = static_cast<double>(i) * h;
    for (int c = 0; c < k; ++c) u[c] = sc.inputs.Value(t, index, c);
    log(i, 0) = t;
    for (int c = 0; c < n; ++c) log(i, 1 + c) = x[c] + (sc.noise_std > 0 ? sc.noise_std * noise(rng) : 0.0);
    for (int c = 0; c < k; ++c) log(i, 1 + n + c) = u[c];
    if (i + 1 == m) break;
    Rk4Step(rhs, u.data(), dt, sc.substeps, x, work);  // input held over the sample (zero-order hold)
    if (!x.allFinite() || x.cwiseAbs().maxCoeff() > 1e12) {
      throw NumericalError(fmt::format("agent '{}' diverged at t = {:.6g} s (|x| = {:.3g})", agent.name, t + h,
                                       x.cwiseAbs().maxCoeff()));
    }
  }
}

}  // namespace

Eigen::MatrixXd SimulateAgent(const Scenario& sc, int index, Eigen::Index num_samples) {
  const ScenarioAgent& agent = sc.agents.at(static_cast<size_t>(index));
  const int n = agent.dynamics.num_states(), k = agent.dynamics.num_inputs();
  const Eigen::Index m = num_samples > 0 ? std::min(num_samples, sc.NumSamples()) : sc.NumSamples();
  Eigen::MatrixXd log(m, 1 + n + k);
  if (n == 2) {
    SimulateInto<Eigen::Vector2d>(sc, index, m, log);
  } else {
    SimulateInto<Eigen::VectorXd>(sc, index, m, log);
  }
  return log;
}

}  // namespace mfdc
