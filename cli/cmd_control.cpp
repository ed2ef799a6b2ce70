// mfdc scenario | control
#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <chrono>
#include <filesystem>
#include <random>

#include "cli/commands.h"
#include "cli/control_run.h"
#include "cli/options.h"
#include "core/atomic_file.h"
#include "core/error.h"
#include "graphs/graph_spec.h"

#ifndef MFDC_DATA_DIR
#define MFDC_DATA_DIR "data"
#endif

namespace mfdc::cli {

namespace {

std::vector<double> ParseNumbers(const std::string& s, const std::string& option) {
  std::vector<double> v;
  for (const auto& item : SplitList(s)) {
    try {
      size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size() || !std::isfinite(v.back())) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw InputError(fmt::format("{} {}: expected comma-separated numbers, found '{}'", option, s, item));
    }
  }
  return v;
}

}  // namespace

Command AddScenarioCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("scenario", "Write a heterogeneous population of damped oscillators");
  auto agents = std::make_shared<long>(0);
  auto spread = std::make_shared<double>(0.3);
  auto seed = std::make_shared<std::uint64_t>(1);
  auto out = std::make_shared<std::string>();
  auto base = std::make_shared<std::string>(std::string(MFDC_DATA_DIR) + "/paper/scenario.json");
  sub->add_option("--agents", *agents, "Number of agents")->required();
  sub->add_option("--spread", *spread, "Each entry of A_i is oscillator 1's times 1 + S U(-1, 1)")->capture_default_str();
  sub->add_option("--seed", *seed, "Random seed")->capture_default_str();
  sub->add_option("--base", *base, "Scenario whose sample time, duration and inputs are reused")->capture_default_str();
  sub->add_option("--out", *out, "Scenario JSON to write")->required();
  return [=] {
    if (*agents < 1) throw InputError(fmt::format("--agents {}: expected at least 1", *agents));
    if (!(*spread >= 0 && *spread < 1)) throw InputError(fmt::format("--spread {}: expected a number in [0, 1)", *spread));
    Scenario sc = Scenario::Load(*base);
    const Eigen::Matrix2d A1 = (Eigen::Matrix2d() << -0.1, 2, -2, -0.1).finished();
    const Eigen::Vector2d B(1, 0);
    std::mt19937_64 rng(*seed);
    std::uniform_real_distribution<double> U(-1, 1);
    sc.agents.clear();
    int redrawn = 0;
    for (long i = 0; i < *agents; ++i) {
      ScenarioAgent a;
      a.name = fmt::format("agent{}", i);
      a.states = {"x1", "x2"};
      a.inputs = {"u"};
      a.dynamics.type = AgentDynamics::Type::kLinear;
      for (;;) {  // redraw until stable and controllable
        Eigen::Matrix2d A;
        for (int r = 0; r < 2; ++r)
          for (int c = 0; c < 2; ++c) A(r, c) = A1(r, c) * (1 + *spread * U(rng));
        const bool stable = Eigen::EigenSolver<Eigen::Matrix2d>(A).eigenvalues().real().maxCoeff() < 0;
        Eigen::Matrix2d ctrb;
        ctrb << B, A * B;
        const bool controllable = std::abs(ctrb.determinant()) > 1e-6;
        if (stable && controllable) {
          a.dynamics.A = A;
          break;
        }
        ++redrawn;
      }
      a.dynamics.B = B;
      a.x0 = Eigen::Vector2d(U(rng), U(rng));
      sc.agents.push_back(std::move(a));
    }
    WriteFileAtomically(*out, sc.ToJson().dump(1) + "\n");
    fmt::print("{}: {} agents (spread {:g}, seed {}; {} draws redone for stability or controllability)\n", *out, *agents, *spread,
               *seed, redrawn);
    return 0;
  };
}

