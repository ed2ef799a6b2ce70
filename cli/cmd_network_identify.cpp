// mfdc network-identify: the agents and the graph of a coupled network from one log per agent
// (graphs/network_identification.h).
#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "cli/commands.h"
#include "cli/options.h"
#include "core/atomic_file.h"
#include "core/echo.h"
#include "core/error.h"
#include "core/json_input.h"
#include "core/network_file.h"
#include "core/progress.h"
#include "graphs/edge_list.h"
#include "graphs/network_identification.h"

namespace mfdc::cli {

namespace {

namespace fs = std::filesystem;

// "g11,g12;g21,g22": rows separated by ';', entries by ','.
Eigen::MatrixXd ParseMatrix(const std::string& text, const std::string& option) {
  std::vector<std::vector<double>> rows;
  std::string row;
  std::stringstream in(text);
  while (std::getline(in, row, ';')) rows.push_back(ParseNumberList(row, option));
  if (rows.empty() || rows[0].empty()) throw InputError(fmt::format("{} '{}': expected rows 'g11,g12;g21,g22'", option, Echo(text)));
  Eigen::MatrixXd G(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(rows[0].size()));
  for (size_t r = 0; r < rows.size(); ++r) {
    if (rows[r].size() != rows[0].size()) {
      throw InputError(fmt::format("{} {}: row {} has {} entries, row 1 has {}", option, Echo(text), r + 1, rows[r].size(), rows[0].size()));
    }
    for (size_t c = 0; c < rows[r].size(); ++c) G(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = rows[r][c];
  }
  return G;
}

// max over the linear agents, equations and library terms of |identified - true| with the true
// model dx_i = A_i x_i + B_i e_i (every other term zero); none when no agent is linear (null).
std::optional<double> CoefficientMaxError(const std::vector<SparseModel>& models, const NetworkFile& network, const std::string& path) {
  const auto& truth = network.true_dynamics;
  if (truth.size() != models.size()) {
    throw InputError(fmt::format("{}: true_dynamics lists {} agents, the logs {}", path, truth.size(), models.size()));
  }
  std::optional<double> worst;
  for (size_t i = 0; i < models.size(); ++i) {
    if (!truth[i]) continue;  // a nonlinear agent
    const std::string where = fmt::format("{}: true_dynamics[{}]", path, i);
    const Eigen::MatrixXd& A = truth[i]->A;
    const Eigen::MatrixXd& B = truth[i]->B;
    const SparseModel& m = models[i];
    const auto n = static_cast<int>(m.states().size());
    const auto inputs = static_cast<Eigen::Index>(m.inputs().size());
    if (A.rows() != n || A.cols() != n || B.rows() != n || B.cols() != inputs) {
      throw InputError(fmt::format("{}: expected A {}x{} and B {}x{} (the logs' states and inputs), found {}x{} and {}x{}",
                                   where, n, n, n, inputs, A.rows(), A.cols(), B.rows(), B.cols()));
    }
    if (!worst) worst = 0.0;
    for (int k = 0; k < m.library().size(); ++k) {
      const Term& term = m.library().term(k);
      for (int r = 0; r < n; ++r) {
        double expected = 0;
        if (term.kind == Term::Kind::kMonomial && term.Degree() == 1) {
          const auto v = static_cast<Eigen::Index>(std::find(term.exponents.begin(), term.exponents.end(), 1) - term.exponents.begin());
          expected = v < n ? A(r, v) : B(r, v - n);
        }
        *worst = std::max(*worst, std::abs(m.coefficients()(k, r) - expected));
      }
    }
  }
  return worst;
}

}  // namespace

namespace {

// The options of `mfdc network-identify`, with the command line's defaults.
struct NetworkIdentifyRequest {
  std::string logs, out, candidates = "all", shared, truth, coupling = "auto", library = "paper", inputs, solver = "spqr";
  std::string sg_window = "auto", sg_order = "auto";
  bool symmetric = false;
  double threshold = 0.05, coupling_threshold = 0.05;
  int max_sweeps = 10;
};

// LOGS/network.json, when the run that wrote the logs left one.
struct NetworkJson {
  std::string path;
  nlohmann::json value;  // null without the file
  NetworkFile file;
};

NetworkJson ReadNetworkJson(const std::string& logs) {
  NetworkJson n;
  n.path = (fs::path(logs) / "network.json").string();
  if (fs::exists(n.path)) {
    n.value = ReadJsonFile(n.path);
    n.file = NetworkFileFromJson(n.value, n.path);
  }
  return n;
}

// The inner couplings G_i: given (--coupling), or network.json's (auto).
void ResolveInnerCoupling(const NetworkIdentifyRequest& a, const NetworkJson& network, NetworkIdentifyOptions* o) {
  if (a.coupling != "auto") {
    o->inner_coupling = {ParseMatrix(a.coupling, "--coupling")};
    return;
  }
  if (network.value.is_null()) {
    throw InputError(fmt::format("--coupling auto: no {}; give the inner coupling, e.g. --coupling '0.5,0.2;0,0'", network.path));
  }
  if (network.file.inner_coupling.empty()) {
    throw InputError(fmt::format("{}: no \"inner_coupling\"; give --coupling 'g11,g12;g21,g22'", network.path));
  }
  for (size_t i = 0; i < network.file.inner_coupling.size(); ++i) {
    if (!network.file.inner_coupling[i]) {
      throw InputError(fmt::format("{}: inner_coupling[{}]: expected an n x n matrix, found null (the agent's gain is "
                                   "not linear); give --coupling 'g11,g12;g21,g22'",
                                   network.path, i));
    }
    o->inner_coupling.push_back(*network.file.inner_coupling[i]);
  }
  o->inner_coupling_source = network.path + ": inner_coupling";
}

// The options of the request, checked; reads LOGS/network.json into *network on the way.
NetworkIdentifyOptions ResolveNetworkIdentify(const NetworkIdentifyRequest& a, NetworkJson* network) {
  NetworkIdentifyOptions o;
  o.candidates = a.candidates;
  o.symmetric = a.symmetric;
  o.shared = SplitList(a.shared);
  o.library = a.library;
  o.threshold = a.threshold;
  o.coupling_threshold = a.coupling_threshold;
  o.max_sweeps = a.max_sweeps;
  o.solver = ParseEnum<JointSolver>(a.solver, "--solver");
  // The Savitzky-Golay options as identify parses them.
  IdentifyCliOptions sg;
  sg.sg_window = a.sg_window;
  sg.sg_order = a.sg_order;
  const IdentifyOptions io = sg.Resolve();
  o.sg_window = io.sg_window;
  o.sg_order = io.sg_order;
  *network = ReadNetworkJson(a.logs);
  ResolveInnerCoupling(a, *network, &o);
  std::string error;
  if (!o.IsValid(&error)) throw InputError(error);
  return o;
}

// network.json describes the run that wrote the logs: an agent count that is not theirs means
// the file (and its inner coupling) belongs to another run.
void CheckNetworkJsonAgents(const NetworkJson& network, Eigen::Index N, const std::string& logs) {
  if (!network.value.is_object() || !network.value.contains("agents")) return;
  const std::string where = network.path + ": agents";
  if (Integer(network.value["agents"], where, 1, 10000001) != N) {
    throw InputError(fmt::format("{}: expected {}, the number of agent_<i>.csv logs in {}, found {}", where, N, Echo(logs),
                                 Found(network.value["agents"])));
  }
}

// network_metrics.json without its timings: the regression's sizes, and the estimate against
// the true graph (--truth) and the true agents (network.json) where they are known.
nlohmann::json NetworkMetrics(const NetworkIdentifyRequest& a, const NetworkIdentifyOptions& o, const NetworkLogs& logs,
                              const NetworkIdentification& result, const std::vector<Edge>& truth,
                              const NetworkJson& network) {
  const bool ok = result.ok();
  nlohmann::json metrics;
  metrics["status"] = ok ? "ok" : "rank_deficient";
  metrics["message"] = result.message;
  metrics["agents"] = logs.agents.size();
  metrics["samples"] = logs.t.size();
  metrics["candidates"] = a.candidates;
  metrics["symmetric"] = a.symmetric;
  metrics["shared"] = o.shared;
  metrics["solver"] = a.solver;
  const auto& s = result.regression;
  metrics["unknowns"] = s.unknowns;
  metrics["compressed_rows"] = s.rows;
  metrics["data_rows"] = s.data_rows;
  metrics["nonzeros"] = s.nonzeros;
  metrics["sweeps"] = s.sweeps;
  metrics["rank"] = s.rank;
  for (const char* key : {"precision", "recall", "weight_max_error", "weight_rms_error", "agent_coefficient_max_error"}) {
    metrics[key] = nullptr;
  }
  metrics["edges_recovered"] = result.edges.size();
  if (ok && !a.truth.empty()) {
    const EdgeRecovery e = CompareEdges(result.edges, truth);
    metrics["precision"] = e.precision;
    metrics["recall"] = e.recall;
    metrics["weight_max_error"] = e.weight_max_error;
    metrics["weight_rms_error"] = e.weight_rms_error;
    metrics["true_edges"] = e.true_edges;
    metrics["correct_edges"] = e.correct_edges;
  }
  if (ok && !network.file.true_dynamics.empty()) {
    if (const auto error = CoefficientMaxError(result.models, network.file, network.path)) metrics["agent_coefficient_max_error"] = *error;
  }
  return metrics;
}

// OUT/graph.csv and OUT/agent_<i>.json of an estimate; without one (a failed run), removes an
// earlier run's so that none lies beside this run's failure record.
void WriteNetworkEstimate(const std::string& out, const NetworkIdentification& result, bool symmetric, Eigen::Index N) {
  fs::create_directories(out);
  if (!result.ok()) {
    std::error_code ignored;
    fs::remove(fs::path(out) / "graph.csv", ignored);
    for (Eigen::Index i = 0; i < N; ++i) fs::remove(fs::path(out) / fmt::format("agent_{}.json", i), ignored);
    return;
  }
  // The estimate's arcs, each with its own weight: a directed edge list, unless the weights were
  // fitted symmetric (graphs/edge_list.h's rule reads either back as written).
  std::string graph = symmetric ? "from,to,weight\n" : "from,to,weight\n# directed\n";
  for (const Edge& e : result.edges) graph += fmt::format("{},{},{:.17g}\n", e.from, e.to, e.weight);
  for (Eigen::Index i = 0; i < N; ++i) result.models[static_cast<size_t>(i)].Save((fs::path(out) / fmt::format("agent_{}.json", i)).string());
  WriteFileAtomically((fs::path(out) / "graph.csv").string(), graph);
}

int RunNetworkIdentify(const NetworkIdentifyRequest& a) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  NetworkJson network;
  const NetworkIdentifyOptions o = ResolveNetworkIdentify(a, &network);
  auto t0 = Clock::now();
  BeginProgressStage("reading the agents' logs");
  const NetworkLogs logs = ReadNetworkLogs(a.logs, SplitList(a.inputs));
  const double seconds_read = SecondsSince(t0);
  const auto N = static_cast<Eigen::Index>(logs.agents.size());
  CheckNetworkJsonAgents(network, N, a.logs);
  std::vector<Edge> truth;
  if (!a.truth.empty()) truth = ReadEdgeList(a.truth, N, {}, /*directed=*/true).Edges();

