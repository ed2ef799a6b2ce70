#include "cli/control_run.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <atomic>
#include <complex>
#include <chrono>
#include <cstdlib>
#include <functional>
#include <filesystem>
#include <iterator>
#include <numbers>

#include "cli/options.h"
#include "core/atomic_file.h"
#include "core/counter_random.h"
#include "core/echo.h"
#include "core/error.h"
#include "core/json_matrix.h"
#include "core/parallel_for.h"
#include "core/progress.h"
#include "graphs/graph_spec.h"
#include "graphs/laplacian_spectrum.h"

namespace mfdc::cli {


nlohmann::json FiniteOrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

Graph MakeGraphForAgents(const std::string& spec, Eigen::Index N, std::uint64_t seed, const std::vector<std::string>& names,
                         const std::string& agents_source) {
  try {
    return MakeGraph(spec, N, seed, names);
  } catch (const InputError& e) {
    throw InputError(fmt::format("{} (the {} agents of {})", e.what(), N, Echo(agents_source)));
  }
}

LinearAgent LinearPart(const SparseModel& model, bool* nonlinear) {
  const auto& s = model.states();
  const auto& in = model.inputs();
  LinearAgent a{Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(s.size()), static_cast<Eigen::Index>(s.size())),
                Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(s.size()), static_cast<Eigen::Index>(in.size()))};
  *nonlinear = false;
  for (size_t i = 0; i < s.size(); ++i) {
    for (int j = 0; j < model.library().size(); ++j) {
      const double c = model.coefficients()(j, static_cast<Eigen::Index>(i));
      if (c == 0) continue;
      const std::string& name = model.library().term(j).name;
      const auto si = std::find(s.begin(), s.end(), name);
      const auto ui = std::find(in.begin(), in.end(), name);
      if (si != s.end()) {
        a.A(static_cast<Eigen::Index>(i), si - s.begin()) = c;
      } else if (ui != in.end()) {
        a.B(static_cast<Eigen::Index>(i), ui - in.begin()) = c;
      } else {
        *nonlinear = true;
      }
    }
  }
  return a;
}

double StableRk4Step(double step, const Eigen::SparseMatrix<double>& A_cl, const ClosedLoopVerification& v) {
  constexpr double kHalfDisk = 2.5;
  auto stable_at = [&](double h) {
    for (const auto& lambda : v.eigenvalues) {
      const std::complex<double> z = h * lambda;
      if (std::abs(1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6 + z / 24.0)))) > 1 + 1e-12) return false;
    }
    return true;
  };
  const bool all = v.method == "dense" && v.eigenvalues.size() == A_cl.rows();
  if (all && stable_at(step)) return step;
  double bound = 0;  // ||A_cl||_inf, or the spectral radius when all eigenvalues are known
  if (all) {
    bound = v.eigenvalues.cwiseAbs().maxCoeff();
  } else {
    Eigen::VectorXd rows = Eigen::VectorXd::Zero(A_cl.rows());
    for (Eigen::Index c = 0; c < A_cl.outerSize(); ++c)
      for (Eigen::SparseMatrix<double>::InnerIterator it(A_cl, c); it; ++it) rows[it.row()] += std::abs(it.value());
    bound = rows.size() ? rows.maxCoeff() : 0.0;
  }
  if (!all && step * bound <= kHalfDisk) return step;
  return std::min(step, kHalfDisk / bound);
}

std::vector<SparseModel> LearnedModels(const Scenario& sc, const std::string& models_dir, const IdentifyOptions& identify) {
  sc.RequireExpanded("learning the agents' models");
  const auto N = static_cast<std::int64_t>(sc.agents.size());
  std::vector<SparseModel> models(static_cast<size_t>(N));
  std::vector<std::string> errors(static_cast<size_t>(N));
  ProgressCounter learned(models_dir.empty() ? "identifying the agents" : "reading the models", N);
  parallel_for(0, N, [&](std::int64_t a) {
    const auto& agent = sc.agents[static_cast<size_t>(a)];
    learned.Done();  // counted when started: an agent that returns early is done too
    try {
      if (!models_dir.empty()) {
        const std::string path = (std::filesystem::path(models_dir) / (agent.name + ".json")).string();
        SparseModel m = SparseModel::Load(path);
        if (m.kind() != SparseModel::Kind::kDynamics) throw InputError(fmt::format("{}: not a dynamics model", path));
        if (m.states() != agent.states || m.inputs() != agent.inputs) {
          throw InputError(fmt::format("{}: the model's states [{}] and inputs [{}] do not match agent '{}' of the scenario "
                                       "([{}] and [{}])",
                                       path, fmt::join(m.states(), ", "), fmt::join(m.inputs(), ", "), agent.name,
                                       fmt::join(agent.states, ", "), fmt::join(agent.inputs, ", ")));
        }
        models[static_cast<size_t>(a)] = std::move(m);
        return;
      }
      const double t_train = sc.identification_t_end > 0 ? sc.identification_t_end : sc.duration;
      const Eigen::MatrixXd log = SimulateAgent(sc, static_cast<int>(a), std::llround(t_train / sc.sample_time) + 1);
      const Eigen::Index n = agent.dynamics.num_states(), k = agent.dynamics.num_inputs();
      const Eigen::Index m = log.rows();
      const IdentificationData data{agent.name, sc.sample_time, log.block(0, 1, m, n), log.block(0, 1 + n, m, k), agent.states,
                                    agent.inputs};
      IdentifySummary summary;
      if (!Identify(identify, data, &models[static_cast<size_t>(a)], &summary)) throw NumericalError(summary.message);
    } catch (const std::exception& e) {
      errors[static_cast<size_t>(a)] = e.what();
    }
  }, /*dynamic=*/true);
  for (const auto& e : errors)
    if (!e.empty()) throw InputError(e);
  return models;
}

