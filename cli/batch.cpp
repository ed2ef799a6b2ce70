#include "cli/batch.h"

#include <fmt/format.h>
#include <fnmatch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <mutex>
#include <new>

#include "cli/option_names.h"
#include "core/atomic_file.h"
#include "core/csv_log.h"
#include "core/echo.h"
#include "core/error.h"
#include "core/progress.h"
#include "core/sparse_model.h"
#include "solvers/experiment_logs.h"
#include "solvers/sindy.h"

namespace mfdc::cli {

namespace fs = std::filesystem;

namespace {

// Sets the thread count for the batch's lifetime and restores the previous one, also on a throw.
class ScopedThreadCount {
 public:
  explicit ScopedThreadCount(int n) : saved_(ThreadCount()) { SetThreadCount(n); }
  ~ScopedThreadCount() { SetThreadCount(saved_); }
  ScopedThreadCount(const ScopedThreadCount&) = delete;
  ScopedThreadCount& operator=(const ScopedThreadCount&) = delete;

 private:
  int saved_;
};

double MaxOrNone(const Eigen::Ref<const Eigen::VectorXd>& v) {
  return v.size() > 0 && v.allFinite() ? v.maxCoeff() : BatchLogResult::kNone;
}

// The model of a log is current when it loads and records being made from this log, unchanged,
// with these options (ModelProvenance); anything else means the log is identified again, and
// *why says why.
bool LoadCurrentModel(const std::string& model_path, const nlohmann::json& provenance, SparseModel* model, std::string* why) {
  std::error_code ec;
  if (!fs::exists(model_path, ec)) return false;
  try {
    *model = SparseModel::Load(model_path);
  } catch (const std::exception&) {
    *why = "redone: the model on disk did not load";
    return false;
  }
  const auto it = model->options.find("made_from");
  if (it == model->options.end() || !it->is_object()) {
    *why = "redone: the model records no options";
  } else if (const auto program = it->find("program"); program == it->end() || *program != provenance["program"]) {
    *why = fmt::format("redone: made by {}, not by this {}",
                       program != it->end() && program->is_string() ? Echo(program->get<std::string>()) : "an older mfdc",
                       provenance["program"].get<std::string>());
  } else if (const auto digest = it->find("options_digest"); digest == it->end() || *digest != provenance["options_digest"]) {
    *why = "redone: the options changed";
  } else if (*it != provenance) {
    *why = "redone: the log changed";
  } else {
    return true;
  }
  return false;
}

double FitResidual(const SparseModel& model) {
  const auto it = model.fit.find("residual_rms");
  if (it == model.fit.end() || !it->is_array() || it->empty()) return BatchLogResult::kNone;
  double worst = 0;
  for (const auto& r : *it) {
    if (!r.is_number()) return BatchLogResult::kNone;
    worst = std::max(worst, r.get<double>());
  }
  return worst;
}

struct ResolvedBatch {
  IdentifyOptions identify;
  CsvReadOptions csv;
  std::vector<std::string> states, inputs;
  bool default_inputs = true;
  double t_end = 0;
  bool force = false;
  const IdentifyCliOptions* cli = nullptr;  // what the models record (ModelProvenance)
};

// The logs of one agent: the file itself, or a folder's *.csv files (its experiments), by name.
std::vector<std::string> AgentLogs(const std::string& item) {
  std::error_code ec;
  if (!fs::is_directory(item, ec)) return {item};
  std::vector<std::string> logs;
  for (fs::directory_iterator it(item, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code type_ec;
    if (!it->is_regular_file(type_ec)) continue;
    const std::string name = it->path().filename().string();
    if (::fnmatch("*.csv", name.c_str(), FNM_PERIOD) == 0) logs.push_back(it->path().string());
  }
  if (ec) throw InputError(fmt::format("{}: cannot list the agent's folder: {}", item, ec.message()));
  if (logs.empty()) throw InputError(fmt::format("{}: no *.csv log in the agent's folder", item));
  std::sort(logs.begin(), logs.end());
  return logs;
}

// One log, as `mfdc identify` does it (cli/cmd_identify.cpp), plus the self-validation. The model
// is saved last, so a log that fails anywhere leaves no new model.
void RunOne(const ResolvedBatch& b, BatchLogResult* r) {
  SparseModel existing;
  const std::vector<std::string> paths = AgentLogs(r->log);
  const nlohmann::json provenance = ModelProvenance(*b.cli, paths);
  std::string why;
  if (!b.force && LoadCurrentModel(r->model, provenance, &existing, &why)) {
    r->status = BatchStatus::kSkipped;
    r->message = "the model records this log and these options";
    r->active_terms = existing.NumActiveTerms();
    r->residual = FitResidual(existing);
    return;
  }
  CsvReadOptions csv = b.csv;
  csv.irregular_time = true;
  std::vector<Log> logs;
  for (const std::string& path : paths) logs.push_back(ReadCsvLog(path, csv));
  const ExperimentData experiments =
      GatherExperimentLogs(logs, b.states, b.inputs, b.default_inputs, b.t_end, b.identify.jump_ratio);
  const IdentificationData& data = experiments.data;
  SparseModel model;
  IdentifySummary summary;
  if (!Identify(b.identify, data, &model, &summary)) throw NumericalError(summary.message);
  RecordExperiments(experiments, &model);
  double validation = BatchLogResult::kNone;
  if (model.kind() == SparseModel::Kind::kDynamics) {
    // As `mfdc validate MODEL LOG`: the whole log, including what --t-end left out of the fit.
    const Eigen::VectorXd rmse = b.t_end > 0 ? SimulationRmse(model, GatherExperimentLogs(logs, model.states(), model.inputs(), false, 0, b.identify.jump_ratio).data)
                                             : SimulationRmse(model, data);
    validation = MaxOrNone(rmse);
    if (!rmse.allFinite()) {
      // A model its own log cannot be simulated with is doubtful, whatever its residual says.
      nlohmann::json& all = model.fit["warnings"];
      if (!all.is_array()) all = nlohmann::json::array();
      all.push_back("the model diverges when simulated from its log's first state under the log's input");
    }
  }
  RecordRoles(experiments.columns, &model);
  if (b.t_end > 0) model.fit["t_end"] = b.t_end;  // validate marks where the training ends
  model.options["made_from"] = provenance;
  model.Save(r->model);
  const std::vector<std::string> warnings = ModelWarnings(model);
  r->status = warnings.empty() ? BatchStatus::kOk : BatchStatus::kWarning;
  r->message = b.force ? std::string("redone: --force") : why;
  if (!warnings.empty()) {
    std::string joined;
    for (const auto& w : warnings) joined += (joined.empty() ? "" : "; ") + w;
    r->message = Echo(r->message.empty() ? joined : r->message + "; " + joined, kMaxMessageBytes);
  }
  r->active_terms = model.NumActiveTerms();
  r->residual = MaxOrNone(summary.residual_rms);
  r->validation_error = validation;
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
  std::string q = "\"";
  for (const char c : s) {
    if (c == '"') q += '"';
    q += c;
  }
  return q + '"';
}

std::string CsvNumber(double v) { return std::isfinite(v) ? fmt::format("{}", v) : std::string(); }

}  // namespace

bool BatchOptions::IsValid(std::string* error) const {
  if (jobs < 1) return Refuse(error, fmt::format("--jobs {}: expected the number of logs identified at once, >= 1", jobs));
  if (out_dir.empty()) return Refuse(error, "--out: expected the folder for the models, got an empty name");
  return true;
}

std::vector<std::string> ListBatchLogs(const std::string& dir, const std::string& glob, const std::string& exclude) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError(fmt::format("{}: not a folder", dir));
  std::vector<fs::path> found;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code type_ec;
    const std::string name = it->path().filename().string();
    if (it->is_directory(type_ec)) {
      // A subfolder is one agent, its *.csv files its experiments; hidden folders, and the one
      // the summary goes to, are not.
      std::error_code same_ec;
      if (name.empty() || name[0] == '.') continue;
      if (!exclude.empty() && fs::equivalent(it->path(), fs::path(exclude).parent_path(), same_ec)) continue;
      bool has_log = false;
      std::error_code sub_ec;
      for (fs::directory_iterator sub(it->path(), sub_ec), sub_end; !sub_ec && sub != sub_end && !has_log;
           sub.increment(sub_ec)) {
        has_log = ::fnmatch("*.csv", sub->path().filename().string().c_str(), FNM_PERIOD) == 0;
      }
      if (has_log) found.push_back(it->path());
      continue;
    }
    if (!it->is_regular_file(type_ec)) continue;
    // FNM_PERIOD: like the shell, `*` does not pick up hidden files (such as editors' backups).
    if (::fnmatch(glob.c_str(), name.c_str(), FNM_PERIOD) != 0) continue;
    std::error_code same_ec;
    if (!exclude.empty() && fs::equivalent(it->path(), exclude, same_ec)) continue;
    found.push_back(it->path());
  }
  if (ec) throw InputError(fmt::format("{}: cannot list the folder: {}", dir, ec.message()));
  if (found.empty()) throw InputError(fmt::format("{}: no file matches --glob '{}'", dir, glob));
  std::sort(found.begin(), found.end(), [](const fs::path& a, const fs::path& b) { return a.filename() < b.filename(); });
  std::vector<std::string> logs;
  logs.reserve(found.size());
  for (const auto& p : found) logs.push_back(p.string());
  return logs;
}

