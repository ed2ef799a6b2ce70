#include "cli/options.h"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <stdexcept>
#include <string_view>
#include <utility>

#include "cli/option_names.h"
#include "core/echo.h"
#include "core/error.h"
#include "mfdc_build_info.h"

namespace mfdc::cli {

double PeakResidentMib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;
}

namespace {
// FNV-1a (64 bits) of `text`, continuing from `h`.
std::uint64_t Fnv1a(std::string_view text, std::uint64_t h = 0xcbf29ce484222325ULL) {
  for (const unsigned char c : text) h = (h ^ c) * 0x100000001b3ULL;
  return h;
}

// A log's size in bytes and modification time in ns, -1 each when it cannot be read.
std::pair<std::int64_t, std::int64_t> LogStamp(const std::string& log) {
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(log, ec);
  const auto time = std::filesystem::last_write_time(log, ec);
  if (ec) return {-1, -1};
  return {static_cast<std::int64_t>(bytes),
          static_cast<std::int64_t>(std::chrono::duration_cast<std::chrono::nanoseconds>(time.time_since_epoch()).count())};
}
}  // namespace

std::string ProgramName() { return fmt::format("mfdc {} (commit {})", MFDC_VERSION, MFDC_GIT_COMMIT); }

nlohmann::json ModelProvenance(const IdentifyCliOptions& options, const std::string& log) {
  const auto [bytes, mtime_ns] = LogStamp(log);
  return {{"program", ProgramName()},
          {"options_digest", fmt::format("{:016x}", Fnv1a(options.Canonical()))},
          {"log_bytes", bytes},
          {"log_mtime_ns", mtime_ns}};
}

nlohmann::json ModelProvenance(const IdentifyCliOptions& options, const std::vector<std::string>& logs) {
  if (logs.size() == 1) return ModelProvenance(options, logs.front());
  std::uint64_t h = Fnv1a("");
  std::int64_t total = 0;
  for (const std::string& log : logs) {
    const auto [bytes, mtime_ns] = LogStamp(log);
    h = Fnv1a(fmt::format("{}\n{}\n{}\n", log, bytes, mtime_ns), h);
    total += std::max<std::int64_t>(bytes, 0);
  }
  return {{"program", ProgramName()},
          {"options_digest", fmt::format("{:016x}", Fnv1a(options.Canonical()))},
          {"log_bytes", total},
          {"logs", logs.size()},
          {"logs_digest", fmt::format("{:016x}", h)}};
}

namespace {

void RecordTime(Eigen::Index logs, Eigen::Index stretches, Eigen::Index gaps, Eigen::Index resampled_stretches,
                double max_step_deviation, SparseModel* model) {
  model->fit["time"] = {{"logs", logs},
                        {"stretches", stretches},
                        {"gaps", gaps},
                        {"resampled_stretches", resampled_stretches},
                        {"max_step_deviation", max_step_deviation}};
}

}  // namespace

void RecordExperiments(const ExperimentData& experiments, SparseModel* model) {
  if (!experiments.units.empty()) {
    nlohmann::json units = nlohmann::json::object();
    for (const auto& [name, unit] : experiments.units) units[name] = unit;
    model->options["units"] = std::move(units);
  }
  if (experiments.logs > 1 || experiments.gaps > 0 || experiments.resampled_stretches > 0) {
    RecordTime(experiments.logs, static_cast<Eigen::Index>(experiments.data.stretch_starts.size()) + 1, experiments.gaps,
               experiments.resampled_stretches, experiments.max_step_deviation, model);
  }
}

void RecordStreamedTime(Eigen::Index logs, Eigen::Index stretches, Eigen::Index gaps, SparseModel* model) {
  if (logs > 1 || gaps > 0) RecordTime(logs, stretches, gaps, 0, 0.0, model);
}

std::string GapsPhrase(Eigen::Index gaps) { return fmt::format("{} gap{} in the time", gaps, gaps == 1 ? "" : "s"); }

std::string ExperimentsNote(const ExperimentData& e) {
  std::vector<std::string> parts;
  if (e.logs > 1) parts.push_back(fmt::format("{} logs", e.logs));
  if (e.gaps > 0) parts.push_back(GapsPhrase(e.gaps));
  if (e.resampled_stretches > 0) {
    parts.push_back(fmt::format("{} jittered stretch{} (steps up to {:.3g} % off the median) resampled onto h = {:g} s",
                                e.resampled_stretches, e.resampled_stretches == 1 ? "" : "es", 100 * e.max_step_deviation,
                                e.data.h));
  }
  if (parts.empty()) return "";
  return fmt::format(" ({})", fmt::join(parts, ", "));
}