namespace {

std::string AgentName(const Scenario& sc, Eigen::Index i) {
  return i < static_cast<Eigen::Index>(sc.agents.size()) ? sc.agents[static_cast<size_t>(i)].name : fmt::format("agent{}", i);
}

// Simulates one side (`side`: "true" or "learned") and fills its trajectory and metrics.
void SimulateSide(const char* side, const NetworkSimulationOptions& simulation, const NetworkSystem& system,
                  const Eigen::VectorXd& x0, NetworkTrajectory* run, TrajectoryMetrics* metrics) {
  BeginProgressStage(fmt::format("simulating the {} network", side));
  *run = SimulateNetwork(simulation, system, x0);
  *metrics = ComputeMetrics(*run, system);
}

}  // namespace

namespace {

// The agents of an explicit scenario as the design and the simulations need them.
struct ExplicitAgents {
  std::vector<std::string> names;
  std::vector<LinearAgent> learned_linear;  // the learned models' linear parts (with learned models)
  std::vector<LinearAgent> true_linear;     // the true agents (a learned model's part for a nonlinear one)
  bool all_true_linear = true, all_learned_linear = true;
  // The models the gains are designed on: the learned ones when there are any.
  const std::vector<LinearAgent>& design_models() const { return learned_linear.empty() ? true_linear : learned_linear; }
};

ExplicitAgents CollectAgents(const Scenario& sc, const std::vector<SparseModel>& learned) {
  ExplicitAgents e;
  for (size_t i = 0; i < sc.agents.size(); ++i) {
    e.names.push_back(sc.agents[i].name);
    const auto& d = sc.agents[i].dynamics;
    e.all_true_linear &= d.type == AgentDynamics::Type::kLinear;
    if (learned.empty()) {
      if (d.type != AgentDynamics::Type::kLinear) {
        throw InputError(fmt::format("agent '{}' is nonlinear: --dynamics true designs on the true models, which must be linear "
                                     "(use --dynamics both to design on learned ones)",
                                     e.names[i]));
      }
      e.true_linear.push_back(LinearAgent{d.A, d.B});
      continue;
    }
    bool nonlinear = false;
    e.learned_linear.push_back(LinearPart(learned[i], &nonlinear));
    e.all_learned_linear &= !nonlinear;
    if (nonlinear) {
      fmt::print(stderr, "mfdc: note: agent '{}': its learned model has nonlinear terms; the gain design uses its linear part\n",
                 e.names[i]);
    }
    e.true_linear.push_back(d.type == AgentDynamics::Type::kLinear ? LinearAgent{d.A, d.B} : e.learned_linear.back());
  }
  return e;
}

// The design (or a given controller, o.controller, as it is) and its pinning vector.
void DesignOrTake(const ControlRunOptions& o, const Graph& graph, const ExplicitAgents& agents, ControlRunResult* run,
                  Eigen::VectorXd* pinning) {
  *pinning = Eigen::VectorXd::Zero(graph.num_nodes());
  if (o.controller != nullptr) {
    // A given controller: its gains and pinning as they are, verified on the agents below.
    run->design = o.controller->design;
    if (run->design.K.size() == 1) run->design.K.assign(agents.names.size(), run->design.K[0]);
    run->design.r = Eigen::VectorXd::Constant(graph.num_nodes(), 1.0 / static_cast<double>(graph.num_nodes()));
    run->design.message = o.controller->design_message.empty() ? "given controller" : o.controller->design_message;
    *pinning = o.controller->pinning;
    return;
  }
  if (o.protocol.protocol == Protocol::kTracking) *pinning = LeaderPinning(graph.num_nodes(), o.protocol.leaders);
  // The design checks the graph (connected; the leader reaches everyone), computes its spectrum,
  // and verifies the closed loop on the models it designs on.
  BeginProgressStage("designing and verifying the gains");
  run->design = DesignVerifiedGains(o.design, o.protocol, graph, *pinning, agents.design_models(), agents.names);
}

// The closed loops on the learned and the true agents, assembled, and their verification (the
// design's own where it was made on them). Nonlinear true agents take the learned loop's.
void VerifyLoops(const ControlRunOptions& o, const Graph& graph, const Eigen::VectorXd& pinning, const ExplicitAgents& agents,
                 ControlRunResult* run, Eigen::SparseMatrix<double>* A_true, Eigen::SparseMatrix<double>* A_learned) {
  const bool designed_here = o.controller == nullptr, have_learned = !agents.learned_linear.empty();
  BeginProgressStage("verifying the closed loops");
  if (have_learned) {
    *A_learned = ClosedLoopMatrix(graph, pinning, agents.learned_linear, run->design, o.protocol);
    run->verify_learned = designed_here ? run->design.verification : VerifyClosedLoop(*A_learned);
  }
  if (agents.all_true_linear) {
    *A_true = ClosedLoopMatrix(graph, pinning, agents.true_linear, run->design, o.protocol);
    run->verify_true = designed_here && !have_learned ? run->design.verification : VerifyClosedLoop(*A_true);
  } else {
    run->verify_true = run->verify_learned;
    *A_true = *A_learned;
    run->verify_true.message = "true dynamics are nonlinear: verified on the learned models' linear part";
  }
  if (!have_learned) run->verify_learned = run->verify_true;
  if (o.controller != nullptr) run->design.condition_met = run->verify_true.verified_stable();
}

// The simulation settings with the RK4 step shortened to the stability region of the loops that
// are stable (an unstable one diverges anyway); refused when --step was given or the steps would
// be too many.
NetworkSimulationOptions StableSimulation(const ControlRunOptions& o, const ControlRunResult& run, bool have_learned,
                                          const Eigen::SparseMatrix<double>& A_true, const Eigen::SparseMatrix<double>& A_learned) {
  NetworkSimulationOptions simulation = o.simulation;
  if (simulation.integrator != Integrator::kRk4) return simulation;
  double h = simulation.step;
  if (run.verify_true.stable) h = std::min(h, StableRk4Step(simulation.step, A_true, run.verify_true));
  if (have_learned && run.verify_learned.stable) h = std::min(h, StableRk4Step(simulation.step, A_learned, run.verify_learned));
  if (h >= simulation.step) return simulation;
  const double steps = std::ceil(simulation.t_end / h);
  const double shorter = simulation.t_end / steps;
  if (o.step_given) {
    throw InputError(fmt::format("--step {:g}: fixed-step RK4 is unstable on this closed loop (its stability region needs h "
                                 "<= {:.3g}); give --step {:.3g} or less, or --integrator dp45",
                                 simulation.step, h, shorter));
  }
  if (!(steps <= kMaxRk4Steps)) {
    throw InputError(fmt::format("fixed-step RK4 is unstable on this closed loop at --step {:g}, and its stability region "
                                 "needs h <= {:.3g}: {:.3g} steps, more than {:g}; use --integrator dp45",
                                 simulation.step, h, steps, kMaxRk4Steps));
  }
  fmt::print(stderr, "mfdc: note: rk4 step {:.4g} s instead of {:g} s: a longer step is unstable on this closed loop\n", shorter,
             simulation.step);
  simulation.record_every = std::max<Eigen::Index>(
      1, static_cast<Eigen::Index>(std::llround(static_cast<double>(simulation.record_every) * simulation.step / shorter)));
  simulation.step = shorter;
  return simulation;
}

// One side's network system: the design, the protocol and the steady states (a given
// controller's, or from the design models for tracking with feedforward), and the agents either
// as the compact LinearNetwork (`linear` given, no integral action) or as per-agent evaluators.
NetworkSystem MakeNetworkSystem(const ControlRunOptions& o, const Graph& graph, const Eigen::VectorXd& pinning,
                                const ControlRunResult& run, const ExplicitAgents& agents, const std::vector<LinearAgent>* linear,
                                const std::function<AgentRhs(size_t)>& rhs, std::shared_ptr<LinearNetwork>* net) {
  const std::vector<LinearAgent>& design_models = agents.design_models();
  NetworkSystem s;
  s.graph = &graph;
  s.pinning = pinning;
  s.r = run.design.r;
  s.n = static_cast<int>(design_models[0].A.rows());
  s.k = static_cast<int>(design_models[0].B.cols());
  s.design = run.design;
  s.protocol = o.protocol;
  s.controlled = ControlledStates(design_models[0].B);
  s.excitation = o.excitation;
  if (o.controller != nullptr) {
    s.x_star = o.controller->x_ref;
    s.u_star = o.controller->u_ff;
  } else if (o.protocol.feedforward && o.protocol.protocol == Protocol::kTracking) {
    // The steady state each agent must hold, from the model the design used: what the agent knows.
    for (const auto& a : design_models) {
      Eigen::VectorXd xs, us;
      SteadyState(a, s.controlled, o.protocol.reference, &xs, &us);
      s.x_star.push_back(xs);
      s.u_star.push_back(us);
    }
  }
  const bool compact = !(o.protocol.integral && o.protocol.protocol != Protocol::kNone);
  if (linear != nullptr && compact) {
    *net = std::make_shared<LinearNetwork>(ClosedLoopNetwork(graph, pinning, *linear, run.design, o.protocol, s.x_star, s.u_star));
    s.linear = net->get();
  } else {
    for (size_t i = 0; i < agents.names.size(); ++i) s.f.push_back(rhs(i));
  }
  return s;
}

}  // namespace

