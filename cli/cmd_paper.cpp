// mfdc paper: the paper's case study end to end. Simulates the three oscillators (20)-(22),
// identifies each from its training half (eq. 23 library, Algorithm 1), prints Table I as
// truth | paper | mfdc, validates every model on the whole 0-50 s (the second half under a
// sinusoid no model saw), and draws Fig. 1.
#include <fmt/format.h>

#include <chrono>
#include <filesystem>
#include <map>

#include "cli/commands.h"
#include "cli/control_run.h"
#include "cli/gnuplot.h"
#include "cli/options.h"
#include "core/atomic_file.h"
#include "core/csv_log.h"
#include "core/error.h"
#include "core/parallel_for.h"
#include "core/progress.h"
#include "core/scenario.h"
#include "graphs/graph_generators.h"
#include "solvers/sindy.h"

#ifndef MFDC_DATA_DIR
#define MFDC_DATA_DIR "data"
#endif

namespace mfdc::cli {

namespace {

struct PaperAgentResult {
  Eigen::MatrixXd log;  // t, x..., u...
  SparseModel model;
  IdentifySummary summary;
  Eigen::MatrixXd simulated;
  double rmse_train = 0, rmse_validation = 0;
  std::string error;
};

// Paper values by (oscillator, equation, term); absent entries are zero.
std::map<std::string, double> ReadPaperTable(const std::string& path) {
  // The table has string columns, so it is parsed here rather than as a numeric log.
  const std::string text = ReadWholeFile(path);
  std::map<std::string, double> table;
  size_t pos = 0;
  int line = 0;
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string row = text.substr(pos, end - pos);
    pos = end + 1;
    ++line;
    if (!row.empty() && row.back() == '\r') row.pop_back();
    if (line == 1 || row.empty()) continue;
    std::vector<std::string> f;
    size_t p = 0;
    while (true) {
      const size_t c = row.find(',', p);
      f.push_back(row.substr(p, c == std::string::npos ? std::string::npos : c - p));
      if (c == std::string::npos) break;
      p = c + 1;
    }
    if (f.size() != 4) throw InputError(fmt::format("{}:{}: expected 4 fields oscillator,equation,term,paper", path, line));
    try {
      table[f[0] + "|" + f[1] + "|" + f[2]] = std::stod(f[3]);
    } catch (const std::exception&) {
      throw InputError(fmt::format("{}:{}:{}: expected a number, found '{}'", path, line, f[0].size() + f[1].size() + f[2].size() + 4, f[3]));
    }
  }
  return table;
}

// Simulates each oscillator of the scenario, identifies it from its training part (0 - t_train)
// and simulates the model over the whole log; writes OUT/models (and OUT/logs unless no_logs).
// The first failure is thrown once every oscillator is done.
std::vector<PaperAgentResult> IdentifyOscillators(const Scenario& sc, const IdentifyOptions& options, double t_train,
                                                  const std::string& out, bool no_logs) {
  namespace fs = std::filesystem;
  const auto na = static_cast<std::int64_t>(sc.agents.size());
  std::vector<PaperAgentResult> results(static_cast<size_t>(na));
  ProgressCounter identified("identifying and validating the oscillators", na);
  parallel_for(0, na, [&](std::int64_t a) {
    auto& r = results[static_cast<size_t>(a)];
    const auto& agent = sc.agents[static_cast<size_t>(a)];
    try {
      r.log = SimulateAgent(sc, static_cast<int>(a));
      if (!no_logs) WriteCsvLog((fs::path(out) / "logs" / (agent.name + ".csv")).string(), AgentLogColumns(agent), r.log);
      const Eigen::Index n = agent.dynamics.num_states(), k = agent.dynamics.num_inputs();
      const Eigen::Index m_train = std::min<Eigen::Index>(r.log.rows(), std::llround(t_train / sc.sample_time) + 1);
      IdentificationData train{agent.name, sc.sample_time, r.log.block(0, 1, m_train, n), r.log.block(0, 1 + n, m_train, k),
                               agent.states, agent.inputs};
      if (!Identify(options, train, &r.model, &r.summary)) throw NumericalError(r.summary.message);
      r.model.Save((fs::path(out) / "models" / (agent.name + ".json")).string());
      IdentificationData all{agent.name, sc.sample_time, r.log.middleCols(1, n), r.log.middleCols(1 + n, k), agent.states,
                             agent.inputs};
      const Eigen::VectorXd rmse = SimulationRmse(r.model, all, &r.simulated);
      if (!rmse.allFinite()) throw NumericalError(fmt::format("{}: the learned model diverges on validation", agent.name));
      const Eigen::MatrixXd err = r.simulated - all.X;
      r.rmse_train = std::sqrt(err.topRows(m_train).squaredNorm() / static_cast<double>(m_train * n));
      r.rmse_validation = std::sqrt(err.bottomRows(err.rows() - m_train).squaredNorm() /
                                    static_cast<double>(std::max<Eigen::Index>(1, (err.rows() - m_train) * n)));
    } catch (const std::exception& e) {
      r.error = e.what();
    }
    identified.Done();
  }, /*dynamic=*/true);
  for (const auto& r : results)
    if (!r.error.empty()) throw NumericalError(r.error);
  return results;
}

// Table I: every coefficient of every equation over the library, truth | paper | mfdc, on
// stdout (the non-zero ones) and in OUT/table1.csv (all). Returns the number of entries whose
// zero pattern differs from the truth's.
int WriteTableI(const Scenario& sc, const std::vector<PaperAgentResult>& results, const std::map<std::string, double>& paper,
                const IdentifyOptions& options, double t_train, const std::string& out) {
  std::string csv = "oscillator,equation,term,truth,paper,mfdc,paper_error,mfdc_error\n";
  double worst_paper = 0, worst_mfdc = 0;
  int pattern_mismatch = 0, entries = 0;
  fmt::print("Table I: identified coefficients (library eq. (23), {} terms; threshold {}; training 0-{:g} s)\n",
             results[0].model.library().size(),
             options.stlsq.threshold_path >= 2 ? fmt::format("auto, a path of {}", options.stlsq.threshold_path)
                                               : fmt::format("{:g}", options.stlsq.threshold),
             t_train);
  fmt::print("{:<6} {:<8} {:<6} {:>8} {:>9} {:>9} {:>22} {:>9}\n", "agent", "equation", "term", "truth", "paper", "|error|",
             "mfdc", "|error|");
  for (size_t a = 0; a < results.size(); ++a) {
    const auto& agent = sc.agents[a];
    const auto& model = results[a].model;
    const nlohmann::json truth = agent.dynamics.TrueCoefficients(agent.states, agent.inputs);
    for (const auto& eq : agent.states) {
      for (const auto& term : model.library().Names()) {
        const double t = truth[eq].value(term, 0.0);
        const auto it = paper.find(agent.name + "|" + eq + "|" + term);
        const double p = it == paper.end() ? 0.0 : it->second;
        const double m = model.Coefficient(eq, term);
        ++entries;
        if ((t != 0.0) != (m != 0.0)) ++pattern_mismatch;
        worst_paper = std::max(worst_paper, std::abs(p - t));
        worst_mfdc = std::max(worst_mfdc, std::abs(m - t));
        csv += fmt::format("{},{},{},{:.17g},{:.17g},{:.17g},{:.3e},{:.3e}\n", agent.name, eq, term, t, p, m, std::abs(p - t),
                           std::abs(m - t));
        if (t != 0.0 || p != 0.0 || m != 0.0) {
          fmt::print("{:<6} d{:<6} {:<6} {:>8.4g} {:>9.4g} {:>9.2e} {:>22.15g} {:>9.2e}\n", agent.name, eq + "/dt", term, t, p,
                     std::abs(p - t), m, std::abs(m - t));
        }
      }
    }
  }
  fmt::print("all other terms: zero in truth, paper and mfdc{}\n",
             pattern_mismatch ? fmt::format(" except {} mismatches in mfdc's pattern", pattern_mismatch) : "");
  fmt::print("max |error| over all {} coefficients: paper {:.3g}, mfdc {:.3g}; sparsity pattern {}\n", entries,
             worst_paper, worst_mfdc, pattern_mismatch ? "DIFFERS" : "exact");
  WriteFileAtomically((std::filesystem::path(out) / "table1.csv").string(), csv);
  return pattern_mismatch;
}

void PrintValidation(const Scenario& sc, const std::vector<PaperAgentResult>& results, double t_train) {
  fmt::print("\nValidation (learned model simulated from x(0) under the logged input):\n");
  for (size_t a = 0; a < results.size(); ++a) {
    const auto& r = results[a];
    fmt::print("{:<6} rms error: training 0-{:g} s {:.3e}, validation {:g}-{:g} s (sinusoid) {:.3e}; identify {:.3f} s "
               "(smoothing {:.3f}, library+QR {:.3f}, STLSQ {:.4f})\n",
               sc.agents[a].name, t_train, r.rmse_train, t_train, sc.duration, r.rmse_validation,
               r.summary.seconds_smoothing + r.summary.seconds_library + r.summary.seconds_regression,
               r.summary.seconds_smoothing, r.summary.seconds_library, r.summary.seconds_regression);
  }
}

// Fig. 1's data, thinned to about 5,000 rows: t, then per oscillator x1 true, x1 learned, x2
// true, x2 learned, u, |x1 error|, |x2 error|.
Eigen::MatrixXd Fig1Data(const std::vector<PaperAgentResult>& results) {
  const auto na = static_cast<Eigen::Index>(results.size());
  const Eigen::Index m = results[0].log.rows();
  const Eigen::Index stride = std::max<Eigen::Index>(1, m / 5000);
  const Eigen::Index rows = (m + stride - 1) / stride;
  Eigen::MatrixXd d(rows, 1 + 7 * na);
  for (Eigen::Index r = 0; r < rows; ++r) {
    const Eigen::Index i = r * stride;
    d(r, 0) = results[0].log(i, 0);
    for (Eigen::Index a = 0; a < na; ++a) {
      const auto& res = results[static_cast<size_t>(a)];
      d(r, 1 + 7 * a) = res.log(i, 1);
      d(r, 2 + 7 * a) = res.simulated(i, 0);
      d(r, 3 + 7 * a) = res.log(i, 2);
      d(r, 4 + 7 * a) = res.simulated(i, 1);
      d(r, 5 + 7 * a) = res.log(i, 3);
      d(r, 6 + 7 * a) = std::abs(res.log(i, 1) - res.simulated(i, 0));
      d(r, 7 + 7 * a) = std::abs(res.log(i, 2) - res.simulated(i, 1));
    }
  }
  return d;
}

// Fig. 1: x1, x2 and u over the whole run, true vs learned, one column per oscillator. The
// learned curve lies on the true one (errors near 1e-9), so the error has its own row, on a log
// scale; every panel marks where the training data end. Returns the figure's path.
std::string DrawFig1(const Scenario& sc, const std::vector<PaperAgentResult>& results, double t_train, const std::string& out) {
  const auto na = static_cast<std::int64_t>(results.size());
  std::vector<PlotPanel> panels;
  const char* names[] = {"x_1", "x_2"};
  const std::vector<PlotMarker> split = {{t_train, "training | validation"}};
  for (int row = 0; row < 4; ++row) {
    for (std::int64_t a = 0; a < na; ++a) {
      const std::string agent = sc.agents[static_cast<size_t>(a)].name;
      const int base = static_cast<int>(7 * a);
      if (row < 2) {
        panels.push_back({names[row], fmt::format("{}: {}", agent, names[row]),
                          {{base + 1 + 2 * row, "true", "lines lw 2 lc rgb '#1f77b4'"},
                           {base + 2 + 2 * row, "learned", "lines lw 1 dt 2 lc rgb '#d62728'"}},
                          false, split, {}});
      } else if (row == 2) {
        panels.push_back({"|learned - true|", fmt::format("{}: error of the learned model", agent),
                          {{base + 6, "x_1", "lines lc rgb '#1f77b4'"}, {base + 7, "x_2", "lines lc rgb '#d62728'"}},
                          true, split, {}});
      } else {
        panels.push_back({"u", fmt::format("{}: input u", agent), {{base + 5, "u", "lines lc rgb '#2ca02c'"}}, false, split, {}});
      }
    }
  }
  const std::string fig = (std::filesystem::path(out) / "fig1.png").string();
  PlotPanels(fig, Fig1Data(results), panels, 4, static_cast<int>(na), "t [s]",
             fmt::format("Fig. 1: true vs learned; training 0-{:g} s (random input), validation {:g}-{:g} s (sinusoid)", t_train,
                         t_train, sc.duration),
             1500, 1200);
  return fig;
}

// Fig. 3 (Section IV): open loop, consensus (14) and tracking (19) with oscillator 1 as the
// leader's neighbour and x_0 = 1, each on the true dynamics (a) and the learned ones (b).
// Graph: the complete graph on the three oscillators. Tracking uses feedforward from the
// learned models (zero offset); the proportional-only offset is reported beside it.
struct Fig3Case {
  const char* title;
  Protocol protocol;
  bool feedforward, integral;
};
constexpr double kFig3Reference = 1.0;  // x_0
constexpr Fig3Case kFig3Cases[] = {{"open loop", Protocol::kNone, false, false},
                                   {"consensus (14)", Protocol::kConsensus, false, false},
                                   {"tracking (19), x_0 = 1, feedforward", Protocol::kTracking, true, false},
                                   {"tracking (19), proportional only", Protocol::kTracking, false, false},
                                   {"tracking (19), integral action", Protocol::kTracking, false, true}};

std::vector<ControlRunResult> RunFig3(const Scenario& sc, const std::vector<PaperAgentResult>& results, double t_control) {
  std::vector<SparseModel> learned;
  for (const auto& r : results) learned.push_back(r.model);
  const Graph graph = CompleteGraph(static_cast<Eigen::Index>(results.size()));
  std::vector<ControlRunResult> runs;
  fmt::print("\nFig. 3: complete graph on {} oscillators, Riccati design (Q = I, R = 1, c = 1/(2 lambda)), osc1 pinned, "
             "x_0 = 1, {:g} s\n", results.size(), t_control);
  for (const auto& c : kFig3Cases) {
    BeginProgressStage(fmt::format("Fig. 3: {}", c.title));
    ControlRunOptions co;
    co.protocol.protocol = c.protocol;
    co.protocol.feedforward = c.feedforward;
    co.protocol.integral = c.integral;
    co.protocol.leaders = {0};
    co.protocol.reference = kFig3Reference;
    co.simulation.t_end = t_control;
    co.simulation.step = 1e-3;
    co.simulation.record_every = 20;
    runs.push_back(RunControl(co, sc, graph, learned));
    const auto& r = runs.back();
    if (!r.ok()) throw NumericalError(fmt::format("Fig. 3, {}: {}", c.title, r.Problem()));
    fmt::print("{:<38} decay rate {:.4f} (eigenvalues) {:.4f} (fit); disagreement ratio {:.2e}; ", c.title,
               r.verify_true.decay_rate, r.metrics_true.decay_rate_fit, r.metrics_true.disagreement_ratio);
    if (c.protocol == Protocol::kTracking) {
      fmt::print("tracking error {:.2e}, offset {:.2e}; ", r.metrics_true.tracking_error, r.metrics_true.offset);
    }
    fmt::print("learned vs true max |dx| {:.1e}\n", r.learned_vs_true_max_abs);
  }
  return runs;
}

// Fig. 3's first three cases, true (a) and learned (b) side by side. Returns the figure's path.
std::string DrawFig3(const Scenario& sc, const std::vector<ControlRunResult>& runs, const std::string& out) {
  const auto na = static_cast<std::int64_t>(sc.agents.size());
  const Eigen::Index rows3 = runs[0].true_run.t.size();
  Eigen::MatrixXd d3(rows3, 1 + 3 * 2 * na);
  d3.col(0) = runs[0].true_run.t;
  std::vector<PlotPanel> panels3;
  const char* colors[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"};
  for (int row = 0; row < 3; ++row) {
    for (int side = 0; side < 2; ++side) {
      PlotPanel panel{"x_1",
                      fmt::format("({}) {}: {}", side == 0 ? "a" : "b", side == 0 ? "true dynamics" : "learned dynamics",
                                  kFig3Cases[row].title),
                      {}, false, {}, {}};
      const auto& tr = side == 0 ? runs[static_cast<size_t>(row)].true_run : runs[static_cast<size_t>(row)].learned_run;
      for (std::int64_t a = 0; a < na; ++a) {
        const int col = static_cast<int>(1 + (row * 2 + side) * na + a);
        d3.col(col) = tr.x.col(2 * a);
        panel.series.push_back({col, sc.agents[static_cast<size_t>(a)].name, fmt::format("lines lw 2 lc rgb '{}'", colors[a % 5])});
      }
      if (kFig3Cases[row].protocol == Protocol::kTracking) {
        panel.y_markers.push_back({kFig3Reference, fmt::format("reference x_0 = {:g}", kFig3Reference)});
      }
      panels3.push_back(panel);
    }
  }
  const std::string fig3 = (std::filesystem::path(out) / "fig3.png").string();
  PlotPanels(fig3, d3, panels3, 3, 2, "t [s]",
             "Fig. 3: distributed control designed on the learned models, applied to the true (a) and learned (b) dynamics",
             1400, 1000);
  return fig3;
}

}  // namespace

Command AddPaperCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("paper", "Reproduce the paper's case study: Table I and Fig. 1");
  sub->footer("Examples:\n  mfdc paper\n  mfdc paper --out out/paper --no-logs");
  auto out = std::make_shared<std::string>("out/paper");
  auto scenario = std::make_shared<std::string>(std::string(MFDC_DATA_DIR) + "/paper/scenario.json");
  auto table = std::make_shared<std::string>(std::string(MFDC_DATA_DIR) + "/paper/table1.csv");
  auto o = std::make_shared<IdentifyCliOptions>();
  auto no_logs = std::make_shared<bool>(false);
  auto t_control = std::make_shared<double>(40.0);
  auto noise = std::make_shared<double>(-1.0);
  sub->add_option("--out", *out, "Output folder")->capture_default_str();
  sub->add_option("--scenario", *scenario, "Scenario of the case study")->capture_default_str();
  sub->add_option("--table", *table, "The paper's Table I as named coefficients")->capture_default_str();
  sub->add_flag("--no-logs", *no_logs, "Do not write the simulated logs to OUT/logs");
  sub->add_option("--t-control", *t_control, "Simulated time of the Fig. 3 runs [s]")->capture_default_str();
  sub->add_option("--noise", *noise, "Measurement noise std on the logged states (overrides the scenario)");
  AddIdentifyOptions(sub, o.get());
  return [=] {
    const auto t0 = std::chrono::steady_clock::now();
    Scenario sc = Scenario::Load(*scenario);
    sc.RequireExpanded("paper");
    if (*noise >= 0) sc.noise_std = *noise;
    const auto paper = ReadPaperTable(*table);
    const IdentifyOptions options = o->Resolve();
    const double t_train = o->t_end > 0 ? o->t_end : (sc.identification_t_end > 0 ? sc.identification_t_end : sc.duration);
    const std::vector<PaperAgentResult> results = IdentifyOscillators(sc, options, t_train, *out, *no_logs);
    const int pattern_mismatch = WriteTableI(sc, results, paper, options, t_train, *out);
    PrintValidation(sc, results, t_train);
    const std::string fig = DrawFig1(sc, results, t_train, *out);
    const std::string fig3 = DrawFig3(sc, RunFig3(sc, results, *t_control), *out);
    fmt::print("\nwrote {}/table1.csv, {}, {} (and SVGs beside them), models in {}/models{}; {:.2f} s\n", *out, fig, fig3, *out,
               *no_logs ? "" : fmt::format(", logs in {}/logs", *out), SecondsSince(t0));
    return pattern_mismatch ? 1 : 0;
  };
}

}  // namespace mfdc::cli
