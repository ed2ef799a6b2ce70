// mfdc simulate | identify | validate
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <unistd.h>

#include <cctype>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "cli/commands.h"
#include "cli/gnuplot.h"
#include "cli/options.h"
#include "core/csv_block_reader.h"
#include "core/csv_log.h"
#include "core/echo.h"
#include "core/error.h"
#include "core/parallel_for.h"
#include "core/scenario.h"
#include "core/sparse_model.h"
#include "solvers/experiment_logs.h"
#include "solvers/sindy.h"
#include "solvers/streaming_identify.h"

namespace mfdc::cli {

Command AddSimulateCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("simulate", "Simulate a scenario's agents and write one CSV log per agent");
  sub->footer("Example:\n  mfdc simulate --scenario data/tutorial/scenario.json --out logs");
  auto scenario = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  sub->add_option("--scenario", *scenario, "Scenario JSON file")->required();
  sub->add_option("--out", *out, "Output folder (one <agent>.csv per agent)")->required();
  return [=] {
    namespace fs = std::filesystem;
    const Scenario sc = Scenario::Load(*scenario);
    sc.RequireExpanded("simulate");
    const auto n = static_cast<std::int64_t>(sc.agents.size());
    // Every log goes to a staging folder inside --out first and moves out only when all agents
    // succeeded: a diverging agent leaves no logs behind (the names are safe file names, checked
    // by Scenario::FromJson, so nothing lands outside --out).
    const bool existed = fs::exists(*out);
    const fs::path staging = fs::path(*out) / fmt::format(".simulate.tmp.{}", ::getpid());
    std::vector<std::string> errors(static_cast<size_t>(n));
    parallel_for(0, n, [&](std::int64_t a) {
      try {
        const auto& agent = sc.agents[static_cast<size_t>(a)];
        const Eigen::MatrixXd log = SimulateAgent(sc, static_cast<int>(a));
        WriteCsvLog((staging / (agent.name + ".csv")).string(), AgentLogColumns(agent), log);
      } catch (const std::exception& e) {
        errors[static_cast<size_t>(a)] = e.what();
      }
    }, /*dynamic=*/true);
    std::int64_t failed = 0;
    const std::string* first = nullptr;
    for (const auto& e : errors) {
      if (e.empty()) continue;
      if (!first) first = &e;
      ++failed;
    }
    std::error_code ec;
    if (failed) {
      fs::remove_all(staging, ec);
      if (!existed) fs::remove(*out, ec);  // only if still empty
      // The scenario is named: a divergence comes from its dynamics (its A, its x0 or its inputs).
      const std::string where = first->rfind(*scenario, 0) == 0 ? std::string() : *scenario + ": ";
      throw NumericalError(fmt::format("{}{} ({} of {} agents failed; no logs written)", where, *first, failed, n));
    }
    for (const auto& agent : sc.agents) {
      fs::rename(staging / (agent.name + ".csv"), fs::path(*out) / (agent.name + ".csv"), ec);
      if (ec) {
        fs::remove_all(staging, ec);
        throw InputError(fmt::format("{}: cannot move {}.csv into place: {}", *out, agent.name, ec.message()));
      }
      fmt::print("{}/{}.csv: {} samples, h = {:g} s\n", *out, agent.name, sc.NumSamples(), sc.sample_time);
    }
    fs::remove_all(staging, ec);
    return 0;
  };
}

namespace {

void PrintIdentifySummary(const IdentifyOptions& options, const IdentifySummary& summary) {
  if (options.sg_window == 0 && !summary.sg_selection.message.empty()) fmt::print("# {}\n", summary.sg_selection.message);
  if (options.formulation == Formulation::kWeak) {
    fmt::print("# weak form: {} windows of {} samples ({:g} s), stride {}, test function order {}\n", summary.weak.windows,
               summary.weak.window, summary.weak.window_seconds, summary.weak.stride, summary.weak.test_order);
  }
  if (options.alpha_path >= 2 && summary.path.best >= 0) {
    const auto& best = summary.path.points[static_cast<size_t>(summary.path.best)];
    fmt::print("# alpha path: {} alphas from {:.4g}; least BIC at alpha {:.4g} ({} active terms)\n",
               summary.path.points.size(), summary.path.alpha_max, best.alpha, best.total_active);
  }
  if (options.use_ensemble) {
    fmt::print("# ensemble: {} replicates ({} failed), terms kept at inclusion >= {:g}\n", summary.ensemble.replicates_ok,
               summary.ensemble.replicates_failed, options.ensemble.inclusion_threshold);
  }
  if (options.refine) {
    const auto& r = summary.refinement;
    fmt::print("# trajectory refinement: {} ({} segments, {} iterations); trajectory rms [{:.4g}] -> [{:.4g}]; noise std "
               "{:.4g}{}{}\n",
               NameOf(r.status), r.segments, r.iterations, fmt::join(r.rms_before, ", "), fmt::join(r.rms_after, ", "),
               r.noise_std, r.pruned_terms.empty() ? "" : "; pruned ", fmt::join(r.pruned_terms, ", "));
    fmt::print("# trajectory refinement: {}-sample segments; output error {:.4g} (start) -> {:.4g}{}\n", r.segment_samples,
               r.output_error_start, r.output_error_refined, r.kept_start ? "; the start is kept" : "");
  }
}

}  // namespace