ControlRunResult RunControl(const ControlRunOptions& o, const Scenario& sc, const Graph& graph,
                            const std::vector<SparseModel>& learned) {
  using Clock = std::chrono::steady_clock;
  sc.RequireExpanded("control with explicit agents");
  ControlRunResult run;
  const size_t N = sc.agents.size();
  const bool have_learned = !learned.empty();
  const ExplicitAgents agents = CollectAgents(sc, learned);
  Eigen::VectorXd pinning;
  auto t0 = Clock::now();
  DesignOrTake(o, graph, agents, &run, &pinning);
  run.seconds["design"] = SecondsSince(t0);
  t0 = Clock::now();
  Eigen::SparseMatrix<double> A_learned, A_true;
  VerifyLoops(o, graph, pinning, agents, &run, &A_true, &A_learned);
  run.seconds["verify"] = SecondsSince(t0);
  const NetworkSimulationOptions simulation = StableSimulation(o, run, have_learned, A_true, A_learned);
  run.simulation = simulation;

  // Linear agents (true or learned) without integral action run on the compact LinearNetwork;
  // the general per-agent evaluators serve the others.
  run.system_true = MakeNetworkSystem(o, graph, pinning, run, agents, agents.all_true_linear ? &agents.true_linear : nullptr,
                                      [&](size_t i) -> AgentRhs {
                                        const AgentDynamics* d = &sc.agents[i].dynamics;
                                        return [d](const double* x, const double* u, double* dx) { d->Evaluate(x, u, dx); };
                                      },
                                      &run.network_true);
  if (have_learned) {
    run.system_learned = MakeNetworkSystem(o, graph, pinning, run, agents,
                                           agents.all_learned_linear ? &agents.learned_linear : nullptr,
                                           [&](size_t i) -> AgentRhs {
                                             const SparseModel* m = &learned[i];
                                             return [m](const double* x, const double* u, double* dx) { m->Evaluate(x, u, dx); };
                                           },
                                           &run.network_learned);
  }
  Eigen::VectorXd x0(static_cast<Eigen::Index>(N) * run.system_true.n);
  for (size_t i = 0; i < N; ++i) x0.segment(static_cast<Eigen::Index>(i) * run.system_true.n, run.system_true.n) = sc.agents[i].x0;
  t0 = Clock::now();
  if (o.simulate_true) SimulateSide("true", simulation, run.system_true, x0, &run.true_run, &run.metrics_true);
  if (o.simulate_learned && have_learned) SimulateSide("learned", simulation, run.system_learned, x0, &run.learned_run, &run.metrics_learned);
  run.seconds["simulate"] = SecondsSince(t0);
  if (o.simulate_true && o.simulate_learned && have_learned && !run.true_run.diverged && !run.learned_run.diverged &&
      run.true_run.x.size() && run.true_run.x.rows() == run.learned_run.x.rows()) {
    run.learned_vs_true_max_abs = (run.true_run.x - run.learned_run.x).cwiseAbs().maxCoeff();
  } else {
    run.learned_vs_true_max_abs = std::numeric_limits<double>::quiet_NaN();
  }
  return run;
}