  NetworkIdentification result;
  IdentifyNetwork(o, logs, &result);  // false exactly when !result.ok()
  nlohmann::json metrics = NetworkMetrics(a, o, logs, result, truth, network);
  WriteNetworkEstimate(a.out, result, a.symmetric, N);
  metrics["seconds"] = {{"read", seconds_read},
                        {"prepare", result.seconds_prepare},
                        {"compress", result.seconds_compress},
                        {"solve", result.seconds_solve},
                        {"first_sweep", result.regression.seconds_first_sweep},
                        {"total", SecondsSince(start)}};
  metrics["peak_rss_mib"] = PeakResidentMib();
  WriteFileAtomically((fs::path(a.out) / "network_metrics.json").string(), metrics.dump(2) + "\n");
  if (!result.ok()) throw NumericalError(fmt::format("{}: {}", a.logs, result.message));
  auto number = [](const nlohmann::json& v) { return v.is_null() ? std::string("n/a") : fmt::format("{:.6g}", v.get<double>()); };
  fmt::print("{} agents, {} unknowns: {}\n", N, result.regression.unknowns, result.message);
  fmt::print("{} edges recovered; precision {}, recall {}, weight max error {}, agent coefficient max error {}\n",
             result.edges.size(), number(metrics["precision"]), number(metrics["recall"]), number(metrics["weight_max_error"]),
             number(metrics["agent_coefficient_max_error"]));
  fmt::print("{:.2f} s (read {:.2f}, prepare {:.2f}, compress {:.2f}, solve {:.2f}), peak {:.0f} MiB; wrote {}/graph.csv, "
             "{}/agent_<i>.json, {}/network_metrics.json\n",
             SecondsSince(start), seconds_read, result.seconds_prepare, result.seconds_compress, result.seconds_solve,
             PeakResidentMib(), a.out, a.out, a.out);
  return 0;
}

}  // namespace

Command AddNetworkIdentifyCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("network-identify", "Identify the agents and the graph of a coupled network from its agents' logs");
  sub->footer(
      "Examples:\n"
      "  mfdc network-identify --logs out/logs --out out/network\n"
      "  mfdc network-identify --logs out/logs --candidates knn:20 --symmetric --out out/network");
  auto a = std::make_shared<NetworkIdentifyRequest>();
  sub->add_option("--logs", a->logs, "Folder of agent_<i>.csv logs (t, states, external input), e.g. from control --logs")->required();
  sub->add_option("--candidates", a->candidates, "Possible neighbours: all, knn:K (by index distance) or an edge-list CSV")
      ->capture_default_str();
  sub->add_flag("--symmetric", a->symmetric, "One weight per undirected edge, a_ij = a_ji");
  sub->add_option("--shared", a->shared, "Terms (comma-separated) with one coefficient per equation for all agents");
  sub->add_option("--truth", a->truth, "True graph (from,to,weight; directed) for precision, recall and weight errors");
  sub->add_option("--coupling", a->coupling,
                  "Inner coupling G (rows ';', entries ','), e.g. '0.5,0.2;0,0'; auto: LOGS/network.json")
      ->capture_default_str();
  sub->add_option("--library", a->library, "The agents' own library (as identify's)")->capture_default_str();
  sub->add_option("--inputs", a->inputs, "External input columns (default: e, e<digits> or u...)");
  sub->add_option("--sg-window", a->sg_window, "Savitzky-Golay window 2M+1 (1: none; auto: by GCV per agent)")->capture_default_str();
  sub->add_option("--sg-order", a->sg_order, "Savitzky-Golay order (auto: 3 with a given window)")->capture_default_str();
  sub->add_option("--threshold", a->threshold, "Algorithm 1's threshold on the agents' coefficients")->capture_default_str();
  sub->add_option("--coupling-threshold", a->coupling_threshold, "Algorithm 1's threshold on the graph's weights")->capture_default_str();
  sub->add_option("--max-sweeps", a->max_sweeps, "Threshold-and-refit sweeps")->capture_default_str();
  sub->add_option("--solver", a->solver, "spqr (SuiteSparseQR) or dense (Householder QR of the same system)")->capture_default_str();
  sub->add_option("--out", a->out, "Output folder: graph.csv, agent_<i>.json, network_metrics.json")->required();
  return [a] { return RunNetworkIdentify(*a); };
}

}  // namespace mfdc::cli