namespace {

// What identify's two ways of reading give besides the model: the roles and a note on how.
struct IdentifiedLog {
  IdentificationColumns columns;
  std::string how;
};

// Logs read a block at a time (core/csv_block_reader.h), for logs beyond the memory budget.
IdentifiedLog IdentifyStreamed(const IdentifyCliOptions& o, const StreamCliOptions& stream, const IdentifyOptions& options,
                               const std::vector<std::string>& log_paths, SparseModel* model, IdentifySummary* summary) {
  // The library refuses these on a log read in blocks too; here the message names what helps.
  const char* needs_memory = options.refine                                 ? "--refine trajectory"
                             : options.formulation == Formulation::kWeak ? "--formulation weak"
                             : options.use_ensemble                      ? "--ensemble"
                                                                         : nullptr;
  if (needs_memory != nullptr) {
    throw InputError(fmt::format("{}: {} needs the log in memory; drop --stream or raise --memory-budget above the "
                                 "log's size",
                                 log_paths.front(), needs_memory));
  }
  CsvBlockOptions blocks;
  blocks.block_bytes = static_cast<std::size_t>(stream.BlockSize());
  const LogSelection selection{o.States(), o.Inputs(), o.inputs.empty(), o.t_end};
  StreamingStats stats;
  CsvReadOptions csv = o.CsvOptions();
  csv.irregular_time = true;  // gaps cut the log in blocks too; jitter is refused there
  if (!IdentifyCsvLogStreaming(options, log_paths, csv, selection, blocks, model, summary, &stats)) {
    throw NumericalError(summary->message);
  }
  RecordStreamedTime(stats.logs, stats.stretches, stats.gaps, model);
  const std::string logs = stats.logs > 1 ? fmt::format("{} logs, ", stats.logs) : "";
  const std::string gaps = stats.gaps > 0 ? ", " + GapsPhrase(stats.gaps) : "";
  return {stats.columns, fmt::format(" (read in blocks: {}{} blocks, {} passes{})", logs, stats.blocks, stats.passes, gaps)};
}

// One or several logs of one agent in memory, with jitter and gaps (solvers/experiment_logs.h).
IdentifiedLog IdentifyInMemory(const IdentifyCliOptions& o, const IdentifyOptions& options,
                               const std::vector<std::string>& log_paths, SparseModel* model, IdentifySummary* summary) {
  CsvReadOptions csv = o.CsvOptions();
  csv.irregular_time = true;
  std::vector<Log> logs;
  for (const std::string& path : log_paths) logs.push_back(ReadCsvLog(path, csv));
  const Log& log = logs.front();
  if (o.time.empty() && log.names[static_cast<size_t>(log.time_index)] != "t") {
    fmt::print(stderr, "mfdc: note: {}: time column '{}', found by its name (--time NAME names another)\n", log.path,
               Echo(log.names[static_cast<size_t>(log.time_index)]));
  }
  const ExperimentData experiments =
      GatherExperimentLogs(logs, o.States(), o.Inputs(), o.inputs.empty(), o.t_end, options.jump_ratio);
  if (!Identify(options, experiments.data, model, summary)) throw NumericalError(summary->message);
  RecordExperiments(experiments, model);
  return {experiments.columns, ExperimentsNote(experiments)};
}

}  // namespace