namespace {

// What a population run cannot do: it is kept compact, so nothing per agent beyond its draw.
void CheckPopulationRun(const ControlRunOptions& o, const Graph& graph, Eigen::Index N) {
  if (o.simulate_learned) {
    throw InputError(fmt::format("a population of {} agents is kept compact: run it with --dynamics true (identifying that many "
                                 "agents is a job for `mfdc batch`)",
                                 N));
  }
  if (o.protocol.integral || o.protocol.feedforward) {
    throw InputError("--integral and --feedforward need explicit agents (a population of at most 20,000)");
  }
  if (o.design.method == GainDesignMethod::kPaper16) throw InputError("--design paper16 needs explicit agents (at most 20,000)");
  if (graph.num_nodes() != N) throw InputError(fmt::format("the graph has {} nodes but there are {} agents", graph.num_nodes(), N));
  std::string error;
  if (!o.design.IsValid(&error)) throw InputError(error);
}

// The Riccati gains of a population, written into the network: one from the mean agent's P
// (--common-gain) or one per agent, with each agent's margin under its P (d->margin the largest).
void PopulationRiccatiGains(const ControlRunOptions& o, const Scenario& sc, const AgentPopulation& pop, LinearNetwork* net,
                            GainDesign* d) {
  const Eigen::Index N = pop.count;
  const int n = static_cast<int>(pop.A.rows()), k = static_cast<int>(pop.B.cols());
  auto agent = [&](Eigen::Index i) { return LinearAgent{net->AgentA(i), pop.B}; };
  std::vector<double> margins(static_cast<size_t>(N));
  if (o.design.common_gain) {
    LinearAgent mean{Eigen::MatrixXd::Zero(n, n), pop.B};
    for (Eigen::Index i = 0; i < N; ++i) mean.A += net->AgentA(i) / static_cast<double>(N);
    const Eigen::MatrixXd P = RiccatiSolution(mean, o.design, "mean of the agents");
    d->K = {RiccatiGain(mean, P, o.design, d->coupling)};
    net->SetGain(d->K[0]);
    parallel_for(0, N, [&](std::int64_t i) { margins[static_cast<size_t>(i)] = RiccatiMargin(agent(i), P, o.design, d->coupling, d->lambda); },
                 false, 4096);
  } else {
    std::vector<double> K(static_cast<size_t>(N * k * n));
    parallel_for_rethrowing(0, N, [&](std::int64_t i) {
      const LinearAgent a = agent(i);
      const Eigen::MatrixXd P = RiccatiSolution(a, o.design, AgentName(sc, i));
      const Eigen::MatrixXd Ki = RiccatiGain(a, P, o.design, d->coupling);
      for (int r = 0; r < k; ++r)
        for (int c = 0; c < n; ++c) K[static_cast<size_t>((i * k + r) * n + c)] = Ki(r, c);
      margins[static_cast<size_t>(i)] = RiccatiMargin(a, P, o.design, d->coupling, d->lambda);
    }, true, 256);
    for (Eigen::Index i = 0; i < std::min<Eigen::Index>(N, 1000); ++i) {
      d->K.push_back(Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(K.data() + i * k * n, k, n));
    }
    net->SetGains(std::move(K));
  }
  d->margin = *std::max_element(margins.begin(), margins.end());
  d->condition_met = d->margin < 0;
  d->message = RiccatiMessage(o.design, d->coupling, d->lambda);
}

// The population's gains (given, or designed on the spectrum) and, for tracking, the pinned
// agents' constant input K_i a_0i x_0.
void DesignPopulationGains(const ControlRunOptions& o, const Scenario& sc, const Graph& graph, const Eigen::VectorXd& pinning,
                           LinearNetwork* net, GainDesign* d) {
  const AgentPopulation& pop = *sc.population;
  const Eigen::Index N = pop.count;
  const int n = static_cast<int>(pop.A.rows()), k = static_cast<int>(pop.B.cols());
  const bool tracking = o.protocol.protocol == Protocol::kTracking;
  // A given gain skips the design, and with it the spectrum unless a directed graph's consensus
  // needs its left eigenvector r (for eta); graph_eigenvalue is then null, as over MPI ranks.
  const bool given = o.design.method == GainDesignMethod::kGiven;
  if (!given || (graph.directed() && !tracking)) {
    const LaplacianSpectrum spectrum = tracking ? ComputeLaplacianSpectrum(graph, pinning) : ComputeLaplacianSpectrum(graph);
    d->lambda = tracking ? spectrum.pinned_min_eigenvalue : spectrum.beta;
    if (spectrum.r.size() == N) d->r = spectrum.r;
  } else {
    d->lambda = std::numeric_limits<double>::quiet_NaN();
  }
  if (given) {
    if (o.design.given_gain.size() != n * k) {
      throw InputError(fmt::format("--gain has {} entries, expected {} (k x n = {} x {})", o.design.given_gain.size(), n * k, k, n));
    }
    const Eigen::MatrixXd K = Eigen::Map<const Eigen::MatrixXd>(o.design.given_gain.data(), n, k).transpose();
    net->SetGain(K);
    d->K = {K};
    d->message = "given gain";
  } else {
    d->coupling = o.design.coupling_factor / (2 * d->lambda);
    PopulationRiccatiGains(o, sc, pop, net, d);
  }
  if (!tracking) return;
  std::vector<double> u0(static_cast<size_t>(N * k), 0.0);
  const auto controlled = ControlledStates(pop.B);
  for (Eigen::Index i = 0; i < N; ++i) {
    if (pinning[i] == 0) continue;
    const Eigen::MatrixXd Ki = net->AgentK(i);
    for (int r = 0; r < k; ++r)
      for (int c : controlled) u0[static_cast<size_t>(i * k + r)] += Ki(r, c) * pinning[i] * o.protocol.reference;
  }
  net->SetInputOffsets(std::move(u0));
}

// The Arnoldi check's limits on a population's loop. Above 10^5 states the Krylov basis is kept
// small (10 vectors: 160 MB at N = 10^6) and the restarts few: the rightmost eigenvalues of a
// large heterogeneous network are tightly clustered, Arnoldi then converges slowly, and an
// unconverged check is reported as such rather than allowed to cost more than the simulation.
// From 10^6 states on, 3 restarts: no million-agent population tried converged in 10 (spread 0.3
// and 0, gains [0.5 0.2] and [1 0], on ws:k=6,p=0.1), and 10 cost about twice the simulation
// with --integrator taylor. (Measured with the implicitly restarted Arnoldi that preceded the
// Krylov-Schur check; `mfdc design` verifies 10^6 agents with 20 vectors in about 400 products.)
ArnoldiOptions PopulationArnoldi(Eigen::Index states) {
  ArnoldiOptions arnoldi;
  if (states > 20000) {
    arnoldi.ncv = 10;
    arnoldi.nev = 3;
    arnoldi.max_restarts = 10;
  }
  if (states >= 1000000) arnoldi.max_restarts = 3;
  return arnoldi;
}

}  // namespace