Command AddControlCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("control", "Design and simulate distributed consensus / tracking on learned models");
  struct Args {
    std::string scenario, models, graph = "ring", protocol = "consensus", design = "riccati", out, gain;
    long leader = 0;
    double reference = 1.0, t_end = 60, step = 1e-3, coupling_factor = 1.0, integral_gain = 0.5;
    bool feedforward = false, integral = false, common_gain = false;
    std::string dynamics = "both";
    std::uint64_t seed = 1;
    long every = 0;
  };
  auto a = std::make_shared<Args>();
  sub->add_option("--scenario", a->scenario, "Scenario JSON (true dynamics, initial states, input for identification)")->required();
  sub->add_option("--models", a->models, "Folder of learned models <agent>.json (default: identify each agent first)");
  sub->add_option("--graph", a->graph, "path, ring, star, complete, grid:RxC, er:p=P, ws:k=K,p=P, ba:m=M or an edge-list CSV")
      ->capture_default_str();
  sub->add_option("--protocol", a->protocol, "none, consensus (14) or tracking (19)")->capture_default_str();
  sub->add_option("--design", a->design, "riccati or paper16")->capture_default_str();
  sub->add_option("--gain", a->gain, "One common gain K1,K2,... for every agent (skips the design)");
  sub->add_option("--coupling-factor", a->coupling_factor, "c = factor / (2 lambda)")->capture_default_str();
  sub->add_flag("--common-gain", a->common_gain, "One Riccati P from the mean model instead of one per agent");
  sub->add_option("--leader", a->leader, "Agent that hears the reference (tracking)")->capture_default_str();
  sub->add_option("--reference", a->reference, "Reference x_0 of the controlled variable (tracking)")->capture_default_str();
  sub->add_flag("--feedforward", a->feedforward, "Steady input from the learned model (zero tracking offset)");
  sub->add_flag("--integral", a->integral, "Integral action on the tracking error");
  sub->add_option("--integral-gain", a->integral_gain, "Bandwidth of the integral loop [1/s]: k_I = gain / (static gain of the agent)")->capture_default_str();
  sub->add_option("--dynamics", a->dynamics, "true, learned or both")->capture_default_str();
  sub->add_option("--t-end", a->t_end, "Simulated time [s]")->capture_default_str();
  sub->add_option("--step", a->step, "RK4 step [s]")->capture_default_str();
  sub->add_option("--every", a->every, "Record every K-th step (0: about 20,000 samples)")->capture_default_str();
  sub->add_option("--seed", a->seed, "Seed of random graphs")->capture_default_str();
  sub->add_option("--out", a->out, "Output folder")->required();
  return [=] {
    using Clock = std::chrono::steady_clock;
    const auto t_start = Clock::now();
    auto since = [](Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); };
    ControlRunOptions o;
    o.protocol.protocol = ParseProtocol(a->protocol);
    o.protocol.reference = a->reference;
    o.protocol.feedforward = a->feedforward;
    o.protocol.integral = a->integral;
    o.protocol.integral_gain = a->integral_gain;
    o.protocol.leaders = {a->leader};
    if (!a->gain.empty()) {
      const auto g = ParseNumbers(a->gain, "--gain");
      o.design.method = GainDesignMethod::kGiven;
      o.design.given_gain = Eigen::Map<const Eigen::RowVectorXd>(g.data(), static_cast<Eigen::Index>(g.size()));
    } else {
      o.design.method = ParseGainDesign(a->design);
    }
    o.design.coupling_factor = a->coupling_factor;
    o.design.common_gain = a->common_gain;
    if (a->dynamics != "true" && a->dynamics != "learned" && a->dynamics != "both") {
      throw InputError(fmt::format("--dynamics {}: expected true, learned or both", a->dynamics));
    }
    o.simulate_true = a->dynamics != "learned";
    o.simulate_learned = a->dynamics != "true";
    o.simulation.t_end = a->t_end;
    o.simulation.step = a->step;
    std::string error;
    if (!o.simulation.IsValid(&error)) throw InputError("--" + error);
    const auto steps = static_cast<Eigen::Index>(std::llround(a->t_end / a->step));

    auto t0 = Clock::now();
    const Scenario sc = Scenario::Load(a->scenario);
    const double t_scenario = since(t0);
    // Default decimation: at most 20,000 samples and about 4 million recorded values, so the
    // trajectories of a large network stay a file one can open.
    const auto values_per_sample = static_cast<Eigen::Index>(2 * sc.agents.size() * (sc.agents[0].states.size() + 1));
    o.simulation.record_every = a->every > 0 ? a->every : std::max<Eigen::Index>({1, steps / 20000, steps * values_per_sample / 4000000});
    if (a->leader < 0 || a->leader >= static_cast<long>(sc.agents.size())) {
      throw InputError(fmt::format("--leader {}: expected an agent index in 0..{}", a->leader, sc.agents.size() - 1));
    }
    for (const auto& agent : sc.agents) {
      if (agent.states.size() != sc.agents[0].states.size() || agent.inputs.size() != 1) {
        throw InputError(fmt::format("{}: agent '{}': every agent of a network needs the same number of states and one input",
                                     a->scenario, agent.name));
      }
    }
    std::vector<std::string> names;
    for (const auto& agent : sc.agents) names.push_back(agent.name);
    t0 = Clock::now();
    const Graph graph = MakeGraph(a->graph, static_cast<Eigen::Index>(sc.agents.size()), a->seed, names);
    const double t_graph = since(t0);
    t0 = Clock::now();
    const std::vector<SparseModel> learned = LearnedModels(sc, a->models, IdentifyOptions{});
    const double t_identify = since(t0);
    ControlRunResult run = RunControl(o, sc, graph, learned);
    run.seconds["scenario"] = t_scenario;
    run.seconds["graph"] = t_graph;
    run.seconds["identify"] = t_identify;
    run.seconds["total"] = since(t_start);
    nlohmann::json metrics = run.Metrics(graph, sc.agents);
    metrics["protocol"] = a->protocol;
    metrics["design"] = a->gain.empty() ? a->design : "given";
    metrics["status"] = run.ok() ? "ok" : run.Problem();
    namespace fs = std::filesystem;
    WriteTrajectories((fs::path(a->out) / "trajectories.csv").string(), run, sc);
    WriteFileAtomically((fs::path(a->out) / "metrics.json").string(), metrics.dump(2) + "\n");
    fmt::print("{}\n{}\n", run.design.message, run.verify_true.message);
    fmt::print("disagreement ratio {:.3e}, decay rate: eigenvalues {:.4g}, fit {:.4g}; settling time {:.3g} s",
               run.metrics_true.disagreement_ratio, run.verify_true.decay_rate, run.metrics_true.decay_rate_fit,
               run.metrics_true.settling_time);
    if (o.protocol.protocol == Protocol::kTracking) {
      fmt::print("; tracking error {:.3e} (steady offset {:.3e})", run.metrics_true.tracking_error, run.metrics_true.offset);
    }
    fmt::print("; learned vs true max |dx| {:.3e}\nwrote {}/metrics.json, {}/trajectories.csv\n", run.learned_vs_true_max_abs, a->out,
               a->out);
    if (!run.ok()) throw NumericalError(run.Problem());
    return 0;
  };
}

}  // namespace mfdc::cli