Command AddIdentifyCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("identify", "Learn a sparse model from a log (SINDy with control)");
  sub->footer(
      "Examples:\n"
      "  mfdc identify logs/pump.csv --out models/pump.json\n"
      "  mfdc identify log.csv --states x,v --inputs force --library poly:1-3 --out model.json\n"
      "  mfdc identify noisy.csv --formulation weak --refine trajectory --out model.json");
  auto o = std::make_shared<IdentifyCliOptions>();
  auto stream = std::make_shared<StreamCliOptions>();
  auto log_paths = std::make_shared<std::vector<std::string>>();
  auto out = std::make_shared<std::string>();
  sub->add_option("log", *log_paths, "CSV log; several logs of one agent (experiments) are fitted as one model")
      ->required();
  AddIdentifyOptions(sub, o.get());
  AddStreamOptions(sub, stream.get());
  sub->add_option("--out", *out, "Model JSON to write")->required();
  return [=] {
    const auto t0 = std::chrono::steady_clock::now();
    const IdentifyOptions options = o->Resolve();
    const std::string& log_path = log_paths->front();
    const bool streaming = stream->ShouldStream(*log_paths);
    SparseModel model;
    IdentifySummary summary;
    const IdentifiedLog read = streaming ? IdentifyStreamed(*o, *stream, options, *log_paths, &model, &summary)
                                         : IdentifyInMemory(*o, options, *log_paths, &model, &summary);
    RecordRoles(read.columns, &model);
    if (o->t_end > 0) model.fit["t_end"] = o->t_end;  // validate marks where the training ends
    model.options["made_from"] = ModelProvenance(*o, *log_paths);
    model.Save(*out);
    fmt::print("{}", model.Equations());
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    PrintIdentifySummary(options, summary);
    PrintIdentifyNotes(log_path, read.columns, model);
    fmt::print("# {} samples, {} rows in {} segments ({} input jumps), {} active terms, {}; residual rms [{}]; "
               "{:.3f} s{} -> {}\n",
               summary.samples, summary.rows_used, summary.segments, summary.input_jumps, model.NumActiveTerms(),
               summary.message, fmt::join(summary.residual_rms, ", "), seconds, read.how, *out);
    return 0;
  };
}

namespace {
// Whether a file's first non-blank byte opens a JSON object (a model), false when unreadable.
bool StartsLikeJsonObject(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char c = 0;
  while (in.get(c) && std::isspace(static_cast<unsigned char>(c)) != 0) {
  }
  return in && c == '{';
}

// validate's model argument; a refusal says so when the two arguments look swapped.
SparseModel LoadModelArgument(const std::string& model_path, const std::string& log_path) {
  try {
    return SparseModel::Load(model_path);
  } catch (const InputError& e) {
    if (!StartsLikeJsonObject(model_path) && StartsLikeJsonObject(log_path)) {
      throw InputError(fmt::format("{}; the arguments look swapped: mfdc validate MODEL.json LOG.csv", e.what()));
    }
    throw;
  }
}
}  // namespace