ControlRunResult RunPopulationControl(const ControlRunOptions& o, const Scenario& sc, const Graph& graph) {
  using Clock = std::chrono::steady_clock;
  if (!sc.population) throw InputError("the scenario has explicit agents, not a population");
  const AgentPopulation& pop = *sc.population;
  const Eigen::Index N = pop.count;
  const int n = static_cast<int>(pop.A.rows()), k = static_cast<int>(pop.B.cols());
  CheckPopulationRun(o, graph, N);
  ControlRunResult run;
  Eigen::VectorXd pinning = Eigen::VectorXd::Zero(N);
  if (o.protocol.protocol == Protocol::kTracking) pinning = LeaderPinning(N, o.protocol.leaders);

  auto t0 = Clock::now();
  // The agents, drawn in parallel straight into the network's arrays.
  LinearNetwork net(graph, n, k, graph.InDegrees() + pinning);
  net.SetInputMatrix(pop.B);
  Eigen::VectorXd x0(N * n);
  parallel_for_rethrowing(0, N, [&](std::int64_t i) { pop.Draw(i, net.A().data() + i * n * n, x0.data() + i * n); }, false, 4096);
  run.seconds["agents"] = SecondsSince(t0);

  t0 = Clock::now();
  GainDesign& d = run.design;
  d.r = Eigen::VectorXd::Constant(N, 1.0 / static_cast<double>(N));
  d.condition_met = true;
  if (o.protocol.protocol != Protocol::kNone) {
    DesignPopulationGains(o, sc, graph, pinning, &net, &d);
  } else {
    d.message = "open loop: no gains";
  }
  run.seconds["design"] = SecondsSince(t0);

  t0 = Clock::now();
  BeginProgressStage("verifying the closed loop");
  run.verify_true = VerifyClosedLoop(net, PopulationArnoldi(net.rows()));
  run.verify_learned = run.verify_true;
  d.condition_met = d.condition_met && run.verify_true.verified_stable();
  run.seconds["verify"] = SecondsSince(t0);

  run.network_true = std::make_shared<LinearNetwork>(std::move(net));
  NetworkSystem& s = run.system_true;
  s.graph = &graph;
  s.pinning = pinning;
  s.r = d.r;
  s.n = n;
  s.k = k;
  s.protocol = o.protocol;
  s.controlled = ControlledStates(pop.B);
  s.linear = run.network_true.get();
  s.excitation = o.excitation;
  t0 = Clock::now();
  run.simulation = o.simulation;
  SimulateSide("true", o.simulation, s, x0, &run.true_run, &run.metrics_true);
  run.seconds["simulate"] = SecondsSince(t0);
  run.learned_vs_true_max_abs = std::numeric_limits<double>::quiet_NaN();
  return run;
}

namespace {
// An unconverged Arnoldi check proves nothing either way; a consensus run whose disagreement grew
// over the whole run then says what the check could not.
bool LooksUnstable(const ClosedLoopVerification& v, const NetworkTrajectory& run, const TrajectoryMetrics& m,
                   const NetworkSystem& s) {
  return v.method == "arnoldi-unconverged" && run.t.size() > 1 && s.protocol.protocol == Protocol::kConsensus &&
         m.disagreement_ratio > 1;
}
}  // namespace

bool ControlRunResult::ok() const { return Problem().empty(); }

std::string ControlRunResult::Problem() const {
  if (true_run.diverged) return "true dynamics: " + true_run.message;
  if (learned_run.diverged) return "learned dynamics: " + learned_run.message;
  if (!verify_true.stable) return "true dynamics: " + verify_true.message;
  if (!verify_learned.stable) return "learned dynamics: " + verify_learned.message;
  for (const auto* side : {&true_run, &learned_run}) {
    const bool is_true = side == &true_run;
    const auto& m = is_true ? metrics_true : metrics_learned;
    const auto& verify = is_true ? verify_true : verify_learned;
    if (LooksUnstable(verify, *side, m, is_true ? system_true : system_learned)) {
      return fmt::format("{} dynamics: {}, and the disagreement grew {:.3g}x over the run: the closed loop looks unstable",
                         is_true ? "true" : "learned", verify.message, m.disagreement_ratio);
    }
  }
  return "";
}

