#include "cli/control_distributed.h"

#include <fmt/format.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <optional>

#include "cli/control_run.h"
#include "cli/option_names.h"
#include "cli/options.h"
#include "core/atomic_file.h"
#include "core/echo.h"
#include "core/error.h"
#include "core/parallel_for.h"
#include "distributed/distributed_network.h"
#include "distributed/mpi_context.h"
#include "distributed/partition.h"
#include "graphs/graph_spec.h"
#include "graphs/laplacian_spectrum.h"

namespace mfdc::cli {

namespace {

// The options the distributed run cannot honour, refused alike on every rank (they depend on the
// command line only).
void RefuseUnsupported(const ControlRequest& r) {
  const std::string under = fmt::format("under MPI ({} ranks)", MpiContext::Size());
  auto refuse = [&](const std::string& what, const std::string& instead) {
    throw InputError(fmt::format("{} is not available {}: {}", what, under, instead));
  };
  if (r.dynamics != "true") refuse(fmt::format("--dynamics {}", r.dynamics), "a population runs with --dynamics true");
  if (!r.models.empty()) refuse("--models", "learned models need the single-process run");
  if (r.protocol != "consensus" && r.protocol != "none") refuse(fmt::format("--protocol {}", r.protocol), "use consensus or none");
  if (r.gain.empty() && r.protocol != "none" && r.design != "riccati") {
    refuse(fmt::format("--design {}", r.design), "the LMI design needs the single-process run (use riccati or --gain)");
  }
  if (r.feedforward) refuse("--feedforward", "it belongs to tracking, which needs the single-process run");
  if (r.integral) refuse("--integral", "integral action needs the single-process run");
  if (r.excitation != 0) refuse(fmt::format("--excitation {}", r.excitation), "the distributed run has no external input");
  if (!r.logs.empty()) refuse("--logs", "identification logs need the single-process run");
  if (r.trajectories == "all") refuse("--trajectories all", "the distributed run records summary statistics (--trajectories summary)");
  if (r.trajectories != "summary" && r.trajectories != "auto") {
    throw InputError(fmt::format("--trajectories {}: expected all, summary or auto", r.trajectories));
  }
}

// The run's options from the request: the protocol and the simulation (no per-agent records).
ControlRunOptions DistributedRunOptions(const ControlRequest& r) {
  ControlRunOptions o;
  o.protocol.protocol = ParseEnum<Protocol>(r.protocol, "--protocol");
  o.simulation = SimulationOf(r);
  o.simulation.record_states = false;
  if (r.every < 0) throw InputError(fmt::format("--every {}: expected >= 0", r.every));
  return o;
}

// Decimation as the single-process run's summary: at most 20,000 samples (rk4), every accepted
// step (dp45, taylor: they are few and long).
void SetDistributedRecording(const ControlRequest& r, int n, NetworkSimulationOptions* simulation) {
  const auto steps = static_cast<Eigen::Index>(std::llround(r.t_end / r.step));
  if (r.every > 0) {
    simulation->record_every = r.every;
  } else if (simulation->integrator == Integrator::kRk4) {
    simulation->record_every = std::max<Eigen::Index>({1, steps / 20000, steps * 6 * n / 4000000});
  }
}

// --gain K1,K2,... as the k x n gain (row-major), checked against the agents' sizes.
Eigen::MatrixXd GivenGain(const std::string& gain, int n, int k) {
  const auto g = ParseNumberList(gain, "--gain");
  if (static_cast<Eigen::Index>(g.size()) != n * k) {
    throw InputError(fmt::format("--gain has {} entries, expected {} (k x n = {} x {})", g.size(), n * k, k, n));
  }
  return Eigen::Map<const Eigen::MatrixXd>(g.data(), n, k).transpose();
}

// lambda_2 on rank 0 from the whole graph every rank holds (Lanczos, graphs/laplacian_spectrum.h),
// shared with every rank; a failure or a disconnected graph is thrown on every rank alike.
double DistributedLambda2(const Graph& graph) {
  std::string spectrum_error;
  double lambda = 0;
  if (MpiContext::Rank() == 0) {
    try {
      lambda = ComputeLaplacianSpectrum(graph).beta;
      if (!(lambda > 0)) spectrum_error = fmt::format("the graph is disconnected (lambda_2 = {:.3g}): consensus cannot be designed", lambda);
    } catch (const std::exception& e) {
      spectrum_error = e.what();
    }
  }
  spectrum_error = FirstErrorOnAnyRank(spectrum_error);
  if (!spectrum_error.empty()) throw NumericalError(spectrum_error);
  return MpiContext::AllreduceSum(MpiContext::Rank() == 0 ? lambda : 0.0);
}

// The largest of values recorded from several threads.
class AtomicMax {
 public:
  void Record(double m) {
    double seen = value_.load();
    while (m > seen && !value_.compare_exchange_weak(seen, m)) {
    }
  }
  double value() const { return value_.load(); }