namespace {

// validate's log as identify reads it: the model's time column unless `time` names another (a log
// naming it otherwise still finds it by the usual names), jitter resampled onto the step, each
// stretch between gaps its own; says so when the log is not uniform.
ExperimentData ReadValidationLog(const SparseModel& model, const std::string& log_path, const std::string& time) {
  CsvReadOptions csv;
  csv.time_column = time;
  csv.irregular_time = true;
  const auto roles = model.fit.find("roles");
  if (time.empty() && roles != model.fit.end() && roles->is_object()) {
    const auto t = roles->find("time");
    if (t != roles->end() && t->is_string()) csv.time_column = t->get<std::string>();
  }
  const Log log = [&] {
    if (!time.empty() || csv.time_column.empty()) return ReadCsvLog(log_path, csv);
    try {
      return ReadCsvLog(log_path, csv);
    } catch (const InputError&) {
      CsvReadOptions guess = csv;
      guess.time_column.clear();
      return ReadCsvLog(log_path, guess);
    }
  }();
  ExperimentData experiment = GatherExperimentLogs({log}, model.states(), model.inputs(), false);
  if (const std::string note = ExperimentsNote(experiment); !note.empty()) {
    fmt::print("{}{}: each stretch simulated from its first sample\n", Echo(log_path), note);
  }
  return experiment;
}

// validate --plot: measured against simulated states, their difference on a log scale, the
// inputs, and where the fit's data ended (identify --t-end) when the log goes on past it.
void PlotValidation(const std::string& plot, const SparseModel& model, const ExperimentData& experiment,
                    const Eigen::MatrixXd& sim, const std::string& title) {
  const IdentificationData& data = experiment.data;
  const Eigen::Index m = data.X.rows(), n = data.X.cols(), k = data.U.cols();
  const Eigen::Index stride = std::max<Eigen::Index>(1, m / 4000);
  const Eigen::Index rows = (m + stride - 1) / stride;
  // Columns: t, per state measured and learned, per input u, per state |measured - learned|.
  Eigen::MatrixXd d(rows, 1 + 3 * n + k);
  const Eigen::VectorXd& t = experiment.times;
  for (Eigen::Index r = 0; r < rows; ++r) {
    const Eigen::Index i = r * stride;
    d(r, 0) = t[i];
    for (Eigen::Index c = 0; c < n; ++c) {
      d(r, 1 + 2 * c) = data.X(i, c);
      d(r, 2 + 2 * c) = sim(i, c);
      d(r, 1 + 2 * n + k + c) = std::abs(data.X(i, c) - sim(i, c));
    }
    for (Eigen::Index c = 0; c < k; ++c) d(r, 1 + 2 * n + c) = data.U(i, c);
  }
  std::vector<PlotMarker> split;
  const auto t_end = model.fit.find("t_end");
  if (t_end != model.fit.end() && t_end->is_number() && t_end->get<double>() > t[0] && t_end->get<double>() < t[m - 1]) {
    split.push_back({t_end->get<double>(), "training | validation"});
  }
  std::vector<PlotPanel> panels;
  for (Eigen::Index c = 0; c < n; ++c) {
    const auto& name = data.states[static_cast<size_t>(c)];
    panels.push_back({name, name,
                      {{static_cast<int>(1 + 2 * c), "measured", "lines lw 2 lc rgb '#1f77b4'"},
                       {static_cast<int>(2 + 2 * c), "learned model", "lines lw 1 dt 2 lc rgb '#d62728'"}},
                      false, split, {}});
  }
  PlotPanel error{"|measured - learned|", "error of the learned model (log scale)", {}, true, split, {}};
  const char* colors[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"};
  for (Eigen::Index c = 0; c < n; ++c) {
    error.series.push_back({static_cast<int>(1 + 2 * n + k + c), data.states[static_cast<size_t>(c)],
                            fmt::format("lines lc rgb '{}'", colors[c % 5])});
  }
  panels.push_back(error);
  for (Eigen::Index c = 0; c < k; ++c) {
    const auto& name = data.inputs[static_cast<size_t>(c)];
    panels.push_back({name, name, {{static_cast<int>(1 + 2 * n + c), name, "lines lc rgb '#2ca02c'"}}, false, split, {}});
  }
  PlotPanels(plot, d, panels, static_cast<int>(panels.size()), 1, "t [s]", title, 1000, 300 * static_cast<int>(panels.size()));
  fmt::print("plot: {} and {}\n", plot, SvgBeside(plot));
}

}  // namespace

Command AddValidateCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("validate", "Simulate a learned model under a log's input and compare");
  sub->footer("Example:\n  mfdc validate models/pump.json logs/pump.csv --plot pump.png");
  auto model_path = std::make_shared<std::string>();
  auto log_path = std::make_shared<std::string>();
  auto plot = std::make_shared<std::string>();
  auto time = std::make_shared<std::string>();
  sub->add_option("model", *model_path, "Model JSON")->required();
  sub->add_option("log", *log_path, "CSV log")->required();
  sub->add_option("--time", *time, "Name of the time column (default: t, time or timestamp, in any case)");
  sub->add_option("--plot", *plot, "Write a PNG, and an SVG beside it, of measured vs simulated states, their error, and the input");
  return [=] {
    const SparseModel model = LoadModelArgument(*model_path, *log_path);
    if (model.kind() != SparseModel::Kind::kDynamics) {
      throw InputError(fmt::format("{}: a feedback-law model has no dynamics to validate", *model_path));
    }
    const ExperimentData experiment = ReadValidationLog(model, *log_path, *time);
    const IdentificationData& data = experiment.data;
    Eigen::MatrixXd sim;
    const Eigen::VectorXd rmse = SimulationRmse(model, data, &sim);
    for (size_t k = 0; k < data.states.size(); ++k) {
      fmt::print("{}: rmse {:.6g} (rms of the signal {:.6g})\n", data.states[k], rmse[static_cast<Eigen::Index>(k)],
                 std::sqrt(data.X.col(static_cast<Eigen::Index>(k)).squaredNorm() / static_cast<double>(data.X.rows())));
    }
    if (!rmse.allFinite()) throw NumericalError(fmt::format("{}: the learned model diverges on this input", *model_path));
    if (!plot->empty()) PlotValidation(*plot, model, experiment, sim, fmt::format("{} on {}", *model_path, *log_path));
    return 0;
  };
}

}  // namespace mfdc::cli