namespace {

// |C x_i - x_0| of each of the first 1,000 agents at the end of the run.
nlohmann::json TrackingErrorPerAgent(const NetworkTrajectory& trajectory, const NetworkSystem& system, const Scenario& sc) {
  const auto num_agents = static_cast<size_t>(sc.NumAgents());
  nlohmann::json per_agent = nlohmann::json::object();
  const Eigen::Index last = trajectory.t.size() - 1;
  for (size_t i = 0; i < num_agents && i < 1000 && last >= 0 && trajectory.x.rows() > last; ++i) {
    double e = 0;
    for (int c : system.controlled)
      e = std::max(e, std::abs(trajectory.x(last, static_cast<Eigen::Index>(i) * system.n + c) - system.protocol.reference));
    per_agent[AgentName(sc, static_cast<Eigen::Index>(i))] = FiniteOrNull(e);
  }
  return per_agent;
}

// "gain_common" (one gain for every agent) or "gains" of the first 1,000 agents, row-major.
void AddGainsJson(const GainDesign& design, const Scenario& sc, nlohmann::json* j) {
  auto flat = [](const Eigen::MatrixXd& K) {
    nlohmann::json g = nlohmann::json::array();
    for (Eigen::Index r = 0; r < K.rows(); ++r)
      for (Eigen::Index c = 0; c < K.cols(); ++c) g.push_back(K(r, c));
    return g;
  };
  nlohmann::json gains = nlohmann::json::object();
  if (design.K.size() == 1 && sc.NumAgents() > 1) {
    (*j)["gain_common"] = flat(design.K[0]);
  } else {
    for (size_t i = 0; i < std::min<size_t>(design.K.size(), 1000); ++i) gains[AgentName(sc, static_cast<Eigen::Index>(i))] = flat(design.K[i]);
  }
  (*j)["gains"] = gains;
}

}  // namespace

nlohmann::json ControlRunResult::Metrics(const Graph& graph, const Scenario& sc) const {
  nlohmann::json j;
  const bool tracking = system_true.protocol.protocol == Protocol::kTracking;
  j["feasible"] = design.condition_met && verify_true.stable && verify_learned.stable;
  j["design_condition_met"] = design.condition_met;
  const bool unverified = verify_true.method == "arnoldi-unconverged" || verify_learned.method == "arnoldi-unconverged";
  j["closed_loop_stable"] = unverified ? nlohmann::json(nullptr) : nlohmann::json(verify_true.stable && verify_learned.stable);
  j["margin"] = FiniteOrNull(design.margin);
  j["decay_rate_eig"] = FiniteOrNull(verify_true.decay_rate);
  j["decay_rate_eig_learned"] = FiniteOrNull(verify_learned.decay_rate);
  // The summary figures of the true run, or of the learned one when it is the only one.
  const TrajectoryMetrics& shown = shown_metrics();
  const NetworkTrajectory& shown_trajectory = shown_run();
  j["metrics_from"] = ShowsTrue() ? "true" : "learned";
  j["decay_rate_fit"] = FiniteOrNull(shown.decay_rate_fit);
  j["disagreement_ratio"] = FiniteOrNull(shown.disagreement_ratio);
  j["settling_time"] = FiniteOrNull(shown.settling_time);
  j["tracking_error"] = tracking ? FiniteOrNull(shown.tracking_error) : nlohmann::json(nullptr);
  j["steady_offset"] = tracking ? FiniteOrNull(shown.offset) : nlohmann::json(nullptr);
  if (tracking) j["tracking_error_per_agent"] = TrackingErrorPerAgent(shown_trajectory, system_true, sc);
  j["tracking_error_learned"] = tracking ? FiniteOrNull(metrics_learned.tracking_error) : nlohmann::json(nullptr);
  j["learned_vs_true_max_abs"] = FiniteOrNull(learned_vs_true_max_abs);
  j["control_effort"] = FiniteOrNull(shown_trajectory.control_effort);
  j["control_effort_error"] = FiniteOrNull(shown_trajectory.control_effort_error);
  j["coupling"] = design.coupling;
  j["graph_eigenvalue"] = FiniteOrNull(design.lambda);
  j["design_message"] = design.message;
  j["design_attempts"] = design.attempts;
  j["verification"] = {{"true", verify_true.message}, {"learned", verify_learned.message}};
  j["graph"] = {{"nodes", graph.num_nodes()}, {"edges", graph.NumEdges()}, {"directed", graph.directed()}};
  AddGainsJson(design, sc, &j);
  j["agents"] = sc.NumAgents();
  auto simulation = [](const NetworkTrajectory& tr) {
    return nlohmann::json{{"steps", tr.steps}, {"rejected_steps", tr.rejected_steps}, {"evaluations", tr.evaluations},
                          {"message", tr.message}};
  };
  j["simulation"] = {{"true", simulation(true_run)}, {"learned", simulation(learned_run)}};
  if (design.integral_gain.size()) j["integral_gains_first"] = design.integral_gain.head(std::min<Eigen::Index>(design.integral_gain.size(), 10));
  j["seconds"] = seconds;
  // What the timings depend on beyond the command line: the threads, and glibc's tunables as this
  // process saw them (glibc.malloc.hugetlb changes how large arrays are paged).
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  j["process"] = {{"threads", ThreadCount()}, {"glibc_tunables", tunables != nullptr ? tunables : ""}};
  return j;
}

