// mfdc scenario | control
#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <optional>

#include "cli/commands.h"
#include "cli/control_request.h"
#include "cli/control_run.h"
#include "cli/gains_file.h"
#include "cli/options.h"
#include "core/atomic_file.h"
#include "core/error.h"
#include "core/echo.h"
#include "graphs/graph_spec.h"
#include "graphs/laplacian_spectrum.h"
#include "graphs/linear_network.h"
#ifdef MFDC_HAVE_MPI
#include "cli/control_distributed.h"
#include "distributed/mpi_context.h"
#endif

#ifndef MFDC_DATA_DIR
#define MFDC_DATA_DIR "data"
#endif

namespace mfdc::cli {

namespace {
// The control effort's estimated quadrature error, relative, above which `control` notes it.
constexpr double kEffortErrorNote = 1e-3;
// A steady tracking offset above this fraction of the reference gets a note on what removes it.
constexpr double kTrackingOffsetNote = 1e-2;
}  // namespace

Command AddScenarioCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("scenario", "Write a heterogeneous population of damped oscillators");
  sub->footer(
      "Examples:\n"
      "  mfdc scenario --agents 50 --spread 0.3 --out pop50.json\n"
      "  mfdc scenario --agents 1000000 --seed 1 --out pop1m.json");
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
    // A seeded population description (core/scenario.h): a few hundred bytes for any number of
    // agents, each agent drawn on demand.
    AgentPopulation pop;
    pop.count = *agents;
    pop.A = (Eigen::Matrix2d() << -0.1, 2, -2, -0.1).finished();  // the paper's oscillator 1, eq. (20)
    pop.B = Eigen::Vector2d(1, 0);
    pop.spread = *spread;
    pop.seed = *seed;
    sc.agents.clear();
    sc.population = pop;
    sc.state_names = {"x1", "x2"};
    sc.input_names = {"u"};
    int redrawn = 0;
    const Eigen::Index check = std::min<Eigen::Index>(pop.count, 100000);  // every draw below this is checked here
    double Ai[4], x0[2];
    for (Eigen::Index i = 0; i < check; ++i) redrawn += pop.Draw(i, Ai, x0);
    WriteFileAtomically(*out, sc.ToJson().dump(1) + "\n");
    fmt::print("{}: {} agents (spread {:g}, seed {}; {} of the first {} draws redone for stability or controllability)\n", *out,
               *agents, *spread, *seed, redrawn, check);
    return 0;
  };
}