 private:
  std::atomic<double> value_{-HUGE_VAL};
};

// The agents of this rank as a DistributedNetwork under the Riccati design of the single-process
// run (c = factor / (2 lambda_2) in d->coupling; each agent's P_i, K_i = c R^-1 B^T P_i and margin
// on its owning rank, or one P from the mean of all N agents' A_i with --common-gain), or under
// the gain K (given, or none). d->margin is the largest margin over all ranks.
std::unique_ptr<DistributedNetwork> BuildDistributedNetwork(const ControlRequest& r, const Graph& graph, const Partition& partition,
                                           const AgentPopulation& pop, bool design, Eigen::MatrixXd* K, GainDesign* d) {
  const int rank = MpiContext::Rank();
  const int n = static_cast<int>(pop.A.rows());
  GainDesignOptions design_options;
  design_options.coupling_factor = r.coupling_factor;
  design_options.common_gain = r.common_gain;
  AtomicMax margin;
  Eigen::MatrixXd P_mean;
  if (design && r.common_gain) {
    // Each rank sums its own draws (the gain is needed before the network is built, to project
    // its halo).
    LinearAgent mean{Eigen::MatrixXd::Zero(n, n), pop.B};
    std::vector<double> sum(static_cast<size_t>(n * n), 0.0), A(static_cast<size_t>(n * n)), x0(static_cast<size_t>(n));
    for (std::int64_t g = partition.Begin(rank); g < partition.End(rank); ++g) {
      pop.Draw(partition.Original(g), A.data(), x0.data());
      for (size_t q = 0; q < sum.size(); ++q) sum[q] += A[q];
    }
    MpiContext::AllreduceSum(&sum);
    mean.A = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(sum.data(), n, n) /
             static_cast<double>(pop.count);
    P_mean = RiccatiSolution(mean, design_options, "mean of the agents");
    *K = RiccatiGain(mean, P_mean, design_options, d->coupling);
  }
  const HaloContent halo = r.halo == "states" ? HaloContent::kStates : HaloContent::kProjected;
  const DistributedNetwork::PerAgentGains per_agent{[&](std::int64_t agent, const Eigen::Ref<const Eigen::MatrixXd>& A) {
    const LinearAgent a{A, pop.B};
    const Eigen::MatrixXd P = RiccatiSolution(a, design_options, fmt::format("agent {}", agent));
    margin.Record(RiccatiMargin(a, P, design_options, d->coupling, d->lambda));
    return RiccatiGain(a, P, design_options, d->coupling);
  }};
  auto network = design && !r.common_gain ? std::make_unique<DistributedNetwork>(graph, partition, pop, per_agent)
                                          : std::make_unique<DistributedNetwork>(graph, partition, pop, *K, halo);
  if (design && r.common_gain) {
    // Each agent's margin under the common P, from the A_i the network drew.
    const LinearNetwork& local = network->local_network();
    parallel_for(0, network->halo().num_owned(), [&](std::int64_t l) {
      margin.Record(RiccatiMargin(LinearAgent{local.AgentA(l), pop.B}, P_mean, design_options, d->coupling, d->lambda));
    }, false, 4096);
  }
  if (design) {
    d->margin = MpiContext::AllreduceMax(margin.value());
    d->condition_met = d->margin < 0;
    d->message = RiccatiMessage(design_options, d->coupling, d->lambda);
  }
  return network;
}

// The single-process run's result, filled with what the distributed run knows: no eigenvalue
// check over ranks, no learned side.
ControlRunResult DistributedResult(const ControlRequest& r, const ControlRunOptions& o, const AgentPopulation& pop, bool design,
                                   const GainDesign& d, const Eigen::MatrixXd& K, const NetworkTrajectory& trajectory) {
  ControlRunResult run;
  run.design = d;
  run.design.r = Eigen::VectorXd();
  if (design) {
    if (r.common_gain) run.design.K = {K};
    if (!r.common_gain) run.design.message += ", each on its owning rank";
  } else if (o.protocol.protocol != Protocol::kNone) {
    run.design.condition_met = true;
    run.design.K = {K};
    run.design.message = "given gain";
  } else {
    run.design.condition_met = true;
    run.design.message = "open loop: no gains";
  }
  run.verify_true.stable = true;
  run.verify_true.method = "unavailable-mpi";
  run.verify_true.message = "closed-loop eigenvalues: not available under MPI (run single-process to verify)";
  run.verify_learned = run.verify_true;
  run.system_true.n = static_cast<int>(pop.A.rows());
  run.system_true.k = static_cast<int>(pop.B.cols());
  run.system_true.protocol = o.protocol;
  run.system_true.controlled = ControlledStates(pop.B);
  run.true_run = trajectory;
  run.metrics_true = ComputeMetrics(run.true_run, run.system_true);
  run.learned_vs_true_max_abs = std::numeric_limits<double>::quiet_NaN();
  return run;
}

// What the halo exchanges cost: one exchange per right-hand side (4 per RK4 step, 6 per DP45
// attempt, one per Taylor term: their mean per step, the one figure that is not a whole number).
struct HaloTraffic {
  nlohmann::json exchanges_per_step;
  std::int64_t bytes_per_exchange = 0, bytes_per_step = 0, state_bytes = 0;
  std::int64_t cut_edges = 0;
  std::string partition_method;
};

HaloTraffic MeasureHaloTraffic(const NetworkSimulationOptions& simulation, const DistributedNetwork& network,
                               const NetworkTrajectory& trajectory, std::int64_t cut_edges, const std::string& partition_method) {
  HaloTraffic h;
  h.cut_edges = cut_edges;
  h.partition_method = partition_method;
  h.exchanges_per_step = 4;
  if (simulation.integrator == Integrator::kDormandPrince45) h.exchanges_per_step = 6;
  if (simulation.integrator == Integrator::kTaylor) {
    h.exchanges_per_step = static_cast<double>(trajectory.evaluations) / static_cast<double>(std::max<Eigen::Index>(1, trajectory.steps));
  }
  h.bytes_per_exchange = network.HaloBytesPerExchange();
  h.state_bytes = network.StateBytes();
  h.bytes_per_step = static_cast<std::int64_t>(std::llround(h.exchanges_per_step.get<double>() * static_cast<double>(h.bytes_per_exchange)));
  return h;
}

// DIR/metrics.json of a distributed run: the single-process run's keys where they make sense,
// null where the run cannot tell (no eigenvalue check), and "mpi".
nlohmann::json DistributedMetrics(const ControlRequest& r, const ControlRunResult& run, const Scenario& sc,
                                  const DistributedNetwork& network, const Partition& partition, const HaloTraffic& h,
                                  const nlohmann::json& graph_summary, bool design, double rss_max, double rss_sum) {
  nlohmann::json metrics = run.Metrics(network.local_network().graph(), sc);
  metrics["graph"] = graph_summary;
  metrics["feasible"] = nullptr;  // unverified: no eigenvalue check over ranks
  // A design condition is met only on a closed loop verified stable (as single-process runs
  // decide it); each agent's Riccati margin alone does not make a heterogeneous loop stable.
  metrics["design_condition_met"] = nullptr;
  metrics["riccati_margins_negative"] = design ? nlohmann::json(run.design.margin < 0) : nlohmann::json(nullptr);
  metrics["closed_loop_stable"] = nullptr;
  metrics["decay_rate_eig"] = nullptr;
  metrics["decay_rate_eig_learned"] = nullptr;
  if (!design) {
    metrics["margin"] = nullptr;
    metrics["graph_eigenvalue"] = nullptr;
  }
  metrics["verify"] = {{"available", false}, {"reason", "the closed-loop eigenvalue check runs single-process only"}};
  metrics["mpi"] = {{"ranks", MpiContext::Size()},
                    {"cut_edges", h.cut_edges},
                    {"halo_bytes_per_exchange", h.bytes_per_exchange},
                    {"halo_values_per_agent", network.halo().values_per_halo_agent()},
                    {"exchanges_per_step", h.exchanges_per_step},
                    {"halo_bytes_per_step", h.bytes_per_step},
                    {"state_bytes", h.state_bytes},
                    {"halo_fraction", static_cast<double>(h.bytes_per_exchange) / static_cast<double>(h.state_bytes)},
                    {"halo_fraction_per_step", static_cast<double>(h.bytes_per_step) / static_cast<double>(h.state_bytes)},
                    {"partition", partition.offsets},
                    {"partition_method", h.partition_method},
                    {"peak_rss_mb_max", rss_max},
                    {"peak_rss_mb_total", rss_sum}};
  metrics["protocol"] = r.protocol;
  metrics["design"] = r.protocol == "none" ? "none" : design ? (r.common_gain ? "riccati-common" : "riccati") : "given";
  metrics["status"] = run.ok() ? "ok" : run.Problem();
  return metrics;
}

void PrintDistributedSummary(const ControlRequest& r, const ControlRunResult& run, const DistributedNetwork& network,
                             const HaloTraffic& h, bool design, double per_step, double rss_max) {
  auto number = [](double v) { return std::isfinite(v) ? fmt::format("{:.4g}", v) : std::string("n/a"); };
  fmt::print("{}\n{}\n", run.design.message, run.verify_true.message);
  if (design) {
    fmt::print(stderr, "mfdc: warning: the design is not verified on the closed loop under MPI; run `mfdc design` or a "
                       "single-process `control` for its certificate\n");
  }
  fmt::print("disagreement ratio {:.3e}, decay rate: eigenvalues n/a, fit {}; settling time {} s\n",
             run.metrics_true.disagreement_ratio, number(run.metrics_true.decay_rate_fit), number(run.metrics_true.settling_time));
  fmt::print("mpi: {} ranks ({} partition), {} cut edges, halo {} bytes per exchange ({:.1f} % of the state's {} bytes; {} value{} per "
             "halo agent), {} per step ({:g} exchanges), {:.3g} s per step, peak RSS {:.0f} MB per rank (max)\n",
             MpiContext::Size(), h.partition_method, h.cut_edges, h.bytes_per_exchange,
             100.0 * static_cast<double>(h.bytes_per_exchange) / static_cast<double>(h.state_bytes), h.state_bytes,
             network.halo().values_per_halo_agent(), network.halo().values_per_halo_agent() == 1 ? "" : "s", h.bytes_per_step,
             h.exchanges_per_step.get<double>(), per_step, rss_max);
  fmt::print("wrote {}/metrics.json, {}/trajectories.csv\n", r.out, r.out);
}

// Rank 0's outputs: DIR/trajectories.csv, DIR/metrics.json and the summary on stdout. Returns
// the error that stopped them ("" when written).
std::string WriteDistributedOutputs(const ControlRequest& r, const Scenario& sc, const DistributedNetwork& network,
                                    const Partition& partition, const HaloTraffic& traffic, const nlohmann::json& graph_summary,
                                    bool design, std::chrono::steady_clock::time_point t_start, double rss_max, double rss_sum,
                                    nlohmann::json* seconds, ControlRunResult* run) {
  namespace fs = std::filesystem;
  try {
    const auto t0 = std::chrono::steady_clock::now();
    WriteTrajectories((fs::path(r.out) / "trajectories.csv").string(), *run, sc, 1, /*per_agent=*/false);
    (*seconds)["write"] = SecondsSince(t0);
    (*seconds)["total"] = SecondsSince(t_start);
    run->seconds = *seconds;
    const nlohmann::json metrics =
        DistributedMetrics(r, *run, sc, network, partition, traffic, graph_summary, design, rss_max, rss_sum);
    WriteFileAtomically((fs::path(r.out) / "metrics.json").string(), metrics.dump(2) + "\n");
    PrintDistributedSummary(r, *run, network, traffic, design, (*seconds)["per_step"].get<double>(), rss_max);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

// The distributed run takes a population, drawn on demand on each agent's rank.
const AgentPopulation& PopulationOf(const Scenario& sc, const std::string& source) {
  if (!sc.population) {
    throw InputError(fmt::format("{}: explicit agents are not available under MPI ({} ranks): the distributed run takes a "
                                 "population (mfdc scenario --agents N)",
                                 source, MpiContext::Size()));
  }
  return *sc.population;
}

// --partition: index blocks where the numbering is local (lattices and small worlds before
// rewiring), the graph partitioner where it says nothing (the graph is then renumbered rank by
// rank); or as given.
std::string PartitionMethod(const ControlRequest& r) {
  if (r.partition != "auto") return r.partition;
  const bool local_numbering = r.graph == "path" || r.graph == "ring" || r.graph.rfind("grid:", 0) == 0 ||
                               r.graph.rfind("ws:", 0) == 0;
  return local_numbering ? "contiguous" : "metis";
}

int Run(const ControlRequest& r) {
  using Clock = std::chrono::steady_clock;
  const auto t_start = Clock::now();
  const int ranks = MpiContext::Size(), rank = MpiContext::Rank();
  RefuseUnsupported(r);
  ControlRunOptions o = DistributedRunOptions(r);
  auto t0 = Clock::now();
  const Scenario sc = Scenario::Load(r.scenario);
  nlohmann::json seconds = nlohmann::json::object();
  seconds["scenario"] = SecondsSince(t0);
  const AgentPopulation& pop = PopulationOf(sc, r.scenario);
  const int n = static_cast<int>(pop.A.rows()), k = static_cast<int>(pop.B.cols());
  const bool design = o.protocol.protocol != Protocol::kNone && r.gain.empty();
  Eigen::MatrixXd K = o.protocol.protocol != Protocol::kNone && !design ? GivenGain(r.gain, n, k) : Eigen::MatrixXd::Zero(k, n);
  SetDistributedRecording(r, n, &o.simulation);

  // Every rank builds the (seeded, identical) graph, keeps its own rows and drops the rest.
  t0 = Clock::now();
  auto graph = std::make_unique<Graph>(MakeGraph(r.graph, pop.count, r.seed));
  seconds["graph"] = SecondsSince(t0);
  const nlohmann::json graph_summary = {{"nodes", pop.count}, {"edges", graph->NumEdges()}, {"directed", graph->directed()}};
  t0 = Clock::now();
  const std::string method = PartitionMethod(r);
  GainDesign d;
  if (design) {
    const auto t_design = Clock::now();
    d.lambda = DistributedLambda2(*graph);
    d.coupling = r.coupling_factor / (2 * d.lambda);
    seconds["spectrum"] = MpiContext::AllreduceMax(SecondsSince(t_design));
  }
  const Partition partition = method == "metis" ? PartitionMetis(*graph, ranks) : PartitionContiguous(*graph, ranks);
  if (!partition.order.empty()) *graph = RenumberedGraph(*graph, partition.order);
  seconds["partition"] = MpiContext::AllreduceMax(SecondsSince(t0));
  t0 = Clock::now();
  const std::int64_t cut = CutEdges(*graph, partition);
  const std::unique_ptr<DistributedNetwork> network = BuildDistributedNetwork(r, *graph, partition, pop, design, &K, &d);
  graph.reset();
  seconds["agents"] = MpiContext::AllreduceMax(SecondsSince(t0));
  const DistributedRun dr = SimulateDistributed(o.simulation, *network);
  const HaloTraffic traffic = MeasureHaloTraffic(o.simulation, *network, dr.trajectory, cut, method);
  seconds["simulate"] = MpiContext::AllreduceMax(dr.seconds);
  seconds["halo_wait_max"] = MpiContext::AllreduceMax(dr.seconds_wait);
  seconds["per_step"] = seconds["simulate"].get<double>() / static_cast<double>(std::max<Eigen::Index>(1, dr.trajectory.steps));
  const double rss_max = MpiContext::AllreduceMax(PeakResidentMib()), rss_sum = MpiContext::AllreduceSum(PeakResidentMib());
  ControlRunResult run = DistributedResult(r, o, pop, design, d, K, dr.trajectory);
  // Rank 0 writes; a failure there is every rank's.
  const std::string write_error =
      FirstErrorOnAnyRank(rank == 0 ? WriteDistributedOutputs(r, sc, *network, partition, traffic, graph_summary, design, t_start,
                                                              rss_max, rss_sum, &seconds, &run)
                                    : std::string());
  if (!write_error.empty()) throw InputError(write_error);
  if (!run.ok()) throw NumericalError(run.Problem());
  return 0;
}

}  // namespace

int RunDistributedControl(const ControlRequest& request) {
  try {
    return Run(request);
  } catch (const std::exception& e) {
    // Every rank meets the same error (each is decided from the command line, the scenario file
    // or a reduced value), so rank 0 alone reports it.
    if (MpiContext::Rank() == 0) fmt::print(stderr, "mfdc: error: {}\n", Echo(InCommandLineTerms(e.what()), kMaxMessageBytes));
    return 1;
  }
}

}  // namespace mfdc::cli