void WriteTrajectories(const std::string& path, const ControlRunResult& run, const Scenario& sc, Eigen::Index row_stride,
                       bool per_agent) {
  const auto& tt = run.true_run;
  const auto& tl = run.learned_run;
  const Eigen::Index R = std::max(tt.t.size(), tl.t.size());
  const auto& t = tt.t.size() == R ? tt.t : tl.t;
  const Eigen::Index n = run.system_true.n, k = run.system_true.k;
  const auto N = static_cast<Eigen::Index>(sc.NumAgents());
  const std::vector<std::string>& state_names = sc.agents.empty() ? sc.state_names : sc.agents[0].states;
  const Eigen::Index stride = std::max<Eigen::Index>(1, row_stride);
  auto all_states = [&](const NetworkTrajectory& tr) { return per_agent && tr.x.rows() == tr.t.size(); };
  WriteFileAtomically(path, [&](std::ostream& out) {
    std::string line = "t";
    if (tt.t.size()) line += ",disagreement.true";
    if (tl.t.size()) line += ",disagreement.learned";
    for (const auto* tr : {&tt, &tl}) {
      if (tr->t.size() == 0) continue;
      const char* which = tr == &tt ? "true" : "learned";
      if (all_states(*tr)) {
        for (Eigen::Index i = 0; i < N; ++i) {
          const auto& a = sc.agents[static_cast<size_t>(i)];
          for (const auto& s : a.states) line += fmt::format(",{}.{}.{}", a.name, s, which);
          for (const auto& u : a.inputs) line += fmt::format(",{}.{}.{}", a.name, u, which);
        }
      } else {
        for (Eigen::Index c = 0; c < n; ++c)
          for (const char* stat : {"mean", "min", "max"}) line += fmt::format(",{}.{}.{}", state_names[static_cast<size_t>(c)], stat, which);
      }
    }
    out << line << '\n';
    for (Eigen::Index r = 0; r < R; ++r) {
      if (r % stride != 0 && r + 1 != R) continue;
      line = fmt::format("{:.10g}", t[r]);
      for (const auto* tr : {&tt, &tl}) {
        if (tr->t.size() == 0) continue;
        line += r < tr->t.size() ? fmt::format(",{:.10g}", tr->disagreement[r]) : ",";
      }
      for (const auto* tr : {&tt, &tl}) {
        if (tr->t.size() == 0) continue;
        if (all_states(*tr)) {
          for (Eigen::Index i = 0; i < N; ++i) {
            for (Eigen::Index c = 0; c < n; ++c) line += r < tr->t.size() ? fmt::format(",{:.10g}", tr->x(r, i * n + c)) : ",";
            for (Eigen::Index c = 0; c < k; ++c) line += r < tr->t.size() ? fmt::format(",{:.10g}", tr->u(r, i * k + c)) : ",";
          }
        } else {
          for (Eigen::Index c = 0; c < 3 * n; ++c) line += r < tr->t.size() ? fmt::format(",{:.10g}", tr->summary(r, c)) : ",";
        }
      }
      line += '\n';
      out << line;
    }
  });
}

bool NetworkLogOptions::IsValid(std::string* error) const {
  if (!(noise_std >= 0 && std::isfinite(noise_std))) {
    return Refuse(error, fmt::format("--log-noise {}: expected a finite standard deviation >= 0", noise_std));
  }
  return true;
}

namespace {

// A standard normal number, a pure function of (seed, agent, sample, state): Box-Muller on two
// counter-based uniforms.
double LogNoise(std::uint64_t seed, Eigen::Index agent, Eigen::Index sample, Eigen::Index state) {
  std::uint64_t z = SplitMix64(seed);
  z = SplitMix64(z ^ static_cast<std::uint64_t>(agent));
  z = SplitMix64(z ^ static_cast<std::uint64_t>(sample));
  z = SplitMix64(z ^ static_cast<std::uint64_t>(state));
  const double u1 = static_cast<double>((SplitMix64(z ^ 1) >> 11) + 1) * 0x1.0p-53;  // (0, 1]
  const double u2 = static_cast<double>(SplitMix64(z ^ 2) >> 11) * 0x1.0p-53;      // [0, 1)
  return std::sqrt(-2 * std::log(u1)) * std::cos(2 * std::numbers::pi * u2);
}

}  // namespace