namespace {

// What is controlled and how: the graph, the protocol and the gain design, or a gains file.
void AddControllerOptions(CLI::App* sub, ControlRequest* a) {
  sub->add_option("--scenario", a->scenario, "Scenario JSON (true dynamics, initial states, input for identification)")->required();
  sub->add_option("--models", a->models, "Folder of learned models <agent>.json (default: identify each agent first)");
  sub->add_option("--graph", a->graph, "path, ring, star, complete, grid:RxC, er:p=P, ws:k=K,p=P, ba:m=M, hubchain:m=M,l=L or an edge-list CSV")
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
  sub->add_option("--integral-weight", a->integral_weight, "LQI: weight of the integral of the tracking error in Q (default: chosen among 1, 10, 100, 1000 by the decay rate)");
  sub->add_option("--gains", a->gains,
                  "A controller to evaluate (gains.json from `mfdc design`): its gains and graph on the scenario's agents, "
                  "no design");
}

// The simulation and what it records. Returns --step's option (whether it was given matters).
CLI::Option* AddSimulationOptions(CLI::App* sub, ControlRequest* a) {
  sub->add_option("--dynamics", a->dynamics, "true, learned or both")->capture_default_str();
  sub->add_option("--t-end", a->t_end, "Simulated time [s]")->capture_default_str();
  sub->add_option("--integrator", a->integrator,
                  "rk4 (fixed step), dp45 (Dormand-Prince 5(4), adaptive) or taylor (adaptive Taylor series of the linear "
                  "closed loop: linear agents without --excitation)")
      ->capture_default_str();
  auto* step = sub->add_option("--step", a->step, "rk4: the step [s] (shortened when unstable on the closed loop, unless given)")
                   ->capture_default_str();
  sub->add_option("--rtol", a->rtol, "dp45, taylor: relative tolerance")->capture_default_str();
  sub->add_option("--atol", a->atol, "dp45, taylor: absolute tolerance")->capture_default_str();
  sub->add_option("--max-step", a->max_step, "dp45, taylor: the longest step [s], so records (one per step) are this dense (0: no bound)")
      ->default_str("none");
  sub->add_option("--trajectories", a->trajectories,
                  "all (every agent's states and inputs), summary (mean, min, max over agents) or auto (all up to 1000 agents)")
      ->capture_default_str();
  sub->add_option("--every", a->every, "Record every K-th step (0: about 20,000 samples)")->default_str("auto");
  sub->add_option("--seed", a->seed, "Seed of random graphs")->capture_default_str();
  sub->add_option("--out", a->out, "Output folder")->required();
  return step;
}

// The external input of the true run and the identification logs it can write.
void AddExcitationOptions(CLI::App* sub, ControlRequest* a) {
  sub->add_option("--excitation", a->excitation,
                  "RMS of a seeded multisine added to every agent's input (true and learned runs; 0: none)")
      ->default_str("none");
  sub->add_option("--excitation-seed", a->excitation_seed, "Seed of the excitation's frequencies and phases")->capture_default_str();
  sub->add_option("--excitation-components", a->excitation_components, "Sines per agent and input")->capture_default_str();
  sub->add_option("--excitation-band", a->excitation_band, "Frequency band MIN,MAX [rad/s] (log-uniform)")->capture_default_str();
  sub->add_option("--logs", a->logs,
                  "Folder for identification logs of the true run: agent_<i>.csv (t, states, e), graph.csv, network.json "
                  "(needs --excitation)");
  sub->add_option("--log-noise", a->log_noise, "Std of Gaussian noise on the logged states")->capture_default_str();
  sub->add_option("--log-noise-seed", a->log_noise_seed, "Seed of the log noise")->capture_default_str();
}

// MPI's options appear in the help only under a launcher with more than one rank; elsewhere they
// are hidden and refused when given.
std::vector<CLI::Option*> AddMpiOptions(CLI::App* sub, ControlRequest* a, bool under_mpi) {
  const std::string group = under_mpi ? "Parallel (MPI)" : "";
  return {sub->add_option("--partition", a->partition,
                          "Under MPI: how agents are split over ranks: contiguous (index blocks), metis (graph partitioner) or "
                          "auto (contiguous for path, ring, grid and ws graphs, metis otherwise)")
              ->capture_default_str()
              ->check(CLI::IsMember({"auto", "contiguous", "metis"}))
              ->group(group),
          sub->add_option("--halo", a->halo,
                          "Under MPI: what ranks exchange of a neighbour: projected (K x_j, k values) or states (x_j, n values)")
              ->capture_default_str()
              ->check(CLI::IsMember({"projected", "states"}))
              ->group(group)};
}

// The protocol and the gain design of the request, checked.
void ResolveController(const ControlRequest& a, ControlRunOptions* o) {
  o->protocol.protocol = ParseEnum<Protocol>(a.protocol, "--protocol");
  o->protocol.reference = a.reference;
  o->protocol.feedforward = a.feedforward;
  o->protocol.integral = a.integral;
  if (!(a.integral_weight >= 0 && std::isfinite(a.integral_weight))) {
    throw InputError(fmt::format("--integral-weight {}: expected a finite number > 0 (or 0: chosen)", a.integral_weight));
  }
  o->protocol.integral_weight = a.integral_weight;
  o->step_given = a.step_given;
  o->protocol.leaders = {a.leader};
  if (!a.gain.empty()) {
    const auto g = ParseNumberList(a.gain, "--gain");
    o->design.method = GainDesignMethod::kGiven;
    o->design.given_gain = Eigen::Map<const Eigen::RowVectorXd>(g.data(), static_cast<Eigen::Index>(g.size()));
  } else {
    o->design.method = ParseEnum<GainDesignMethod>(a.design, "--design");
  }
  o->design.coupling_factor = a.coupling_factor;
  o->design.common_gain = a.common_gain;
}

// The excitation and the logs of the request, checked against each other and the integrator.
void ResolveExcitation(const ControlRequest& a, ControlRunOptions* o, NetworkLogOptions* log_options) {
  o->excitation.amplitude = a.excitation;
  o->excitation.seed = a.excitation_seed;
  o->excitation.components = a.excitation_components;
  const auto band = ParseNumberList(a.excitation_band, "--excitation-band");
  if (band.size() != 2) throw InputError(fmt::format("--excitation-band {}: expected MIN,MAX in rad/s", a.excitation_band));
  o->excitation.min_frequency = band[0];
  o->excitation.max_frequency = band[1];
  std::string error;
  if (!o->excitation.IsValid(&error)) throw InputError(error);
  if (o->simulation.integrator == Integrator::kTaylor && (o->excitation.enabled() || a.integral)) {
    // Refused before any identification or design: the series needs an autonomous linear loop.
    throw InputError(fmt::format("--integrator taylor takes the linear closed loop without a time-dependent input: {} "
                                 "(use rk4 or dp45)",
                                 a.integral ? "--integral adds states it does not take" : "--excitation is given"));
  }
  if (!a.logs.empty() && !o->excitation.enabled()) {
    throw InputError(fmt::format("--logs {} needs --excitation AMP > 0: without an external input the closed loop's logs do "
                                 "not identify the network",
                                 a.logs));
  }
  log_options->noise_std = a.log_noise;
  log_options->noise_seed = a.log_noise_seed;
  if (!log_options->IsValid(&error)) throw InputError(error);
  if (!a.logs.empty() && o->protocol.integral) {
    throw InputError("--logs with --integral: integral action adds states the logs' closed-loop model does not describe");
  }
}

// Everything of the request that needs no file: the run's options, checked in the order a
// reader of the command line would.
ControlRunOptions ResolveControlRun(const ControlRequest& a, NetworkLogOptions* log_options) {
  ControlRunOptions o;
  ResolveController(a, &o);
  if (a.dynamics != "true" && a.dynamics != "learned" && a.dynamics != "both") {
    throw InputError(fmt::format("--dynamics {}: expected true, learned or both", a.dynamics));
  }
  o.simulate_true = a.dynamics != "learned";
  o.simulate_learned = a.dynamics != "true";
  if (a.trajectories != "all" && a.trajectories != "summary" && a.trajectories != "auto") {
    throw InputError(fmt::format("--trajectories {}: expected all, summary or auto", a.trajectories));
  }
  o.simulation = SimulationOf(a);
  ResolveExcitation(a, &o, log_options);
  if (o.simulation.integrator == Integrator::kRk4 && !(a.t_end / a.step <= kMaxRk4Steps)) {
    throw InputError(fmt::format("--t-end {:g} / --step {:g}: expected at most {:g} RK4 steps, found {:.3g}; give a longer "
                                 "--step, a shorter --t-end or --integrator dp45",
                                 a.t_end, a.step, kMaxRk4Steps, a.t_end / a.step));
  }
  return o;
}

// How densely the run records: every --every-th step, or by default at most 20,000 samples and
// about 4 million recorded values (rk4), so the trajectories of a large network stay a file one
// can open; every step of the adaptive integrators (they are few and long). The logs need every
// agent's states and keep up to 20,000 samples; trajectories.csv then keeps every
// *trajectory_stride-th of them.
void SetRecording(const ControlRequest& a, Eigen::Index N, Eigen::Index n_states, bool per_agent_trajectories,
                  ControlRunOptions* o, Eigen::Index* trajectory_stride) {
  const bool logs = !a.logs.empty();
  o->simulation.record_states = per_agent_trajectories || logs;
  *trajectory_stride = 1;
  if (o->simulation.integrator != Integrator::kRk4) {
    o->simulation.record_every = a.every > 0 ? a.every : 1;
    return;
  }
  const auto steps = static_cast<Eigen::Index>(std::llround(a.t_end / a.step));
  const Eigen::Index values_per_sample = per_agent_trajectories ? 2 * N * (n_states + 1) : 6 * n_states;
  o->simulation.record_every = a.every > 0 ? a.every : std::max<Eigen::Index>({1, steps / 20000, steps * values_per_sample / 4000000});
  if (logs && a.every <= 0) {
    const Eigen::Index file_every = o->simulation.record_every;
    o->simulation.record_every = std::max<Eigen::Index>(1, steps / 20000);
    *trajectory_stride = std::max<Eigen::Index>(1, file_every / o->simulation.record_every);
  }
}

// The scenario's agents as a network needs them: the leader among them, one input each and the
// same number of states.
void CheckNetworkAgents(const ControlRequest& a, const Scenario& sc) {
  const Eigen::Index N = sc.NumAgents();
  if (a.leader < 0 || a.leader >= N) throw InputError(fmt::format("--leader {}: expected an agent index in 0..{}", a.leader, N - 1));
  for (const auto& agent : sc.agents) {
    if (agent.states.size() != sc.agents[0].states.size() || agent.inputs.size() != 1) {
      throw InputError(fmt::format("{}: agent '{}': every agent of a network needs the same number of states and one input",
                                   a.scenario, agent.name));
    }
  }
}

// The controller of a gains file (--gains), which brings its graph and protocol along.
DeployedController ReadRequestedGains(const ControlRequest& a, const Scenario& sc, const std::vector<std::string>& names,
                                      Eigen::Index n_states) {
  if (!a.controller_options_with_gains.empty()) {
    throw InputError(fmt::format("{} with --gains {}: the controller, its graph and its protocol come from the gains file",
                                 a.controller_options_with_gains.front(), a.gains));
  }
  if (static_cast<Eigen::Index>(sc.agents.size()) < sc.NumAgents()) {
    throw InputError(fmt::format("--gains {}: evaluating a controller needs a scenario with explicit agents", a.gains));
  }
  return ReadGainsFile(a.gains, names, n_states, static_cast<Eigen::Index>(sc.agents[0].inputs.size()));
}

// The run's summary on stdout, and a note when the control effort's quadrature is coarse.
void PrintControlSummary(const ControlRequest& a, const ControlRunOptions& o, const ControlRunResult& run, Eigen::Index N) {
  fmt::print("{}\n{}\n", run.design.message, run.verify_true.message);
  auto number = [](double v) { return std::isfinite(v) ? fmt::format("{:.4g}", v) : std::string("n/a"); };
  const TrajectoryMetrics& shown = run.shown_metrics();
  fmt::print("{}disagreement ratio {:.3e}, decay rate: eigenvalues {}, fit {}; settling time {} s", run.ShowsTrue() ? "" : "learned: ",
             shown.disagreement_ratio, number((run.ShowsTrue() ? run.verify_true : run.verify_learned).decay_rate),
             number(shown.decay_rate_fit), number(shown.settling_time));
  if (o.protocol.protocol == Protocol::kTracking) {
    fmt::print("; tracking error {:.3e} (steady offset {:.3e})", shown.tracking_error, shown.offset);
  }
  fmt::print("; learned vs true max |dx| {}\nwrote {}/metrics.json, {}/trajectories.csv\n", number(run.learned_vs_true_max_abs),
             a.out, a.out);
  if (!a.logs.empty()) {
    fmt::print("wrote {}/agent_<i>.csv for {} agents ({} rows each), {}/graph.csv, {}/network.json\n", a.logs, N,
               run.true_run.t.size(), a.logs, a.logs);
  }
  // Proportional tracking of a leader leaves an offset wherever the agents need a nonzero steady input.
  if (o.protocol.protocol == Protocol::kTracking && !a.feedforward && !a.integral && std::isfinite(shown.offset) &&
      shown.offset > kTrackingOffsetNote * std::abs(a.reference)) {
    fmt::print(stderr,
               "mfdc: note: the agents settle {:.3g} away from the reference {:g}: proportional tracking leaves an offset "
               "where the agents need a steady input; --feedforward (that input from the learned model) or --integral "
               "(integral action) removes it\n",
               shown.offset, a.reference);
  }
  // The trapezoid rule over long steps (taylor's are seconds long) can be far off: say so.
  const double effort = run.shown_run().control_effort, effort_error = run.shown_run().control_effort_error;
  if (std::isfinite(effort_error) && effort_error > kEffortErrorNote * std::abs(effort)) {
    fmt::print(stderr,
               "mfdc: note: control_effort {:.6g} takes the trapezoid rule over the integrator's steps, and its error is "
               "estimated at {:.2g} ({:.2g} %): --max-step (taylor) or --step (rk4) shortens them\n",
               effort, effort_error, 100 * effort_error / std::abs(effort));
  }
}

// DIR/metrics.json: the run's metrics, the protocol, where the gains came from and the status.
void WriteControlMetrics(const ControlRequest& a, const ControlRunResult& run, const Graph& graph, const Scenario& sc) {
  nlohmann::json metrics = run.Metrics(graph, sc);
  metrics["protocol"] = a.protocol;
  metrics["design"] = !a.gains.empty() ? "gains file" : a.gain.empty() ? a.design : "given";
  metrics["status"] = run.ok() ? "ok" : run.Problem();
  WriteFileAtomically((std::filesystem::path(a.out) / "metrics.json").string(), metrics.dump(2) + "\n");
}

// The single-process run: the scenario's agents (explicit, or a population drawn on demand) on
// the graph, true and learned, then trajectories.csv, metrics.json and the logs.
int RunControlRequest(const ControlRequest& a) {
  using Clock = std::chrono::steady_clock;
  const auto t_start = Clock::now();
  NetworkLogOptions log_options;
  ControlRunOptions o = ResolveControlRun(a, &log_options);
  auto t0 = Clock::now();
  const Scenario sc = Scenario::Load(a.scenario);
  const double t_scenario = SecondsSince(t0);
  const Eigen::Index N = sc.NumAgents();
  const bool per_agent_trajectories = a.trajectories == "all" || (a.trajectories == "auto" && N <= 1000);
  const auto n_states = static_cast<Eigen::Index>(sc.agents.empty() ? sc.state_names.size() : sc.agents[0].states.size());
  Eigen::Index trajectory_stride = 1;
  SetRecording(a, N, n_states, per_agent_trajectories, &o, &trajectory_stride);
  CheckNetworkAgents(a, sc);
  std::vector<std::string> names;
  for (const auto& agent : sc.agents) names.push_back(agent.name);
  t0 = Clock::now();
  std::optional<DeployedController> controller;
  if (!a.gains.empty()) {
    controller = ReadRequestedGains(a, sc, names, n_states);
    o.protocol = controller->ProtocolFor();
    o.controller = &*controller;
  }
  const Graph graph = controller ? controller->graph : MakeGraphForAgents(a.graph, N, a.seed, names, a.scenario);
  // A design on a graph without the structure consensus needs is refused naming the graph's source.
  if (!controller && a.gain.empty() && o.protocol.protocol != Protocol::kNone) {
    if (const std::string why = DisconnectedReason(graph); !why.empty()) throw InputError(fmt::format("--graph {}: {}", Echo(a.graph), why));
  }
  const double t_graph = SecondsSince(t0);
  ControlRunResult run;
  if (static_cast<Eigen::Index>(sc.agents.size()) < N) {
    run = RunPopulationControl(o, sc, graph);
  } else {
    t0 = Clock::now();
    const std::vector<SparseModel> learned = o.simulate_learned ? LearnedModels(sc, a.models, IdentifyOptions{}) : std::vector<SparseModel>{};
    const double t_identify = SecondsSince(t0);
    run = RunControl(o, sc, graph, learned);
    run.seconds["identify"] = t_identify;
  }
  run.seconds["scenario"] = t_scenario;
  run.seconds["graph"] = t_graph;
  t0 = Clock::now();
  WriteTrajectories((std::filesystem::path(a.out) / "trajectories.csv").string(), run, sc, trajectory_stride, per_agent_trajectories);
  run.seconds["write"] = SecondsSince(t0);
  if (!a.logs.empty()) {
    t0 = Clock::now();
    WriteNetworkLogs(a.logs, log_options, run, sc, graph, o.simulation);
    run.seconds["logs"] = SecondsSince(t0);
  }
  run.seconds["total"] = SecondsSince(t_start);
  WriteControlMetrics(a, run, graph, sc);
  PrintControlSummary(a, o, run, N);
  // The failure names its source: the true agents are the scenario's; the learned ones its
  // models (--models) or identified from its logs.
  if (!run.ok()) {
    const bool learned = run.Problem().rfind("learned", 0) == 0;
    throw NumericalError(fmt::format("{}: {}", learned && !a.models.empty() ? a.models : a.scenario, run.Problem()));
  }
  return 0;
}

}  // namespace