std::string BatchModelPath(const std::string& out_dir, const std::string& log) {
  std::error_code ec;
  // An agent's folder of experiments is named after the agent, dots and all.
  const fs::path name = fs::is_directory(log, ec) ? fs::path(log).filename() : fs::path(log).stem();
  return (fs::path(out_dir) / name).string() + ".json";
}

void CheckBatch(const std::vector<std::string>& logs, const BatchOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  static_cast<void>(options.identify.Resolve());
  std::map<std::string, size_t> by_model;
  for (size_t i = 0; i < logs.size(); ++i) {
    const auto [it, inserted] = by_model.emplace(BatchModelPath(options.out_dir, logs[i]), i);
    if (!inserted) {
      throw InputError(fmt::format("{} and {} would both write the model {}: rename one of them", logs[it->second],
                                   logs[i], it->first));
    }
  }
}

std::vector<BatchLogResult> RunBatch(const std::vector<std::string>& logs, const BatchOptions& options,
                                     const BatchProgress& progress) {
  CheckBatch(logs, options);
  ResolvedBatch b;
  b.identify = options.identify.Resolve();
  b.csv = options.identify.CsvOptions();
  b.states = options.identify.States();
  b.inputs = options.identify.Inputs();
  b.default_inputs = options.identify.inputs.empty();
  b.t_end = options.identify.t_end;
  b.force = options.force;
  b.cli = &options.identify;

  std::vector<BatchLogResult> results(logs.size());
  for (size_t i = 0; i < logs.size(); ++i) {
    results[i].log = logs[i];
    results[i].model = BatchModelPath(options.out_dir, logs[i]);
  }

  // A batch killed between writing a model's temporary and renaming it leaves the temporary;
  // the next run over the folder removes it (only those whose writer no longer runs).
  std::vector<std::string> models;
  models.reserve(results.size());
  for (const auto& r : results) models.push_back(r.model);
  RemoveStaleTemporaries(models);

  std::mutex progress_mutex;
  size_t done = 0;
  const ScopedThreadCount threads(options.jobs);
  BeginProgressStage("identifying the logs");
  parallel_for(0, static_cast<std::int64_t>(logs.size()), [&](std::int64_t i) {
    BatchLogResult& r = results[static_cast<size_t>(i)];
    const auto t0 = std::chrono::steady_clock::now();
    try {
      RunOne(b, &r);
    } catch (const std::exception& e) {
      r.status = BatchStatus::kFailed;
      // One printable line for the display and summary.csv, whatever the log held.
      r.message = dynamic_cast<const std::bad_alloc*>(&e) ? "out of memory" : Echo(InCommandLineTerms(e.what()), kMaxMessageBytes);
      // Every library error names its file already; anything else (e.g. out of memory) gets it here.
      if (r.message.find(r.log) == std::string::npos) r.message = fmt::format("{}: {}", r.log, r.message);
      r.active_terms = -1;
      r.residual = r.validation_error = BatchLogResult::kNone;
    }
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::lock_guard<std::mutex> lock(progress_mutex);
    ++done;
    ReportProgress(static_cast<double>(done) / static_cast<double>(logs.size()));
    if (progress) {
      try {
        progress(r, done, logs.size());
      } catch (...) {
        // A failing progress display must not take the batch down (nor escape parallel_for).
      }
    }
  }, /*dynamic=*/true);
  return results;
}

std::string BatchSummaryCsv(const std::vector<BatchLogResult>& results) {
  std::string csv = "log,status,active_terms,residual,validation_error,seconds,message\n";
  for (const auto& r : results) {
    csv += fmt::format("{},{},{},{},{},{:.3f},{}\n", CsvField(r.log), NameOf(r.status),
                       r.active_terms >= 0 ? std::to_string(r.active_terms) : std::string(), CsvNumber(r.residual),
                       CsvNumber(r.validation_error), r.seconds, CsvField(r.message));
  }
  return csv;
}

}  // namespace mfdc::cli