namespace {

// Agent i's linear model and gain as the simulation used them; false (K alone set) for a
// nonlinear true agent.
bool SimulatedAgentModel(const ControlRunResult& run, const Scenario& sc, Eigen::Index i, Eigen::MatrixXd* A, Eigen::MatrixXd* B,
                         Eigen::MatrixXd* K) {
  const NetworkSystem& s = run.system_true;
  if (run.network_true) {
    *A = run.network_true->AgentA(i);
    *B = run.network_true->AgentB(i);
    *K = run.network_true->AgentK(i);
    return true;
  }
  const AgentDynamics& d = sc.agents[static_cast<size_t>(i)].dynamics;
  *K = s.protocol.protocol == Protocol::kNone ? Eigen::MatrixXd::Zero(s.k, s.n)
                                              : s.design.K[s.design.K.size() == 1 ? 0 : static_cast<size_t>(i)];
  if (d.type != AgentDynamics::Type::kLinear) return false;
  *A = d.A;
  *B = d.B;
  return true;
}

// DIR/agent_<i>.csv, in parallel: t, the agent's states (with the log noise) and its external
// input; each file is formatted in memory, then written atomically.
void WriteAgentLogs(const std::string& dir, const NetworkLogOptions& options, const ControlRunResult& run, const Scenario& sc,
                    const std::vector<std::string>& states, const std::vector<std::string>& inputs) {
  const NetworkSystem& s = run.system_true;
  const NetworkTrajectory& tr = run.true_run;
  const Eigen::Index N = tr.x.cols() / s.n, n = s.n, k = s.k, R = tr.t.size();
  const MultisineTable excitation(s.excitation, N, static_cast<int>(k));
  parallel_for_rethrowing(0, N, [&](std::int64_t i) {
    const std::vector<std::string>& names =
        i < static_cast<std::int64_t>(sc.agents.size()) ? sc.agents[static_cast<size_t>(i)].states : states;
    fmt::memory_buffer buf;
    fmt::format_to(std::back_inserter(buf), "t,{},{}\n", fmt::join(names, ","), fmt::join(inputs, ","));
    double e[16];
    for (Eigen::Index r = 0; r < R; ++r) {
      fmt::format_to(std::back_inserter(buf), "{:.17g}", tr.t[r]);
      for (Eigen::Index c = 0; c < n; ++c) {
        double v = tr.x(r, i * n + c);
        if (options.noise_std > 0) v += options.noise_std * LogNoise(options.noise_seed, i, r, c);
        fmt::format_to(std::back_inserter(buf), ",{:.17g}", v);
      }
      excitation.Values(i, tr.t[r], e);
      for (Eigen::Index q = 0; q < k; ++q) fmt::format_to(std::back_inserter(buf), ",{:.17g}", e[q]);
      buf.push_back('\n');
    }
    WriteFileAtomically((std::filesystem::path(dir) / fmt::format("agent_{}.csv", i)).string(), std::string(buf.data(), buf.size()));
  }, /*dynamic=*/false, 2);
}

// DIR/graph.csv: row i of the adjacency lists the agents i hears, a_ij = weight of the edge j -> i.
void WriteGraphCsv(const std::string& dir, const Graph& graph) {
  WriteFileAtomically((std::filesystem::path(dir) / "graph.csv").string(), [&](std::ostream& out) {
    fmt::memory_buffer buf;
    fmt::format_to(std::back_inserter(buf), "from,to,weight\n");
    const auto& adj = graph.adjacency();
    for (Eigen::Index i = 0; i < adj.outerSize(); ++i)
      for (Graph::Adjacency::InnerIterator it(adj, i); it; ++it) {
        if (it.value() != 0) fmt::format_to(std::back_inserter(buf), "{},{},{:.17g}\n", it.col(), i, it.value());
      }
    out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
  });
}

// DIR/network.json (core/network_file.h): what network-identify needs beside the logs.
nlohmann::json NetworkJsonOf(const NetworkLogOptions& options, const ControlRunResult& run, const Scenario& sc,
                             const std::vector<std::string>& states, const std::vector<std::string>& inputs,
                             const NetworkSimulationOptions& simulation, Eigen::Index N) {
  const NetworkSystem& s = run.system_true;
  nlohmann::json j;
  j["agents"] = N;
  j["states"] = states;
  j["inputs"] = inputs;
  // Rows are every record_every-th step of h (the last row closes the run); dp45's are not uniform.
  if (simulation.integrator == Integrator::kRk4) {
    const auto steps = static_cast<double>(std::llround(simulation.t_end / simulation.step));
    j["sample_time"] = simulation.t_end / steps * static_cast<double>(simulation.record_every);
  } else {
    j["sample_time"] = nullptr;
  }
  j["excitation"] = {{"type", "multisine"},
                     {"amplitude", s.excitation.amplitude},
                     {"components", s.excitation.components},
                     {"band", {s.excitation.min_frequency, s.excitation.max_frequency}},
                     {"seed", s.excitation.seed}};
  j["noise"] = {{"std", options.noise_std}, {"seed", options.noise_seed}};
  j["protocol"] = NameOf(s.protocol.protocol);
  if (s.protocol.protocol == Protocol::kTracking) {
    j["tracking"] = {{"leaders", s.protocol.leaders}, {"reference", s.protocol.reference}, {"feedforward", s.protocol.feedforward}};
  }
  nlohmann::json coupling = nlohmann::json::array(), truth = nlohmann::json::array();
  for (Eigen::Index i = 0; i < N; ++i) {
    Eigen::MatrixXd A, B, K;
    if (SimulatedAgentModel(run, sc, i, &A, &B, &K)) {
      coupling.push_back(MatrixToJson(B * K));
      truth.push_back({{"A", MatrixToJson(A)}, {"B", MatrixToJson(B)}});
    } else {
      coupling.push_back(nullptr);
      truth.push_back(nullptr);
    }
  }
  j["inner_coupling"] = std::move(coupling);
  j["true_dynamics"] = std::move(truth);
  return j;
}

}  // namespace

void WriteNetworkLogs(const std::string& dir, const NetworkLogOptions& options, const ControlRunResult& run, const Scenario& sc,
                      const Graph& graph, const NetworkSimulationOptions& simulation) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  const NetworkSystem& s = run.system_true;
  const NetworkTrajectory& tr = run.true_run;
  const Eigen::Index N = graph.num_nodes(), n = s.n, k = s.k, R = tr.t.size();
  if (!s.excitation.enabled()) throw InputError("--logs needs --excitation AMP > 0");
  if (R == 0 || tr.x.rows() != R || tr.x.cols() != N * n) {
    throw InputError("--logs needs the true run with every agent's states recorded");
  }
  const std::vector<std::string>& states = sc.agents.empty() ? sc.state_names : sc.agents[0].states;
  std::vector<std::string> inputs;
  for (Eigen::Index r = 0; r < k; ++r) inputs.push_back(k == 1 ? std::string("e") : fmt::format("e{}", r + 1));
  std::filesystem::create_directories(dir);
  WriteAgentLogs(dir, options, run, sc, states, inputs);
  WriteGraphCsv(dir, graph);
  WriteFileAtomically((std::filesystem::path(dir) / "network.json").string(),
                      NetworkJsonOf(options, run, sc, states, inputs, simulation, N).dump(1) + "\n");
}

}  // namespace mfdc::cli
