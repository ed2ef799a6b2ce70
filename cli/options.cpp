#include "cli/options.h"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <sys/resource.h>
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <stdexcept>
#include <string_view>
#include <utility>

#include "core/echo.h"
#include "core/error.h"

namespace mfdc::cli {

double PeakResidentMib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;
}

std::vector<double> ParseNumberList(const std::string& s, const std::string& option) {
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

std::vector<std::string> SplitList(const std::string& s) {
  std::vector<std::string> out;
  size_t pos = 0;
  while (pos < s.size()) {
    const size_t comma = std::min(s.find(',', pos), s.size());
    std::string item = s.substr(pos, comma - pos);
    item.erase(0, item.find_first_not_of(" \t"));
    item.erase(item.find_last_not_of(" \t") + 1);
    if (!item.empty()) out.push_back(item);
    pos = comma + 1;
  }
  return out;
}

std::string IdentifyCliOptions::Canonical() const {
  return fmt::format(
      "time={:?} states={:?} inputs={:?} library={:?} target={:?} threshold={:?} normalize={} max_sweeps={} ridge={:a} "
      "sg_window={:?} sg_order={:?} formulation={:?} weak_window={} weak_stride={} weak_test_order={} optimizer={:?} "
      "alpha={:a} l1_ratio={:a} alpha_path={} ensemble={} replicates={} blocks={} dropout={:a} inclusion={:a} "
      "ensemble_seed={} refine={:?} refine_segment={} refine_stride={} refine_no_prune={} input_hold={:?} derivative={:?} backend={:?} "
      "no_split={} t_end={:a} time_tolerance={:a}",
      time, states, inputs, library, target, threshold, normalize, max_sweeps, ridge, sg_window, sg_order, formulation,
      weak_window, weak_stride, weak_test_order, optimizer, alpha, l1_ratio, alpha_path, ensemble, ensemble_replicates,
      ensemble_blocks, ensemble_dropout, ensemble_inclusion, ensemble_seed, refine, refine_segment, refine_stride,
      refine_no_prune, input_hold, derivative, backend, no_split, t_end, time_tolerance);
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

nlohmann::json ModelProvenance(const IdentifyCliOptions& options, const std::string& log) {
  const auto [bytes, mtime_ns] = LogStamp(log);
  return {{"options_digest", fmt::format("{:016x}", Fnv1a(options.Canonical()))},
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
  return {{"options_digest", fmt::format("{:016x}", Fnv1a(options.Canonical()))},
          {"log_bytes", total},
          {"logs", logs.size()},
          {"logs_digest", fmt::format("{:016x}", h)}};
}

void RecordExperiments(const ExperimentData& experiments, SparseModel* model) {
  if (!experiments.units.empty()) {
    nlohmann::json units = nlohmann::json::object();
    for (const auto& [name, unit] : experiments.units) units[name] = unit;
    model->options["units"] = std::move(units);
  }
  if (experiments.logs > 1 || experiments.gaps > 0 || experiments.resampled_stretches > 0) {
    model->fit["time"] = {{"logs", experiments.logs},
                          {"stretches", experiments.data.stretch_starts.size() + 1},
                          {"gaps", experiments.gaps},
                          {"resampled_stretches", experiments.resampled_stretches},
                          {"max_step_deviation", experiments.max_step_deviation}};
  }
}

std::string ExperimentsNote(const ExperimentData& e) {
  std::vector<std::string> parts;
  if (e.logs > 1) parts.push_back(fmt::format("{} logs", e.logs));
  if (e.gaps > 0) parts.push_back(fmt::format("{} gap{} in the time", e.gaps, e.gaps == 1 ? "" : "s"));
  if (e.resampled_stretches > 0) {
    parts.push_back(fmt::format("{} jittered stretch{} (steps up to {:.3g} % off the median) resampled onto h = {:g} s",
                                e.resampled_stretches, e.resampled_stretches == 1 ? "" : "es", 100 * e.max_step_deviation,
                                e.data.h));
  }
  if (parts.empty()) return "";
  return fmt::format(" ({})", fmt::join(parts, ", "));
}

std::vector<std::string> IdentifyCliOptions::States() const { return SplitList(states); }
std::vector<std::string> IdentifyCliOptions::Inputs() const { return SplitList(inputs); }

CsvReadOptions IdentifyCliOptions::CsvOptions() const {
  CsvReadOptions csv;
  csv.time_column = time;
  // Checked under the option's name (CsvReadOptions::IsValid would name its field).
  if (!std::isfinite(time_tolerance) || !(time_tolerance > 0) || !(time_tolerance < 1)) {
    throw InputError(fmt::format("--time-tolerance {}: expected a number in (0, 1)", time_tolerance));
  }
  csv.time_step_tolerance = time_tolerance;
  std::string error;
  if (!csv.IsValid(&error)) throw InputError(error);
  return csv;
}

IdentifyOptions IdentifyCliOptions::Resolve() const {
  IdentifyOptions o;
  o.library = library;
  if (target == "dynamics") {
    o.target = RegressionTarget::kStateDerivatives;
  } else if (target == "inputs") {
    o.target = RegressionTarget::kInputs;
  } else {
    throw InputError(fmt::format("--target {}: expected dynamics or inputs", target));
  }
  const auto integer = [](const std::string& option, const std::string& value) {
    int v = 0;
    const auto r = std::from_chars(value.data(), value.data() + value.size(), v);
    if (r.ec != std::errc() || r.ptr != value.data() + value.size()) {
      throw InputError(fmt::format("{} {}: expected auto or an integer", option, value));
    }
    return v;
  };
  if (sg_window == "auto") {
    if (sg_order != "auto") throw InputError(fmt::format("--sg-order {}: give --sg-window too (auto chooses both)", sg_order));
    o.sg_window = 0;
  } else {
    o.sg_window = integer("--sg-window", sg_window);
    if (o.sg_window == 0) throw InputError("--sg-window 0: expected auto, 1 (no smoothing) or an odd number >= 3");
    o.sg_order = sg_order == "auto" ? 3 : integer("--sg-order", sg_order);
    if (o.sg_window > 1 && sg_order == "auto") o.sg_order = std::min(3, o.sg_window - 1);
  }
  // The refinement keeps its start's pattern, so it starts from the formulation that gets the
  // pattern right at the highest noise (the weak form); otherwise the paper's.
  o.formulation = formulation == "auto" ? (refine == "trajectory" ? Formulation::kWeak : Formulation::kStrong)
                                        : ParseFormulation(formulation);
  o.weak.window = weak_window;
  o.weak.stride = weak_stride;
  o.weak.test_order = weak_test_order;
  o.optimizer = ParseSparseOptimizer(optimizer);
  o.penalized.alpha = alpha;
  o.penalized.l1_ratio = l1_ratio;
  o.penalized.normalize_columns = normalize;
  o.alpha_path = alpha_path;
  o.use_ensemble = ensemble;
  o.ensemble.replicates = ensemble_replicates;
  o.ensemble.blocks = ensemble_blocks;
  o.ensemble.dropout = ensemble_dropout;
  o.ensemble.inclusion_threshold = ensemble_inclusion;
  o.ensemble.seed = ensemble_seed;
  if (refine == "trajectory") {
    o.refine = true;
  } else if (refine != "none") {
    throw InputError(fmt::format("--refine {}: expected none or trajectory", refine));
  }
  o.refinement.segment_samples = refine_segment;
  o.refinement.stride = refine_stride;
  o.refinement.prune = !refine_no_prune;
  o.input_hold = ParseInputHold(input_hold);
  o.derivative = ParseDerivativeMethod(derivative);
  o.split_at_input_jumps = !no_split;
  if (threshold == "auto") {
    o.stlsq.threshold_path = kThresholdPath;
  } else {
    size_t used = 0;
    double value = 0;
    try {
      value = std::stod(threshold, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != threshold.size() || !std::isfinite(value)) {
      throw InputError(fmt::format("--threshold {}: expected auto or a number >= 0", threshold));
    }
    o.stlsq.threshold = value;
    o.refinement.threshold = value;
  }
  o.stlsq.normalize_columns = normalize;
  o.stlsq.max_sweeps = max_sweeps;
  o.stlsq.ridge = ridge;
  o.stlsq.backend = ParseLeastSquaresBackend(backend);
  std::string error;
  if (!o.IsValid(&error)) {
    // A field's name as the option that sets it (max_sweeps = 0 is --max-sweeps 0's refusal).
    if (error.rfind("--", 0) != 0) {
      const std::size_t end = std::min(error.find_first_of(" =:"), error.size());
      std::replace(error.begin(), error.begin() + static_cast<std::ptrdiff_t>(end), '_', '-');
      error = "--" + error;
    }
    throw InputError(error);
  }
  return o;
}

void AddIdentifyOptions(CLI::App* sub, IdentifyCliOptions* o) {
  sub->add_option("--time", o->time, "Name of the time column (default: t, time or timestamp, in any case)");
  sub->add_option("--states", o->states, "State columns, comma separated (default: all but time and inputs)");
  sub->add_option("--inputs", o->inputs, "Input columns, comma separated (default: columns starting with 'u')");
  sub->add_option("--library", o->library, "Candidate library: paper, or families const,poly:D,input,state*input,polyxu:D,trig:K")
      ->capture_default_str();
  sub->add_option("--target", o->target, "dynamics (eq. 10) or inputs (feedback law, eq. 11)")->capture_default_str();
  sub->add_option("--threshold", o->threshold,
                  "Threshold lambda of Algorithm 1 on the scaled coefficients, or auto: chosen per equation on a path "
                  "by the residual rule")
      ->capture_default_str();
  sub->add_flag("--normalize-columns,!--no-normalize-columns", o->normalize,
                "Threshold |gamma_j| rms(theta_j) / rms(dx/dt), the same at any units (default; --no-normalize-columns: "
                "raw coefficients, as the paper)");
  sub->add_option("--max-sweeps", o->max_sweeps, "Maximum threshold-and-refit sweeps")->capture_default_str();
  sub->add_option("--ridge", o->ridge, "Ridge weight of every least-squares fit")->capture_default_str();
  sub->add_option("--sg-window", o->sg_window,
                  "Savitzky-Golay window 2M+1 (1: no smoothing; auto: window and order by generalized cross-validation)")
      ->capture_default_str();
  sub->add_option("--sg-order", o->sg_order, "Savitzky-Golay polynomial order (auto: 3 with a given window)")
      ->capture_default_str();
  sub->add_option("--formulation", o->formulation,
                  "strong (regress on derivatives, eq. 7), weak (integrate against test functions over windows), or auto "
                  "(weak with --refine trajectory, else strong)")
      ->capture_default_str();
  sub->add_option("--weak-window", o->weak_window, "Weak form: samples per window (0: automatic)")->default_str("auto");
  sub->add_option("--weak-stride", o->weak_stride, "Weak form: samples between window starts (0: window / 4)")
      ->default_str("window/4");
  sub->add_option("--weak-test-order", o->weak_test_order, "Weak form: exponent q of the test function (1 - s^2)^q")
      ->capture_default_str();
  sub->add_option("--optimizer", o->optimizer, "Sparse regression: stlsq, lasso, adaptive-lasso, elastic-net, group-lasso")
      ->capture_default_str();
  sub->add_option("--alpha", o->alpha, "Penalty weight of the penalized optimizers")->capture_default_str();
  sub->add_option("--l1-ratio", o->l1_ratio, "Elastic net: share of the l1 penalty, in [0, 1]")->capture_default_str();
  sub->add_option("--alpha-path", o->alpha_path,
                  "Penalized optimizers: fit N alphas from the smallest all-zero one down to 1e-4 of it, keep the least BIC (0: off)")
      ->default_str("off");
  sub->add_flag("--ensemble", o->ensemble, "Bagging over row blocks (and term dropout) around the optimizer");
  sub->add_option("--ensemble-replicates", o->ensemble_replicates, "Ensemble: replicates")->capture_default_str();
  sub->add_option("--ensemble-blocks", o->ensemble_blocks, "Ensemble: row blocks for bagging (0 or 1: no bagging)")
      ->capture_default_str();
  sub->add_option("--ensemble-dropout", o->ensemble_dropout, "Ensemble: probability a term is left out of a replicate")
      ->capture_default_str();
  sub->add_option("--ensemble-inclusion", o->ensemble_inclusion,
                  "Ensemble: keep terms selected in at least this fraction of the replicates")
      ->capture_default_str();
  sub->add_option("--ensemble-seed", o->ensemble_seed, "Ensemble: seed of the replicates")->capture_default_str();
  sub->add_option("--refine", o->refine,
                  "none, or trajectory: adjust the active coefficients to fit the simulated trajectory (output error, "
                  "multiple shooting)")
      ->capture_default_str();
  sub->add_option("--refine-segment", o->refine_segment,
                  "Trajectory refinement: samples per shooting segment (0: two correlation times of the fastest state)")
      ->default_str("auto");
  sub->add_option("--refine-stride", o->refine_stride, "Trajectory refinement: compare every K-th sample")
      ->capture_default_str();
  sub->add_flag("--refine-no-prune", o->refine_no_prune,
                "Trajectory refinement: keep terms whose refined coefficient falls below --threshold");
  sub->add_option("--input-hold", o->input_hold,
                  "How inputs were applied between samples, for the weak form and the refinement: zoh (held), linear, "
                  "or auto (zoh when every input is piecewise constant)")
      ->capture_default_str();
  sub->add_option("--derivative", o->derivative,
                  "central (eq. 7 on the smoothed signal), savgol (the fitted polynomial's derivative), or auto (with "
                  "--sg-window auto: savgol on clean logs, where central differences' truncation error dominates; else "
                  "central)")
      ->capture_default_str();
  sub->add_option("--backend", o->backend, "Least squares: reduced (QR factor once), dense (Eigen QR), spqr (SuiteSparseQR)")
      ->capture_default_str();
  sub->add_flag("--no-split", o->no_split, "Do not cut the log into smooth segments at input jumps");
  sub->add_option("--t-end", o->t_end, "Use only samples with t <= T (0: all)")->default_str("all");
  sub->add_option("--time-tolerance", o->time_tolerance, "Relative tolerance on the uniform time step")->capture_default_str();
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
  for (const auto& w : warnings) all.push_back(w);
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
    fmt::print(stderr, "mfdc: note: {}: roles: {}\n", Echo(log, 200), columns.Describe());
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

}  // namespace mfdc::cli

namespace mfdc::cli {

std::uint64_t ParseByteSize(const std::string& option, const std::string& value) {
  const auto refuse = [&](const char* why) {
    return InputError(fmt::format("{} '{}': {}; expected a size in bytes with an optional suffix K, M, G or T "
                                  "(powers of 1024), e.g. 512M or 2G",
                                  option, value, why));
  };
  std::size_t i = 0;
  while (i < value.size() && std::isdigit(static_cast<unsigned char>(value[i]))) ++i;
  std::size_t digits_end = i;
  if (i < value.size() && value[i] == '.') {
    ++i;
    while (i < value.size() && std::isdigit(static_cast<unsigned char>(value[i]))) ++i;
  }
  if (digits_end == 0 || (i > digits_end && i == digits_end + 1)) throw refuse("not a number");
  double number = 0;
  const auto parsed = std::from_chars(value.data(), value.data() + i, number);
  if (parsed.ec != std::errc() || parsed.ptr != value.data() + i) throw refuse("not a number");
  std::string unit = value.substr(i);
  for (char& c : unit) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  double scale = 1;
  if (!unit.empty() && unit != "B") {
    const std::string prefixes = "KMGT";
    const auto at = prefixes.find(unit[0]);
    const std::string rest = unit.substr(1);
    if (at == std::string::npos || !(rest.empty() || rest == "B" || rest == "IB")) throw refuse("unknown unit");
    scale = std::pow(1024.0, static_cast<double>(at + 1));
  }
  const double bytes = std::floor(number * scale);
  if (!(bytes >= 1)) throw refuse("must be at least one byte");
  if (bytes > std::ldexp(1.0, 62)) throw refuse("larger than 2^62 bytes");
  return static_cast<std::uint64_t>(bytes);
}

std::uint64_t StreamCliOptions::MemoryBudget() const { return ParseByteSize("--memory-budget", memory_budget); }
std::uint64_t StreamCliOptions::BlockSize() const { return ParseByteSize("--block-size", block_size); }

bool StreamCliOptions::ShouldStream(const std::string& path) const {
  const std::uint64_t budget = MemoryBudget();
  BlockSize();  // refused even when unused
  if (stream) return true;
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return false;  // the reader says what is wrong
  return static_cast<std::uint64_t>(st.st_size) > budget;
}

void AddStreamOptions(CLI::App* sub, StreamCliOptions* o) {
  sub->add_flag("--stream", o->stream,
                "Read the log in blocks, never whole (two passes; peak memory independent of its length)");
  sub->add_option("--memory-budget", o->memory_budget,
                  "Logs larger than this are read in blocks (as --stream); suffixes K, M, G, T")
      ->capture_default_str();
  sub->add_option("--block-size", o->block_size, "Bytes of the log read at a time when reading in blocks")
      ->capture_default_str();
}

int EditDistance(const std::string& a, const std::string& b) {
  const size_t m = a.size(), n = b.size();
  std::vector<std::vector<int>> d(m + 1, std::vector<int>(n + 1));
  for (size_t i = 0; i <= m; ++i) d[i][0] = static_cast<int>(i);
  for (size_t j = 0; j <= n; ++j) d[0][j] = static_cast<int>(j);
  for (size_t i = 1; i <= m; ++i) {
    for (size_t j = 1; j <= n; ++j) {
      const int cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  }
  return d[m][n];
}

std::string DidYouMean(const std::string& typed, const std::vector<std::string>& candidates, const std::string& prefix) {
  const int limit = std::clamp(static_cast<int>(typed.size()) / 3, 1, 3);
  int best = limit + 1;
  std::vector<std::string> nearest;
  for (const auto& c : candidates) {
    const int d = EditDistance(typed, c);
    if (d > limit) continue;
    if (d < best) {
      best = d;
      nearest.clear();
    }
    if (d == best && std::find(nearest.begin(), nearest.end(), c) == nearest.end()) nearest.push_back(c);
  }
  if (nearest.empty() && typed.size() >= 3) {
    for (const auto& c : candidates) {
      if (c.size() > typed.size() && c.compare(0, typed.size(), typed) == 0) nearest.push_back(c);
    }
    if (nearest.size() != 1) nearest.clear();
  }
  if (nearest.empty()) return "";
  std::string text = "; did you mean ";
  for (size_t i = 0; i < nearest.size(); ++i) text += fmt::format("{}'{}{}'", i > 0 ? " or " : "", prefix, nearest[i]);
  return text + "?";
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