namespace {

int IntegerOrAuto(const std::string& option, const std::string& value) {
  int v = 0;
  const auto r = std::from_chars(value.data(), value.data() + value.size(), v);
  if (r.ec != std::errc() || r.ptr != value.data() + value.size()) {
    throw InputError(fmt::format("{} {}: expected auto or an integer", option, Echo(value)));
  }
  return v;
}

// --sg-window and --sg-order: auto chooses both from the data (window 0), else the window and an
// order (by default 3, below the window).
void ResolveSmoothing(const std::string& sg_window, const std::string& sg_order, IdentifyOptions* o) {
  if (sg_window == "auto") {
    if (sg_order != "auto") throw InputError(fmt::format("--sg-order {}: give --sg-window too (auto chooses both)", Echo(sg_order)));
    o->sg_window = 0;
    return;
  }
  o->sg_window = IntegerOrAuto("--sg-window", sg_window);
  if (o->sg_window == 0) throw InputError("--sg-window 0: expected auto, 1 (no smoothing) or an odd number >= 3");
  o->sg_order = sg_order == "auto" ? 3 : IntegerOrAuto("--sg-order", sg_order);
  if (o->sg_window > 1 && sg_order == "auto") o->sg_order = std::min(3, o->sg_window - 1);
}

// --threshold: auto (the path of thresholds, solvers/stlsq.h) or one number, which is also the
// refinement's pruning level.
void ResolveThreshold(const std::string& threshold, IdentifyOptions* o) {
  if (threshold == "auto") {
    o->stlsq.threshold_path = kThresholdPath;
    return;
  }
  size_t used = 0;
  double value = 0;
  try {
    value = std::stod(threshold, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != threshold.size() || !std::isfinite(value)) {
    throw InputError(fmt::format("--threshold {}: expected auto or a number >= 0", Echo(threshold)));
  }
  o->stlsq.threshold = value;
  o->stlsq.threshold_path = StlsqOptions{}.threshold_path;
  o->refinement.threshold = value;
}

}  // namespace

IdentifyOptions IdentifyCliOptions::Resolve() const {
  IdentifyOptions o = options;
  ResolveSmoothing(sg_window, sg_order, &o);
  if (refine == "trajectory") {
    o.refine = true;
  } else if (refine != "none") {
    throw InputError(fmt::format("--refine {}: expected none or trajectory", Echo(refine)));
  }
  // The refinement keeps its start's pattern, so it starts from the formulation that gets the
  // pattern right at the highest noise (the weak form); otherwise the paper's.
  if (formulation == "auto") {
    o.formulation = o.refine ? Formulation::kWeak : Formulation::kStrong;
  } else if (const auto chosen = FindEnum<Formulation>(formulation)) {
    o.formulation = *chosen;
  } else {
    throw InputError(fmt::format("--formulation {}: expected auto, {}", Echo(formulation), EnumChoices<Formulation>()));
  }
  ResolveThreshold(threshold, &o);
  o.penalized.normalize_columns = o.stlsq.normalize_columns;  // one flag for both
  std::string error;
  if (!o.IsValid(&error)) throw InputError(error);
  return o;
}

void RecordRoles(const IdentificationColumns& columns, SparseModel* model) {
  model->fit["roles"] = {{"time", columns.time.empty() ? nlohmann::json() : nlohmann::json(columns.time)},
                         {"states", columns.states},
                         {"inputs", columns.inputs},
                         {"guessed", columns.states_guessed || columns.inputs_guessed}};
  const auto warnings = columns.Warnings();
  if (warnings.empty()) return;
  nlohmann::json& all = model->fit["warnings"];
  if (!all.is_array()) all = nlohmann::json::array();
  for (const auto& w : warnings) all.push_back(InCommandLineTerms(w));
}

std::vector<std::string> ModelWarnings(const SparseModel& model) {
  std::vector<std::string> warnings;
  const auto it = model.fit.find("warnings");
  if (it == model.fit.end() || !it->is_array()) return warnings;
  for (const auto& w : *it)
    if (w.is_string()) warnings.push_back(w.get<std::string>());
  return warnings;
}

void PrintIdentifyNotes(const std::string& log, const IdentificationColumns& columns, const SparseModel& model) {
  if (columns.states_guessed || columns.inputs_guessed) {
    fmt::print(stderr, "mfdc: note: {}: roles: {}\n", Echo(log, 200), InCommandLineTerms(columns.Describe()));
  }
  const auto path = model.fit.find("threshold_path");
  const auto chosen = model.fit.find("threshold");
  if (path != model.fit.end() && path->is_number_integer() && path->get<int>() >= 2 && chosen != model.fit.end() &&
      chosen->is_array()) {
    std::vector<std::string> picks;
    const auto& targets = model.targets();
    for (size_t k = 0; k < chosen->size() && k < targets.size(); ++k) {
      picks.push_back(fmt::format("{} {:.3g}", targets[k], (*chosen)[k].is_number() ? (*chosen)[k].get<double>() : 0.0));
    }
    fmt::print(stderr,
               "mfdc: note: threshold auto: {} thresholds per equation on the scaled coefficients; chose the sparsest "
               "model within the residual rule: {}\n",
               path->get<int>(), fmt::join(picks, ", "));
  }
  for (const auto& w : ModelWarnings(model)) fmt::print(stderr, "mfdc: warning: {}: {}\n", Echo(log, 200), w);
}

std::string DataDir() {
  namespace fs = std::filesystem;
  std::error_code error;
  const fs::path program = fs::read_symlink("/proc/self/exe", error);
  if (error) return MFDC_SOURCE_DATA_DIR;
  const fs::path bin = program.parent_path();
  const fs::path installed = bin.parent_path() / MFDC_INSTALL_DATA_DIR;
  if (fs::exists(installed / "paper" / "scenario.json", error)) return installed.string();
  if (fs::equivalent(bin, MFDC_BUILD_BIN_DIR, error)) return MFDC_SOURCE_DATA_DIR;
  return installed.string();  // the messages then name where the data should be
}

}  // namespace mfdc::cli