Command AddControlCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("control", "Design and simulate distributed consensus / tracking on learned models");
  sub->footer(
      "Examples:\n"
      "  mfdc control --scenario data/paper/scenario.json --graph ring --out out/consensus\n"
      "  mfdc control --scenario data/paper/scenario.json --graph ring --protocol tracking --leader 0 --reference 1 --integral --out out/track\n"
      "  mfdc control --scenario true.json --gains models/gains.json --out out/deployed");
  auto a = std::make_shared<ControlRequest>();
  AddControllerOptions(sub, a.get());
  CLI::Option* step = AddSimulationOptions(sub, a.get());
  bool under_mpi = false;
#ifdef MFDC_HAVE_MPI
  under_mpi = MpiContext::Active() && MpiContext::Size() > 1;
#endif
  const std::vector<CLI::Option*> mpi_options = AddMpiOptions(sub, a.get(), under_mpi);
  AddExcitationOptions(sub, a.get());
  return [=] {
    for (const auto* option : mpi_options) {
      if (!under_mpi && option->count() > 0) {
        throw InputError(fmt::format("--{}: applies only to a run under mpirun with more than one rank", option->get_lnames()[0]));
      }
    }
    a->step_given = step->count() > 0;
    if (!a->gains.empty()) {
      for (const char* flag : {"--graph", "--protocol", "--design", "--gain", "--leader", "--reference", "--feedforward", "--integral",
                               "--common-gain", "--coupling-factor", "--integral-weight"}) {
        if (sub->count(flag) > 0) a->controller_options_with_gains.emplace_back(flag);
      }
    }
#ifdef MFDC_HAVE_MPI
    if (under_mpi) {
      if (!a->gains.empty()) throw InputError(fmt::format("--gains {}: evaluating a gains file runs in one process", a->gains));
      return RunDistributedControl(*a);  // over MPI ranks: the population's closed loop split by agents
    }
#endif
    return RunControlRequest(*a);
  };
}

}  // namespace mfdc::cli
