// The command line's option parsing that needs no layer above core: identify's and the block
// reader's options as CLI11 parses them, their checks, and the parsers of option values (sizes,
// lists, numbers, typo suggestions). Apart from cli/options.cpp so that the option fuzz target
// (tests/fuzz/fuzz_cli_options.cpp) builds with the core library alone.
#include <fmt/format.h>
#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <stdexcept>

#include "cli/options.h"
#include "core/echo.h"
#include "core/error.h"

namespace mfdc::cli {

std::vector<double> ParseNumberList(const std::string& s, const std::string& option) {
  std::vector<double> v;
  for (const auto& item : SplitList(s)) {
    size_t used = 0;
    double value = 0;
    try {
      value = std::stod(item, &used);
    } catch (const std::exception&) {  // stod's own: no number, or out of range
      used = 0;
    }
    if (used == 0 || used != item.size() || !std::isfinite(value)) {
      throw InputError(fmt::format("{} {}: expected comma-separated numbers, found '{}'", option, Echo(s), Echo(item)));
    }
    v.push_back(value);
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

IdentifyOptions CommandLineIdentifyOptions() {
  IdentifyOptions o;
  o.derivative = DerivativeMethod::kAuto;
  o.stlsq.normalize_columns = true;
  o.stlsq.keep_significant_t = kSignificantT;
  return o;
}

std::string IdentifyCliOptions::Canonical() const {
  const IdentifyOptions& o = options;
  return fmt::format(
      "time={:?} states={:?} inputs={:?} library={:?} target={:?} threshold={:?} normalize={} max_sweeps={} ridge={:a} "
      "sg_window={:?} sg_order={:?} formulation={:?} weak_window={} weak_stride={} weak_test_order={} optimizer={:?} "
      "alpha={:a} l1_ratio={:a} alpha_path={} ensemble={} replicates={} blocks={} dropout={:a} inclusion={:a} "
      "ensemble_seed={} refine={:?} refine_segment={} refine_stride={} refine_no_prune={} input_hold={:?} derivative={:?} backend={:?} "
      "no_split={} t_end={:a} time_tolerance={:a}",
      time, states, inputs, o.library, std::string(NameOf(o.target)), threshold, o.stlsq.normalize_columns, o.stlsq.max_sweeps,
      o.stlsq.ridge, sg_window, sg_order, formulation, o.weak.window, o.weak.stride, o.weak.test_order, std::string(NameOf(o.optimizer)),
      o.penalized.alpha, o.penalized.l1_ratio, o.alpha_path, o.use_ensemble, o.ensemble.replicates, o.ensemble.blocks,
      o.ensemble.dropout, o.ensemble.inclusion_threshold, o.ensemble.seed, refine, o.refinement.segment_samples,
      o.refinement.stride, !o.refinement.prune, std::string(NameOf(o.input_hold)), std::string(NameOf(o.derivative)), std::string(NameOf(o.stlsq.backend)),
      !o.split_at_input_jumps, t_end, time_tolerance);
}

std::vector<std::string> IdentifyCliOptions::States() const { return SplitList(states); }
std::vector<std::string> IdentifyCliOptions::Inputs() const { return SplitList(inputs); }

CsvReadOptions IdentifyCliOptions::CsvOptions() const {
  CsvReadOptions csv;
  csv.time_column = time;
  csv.time_step_tolerance = time_tolerance;
  // The only option of these the command line sets that can be invalid, named as the user gave it.
  if (!csv.IsValid(nullptr)) throw InputError(fmt::format("--time-tolerance {}: expected a number in (0, 1)", time_tolerance));
  return csv;
}

namespace {

// A flag naming a value of Enum: parsed by its EnumNames table into *value (refusals read
// "--flag NAME: expected a, b or c"), its default shown as the table's name.
template <NamedEnum Enum>
CLI::Option* AddEnumOption(CLI::App* sub, const std::string& flag, Enum* value, const std::string& help) {
  return sub->add_option_function<std::string>(flag, [flag, value](const std::string& name) { *value = ParseEnum<Enum>(name, flag); }, help)
      ->default_str(std::string(NameOf(*value)));
}

// A yes/no flag of a field that reads the other way round (--no-split sets split_at_input_jumps false).
CLI::Option* AddNegatedFlag(CLI::App* sub, const std::string& flag, bool* value, const std::string& help) {
  return sub->add_flag_callback(flag, [value] { *value = false; }, help);
}

// The log's columns and rows, the library and the thresholded least squares (Algorithm 1).
void AddLogAndRegressionOptions(CLI::App* sub, IdentifyCliOptions* o) {
  sub->add_option("--time", o->time, "Name of the time column (default: t, time or timestamp, in any case)");
  sub->add_option("--states", o->states, "State columns, comma separated (default: all but time and inputs)");
  sub->add_option("--inputs", o->inputs, "Input columns, comma separated (default: columns starting with 'u')");
  sub->add_option("--library", o->options.library, "Candidate library: paper, or families const,poly:D,input,state*input,polyxu:D,trig:K")
      ->capture_default_str();
  AddEnumOption(sub, "--target", &o->options.target, "dynamics (eq. 10) or inputs (feedback law, eq. 11)");
  sub->add_option("--threshold", o->threshold,
                  "Threshold lambda of Algorithm 1 on the scaled coefficients, or auto: chosen per equation on a path "
                  "by the residual rule")
      ->capture_default_str();
  sub->add_flag("--normalize-columns,!--no-normalize-columns", o->options.stlsq.normalize_columns,
                "Threshold |gamma_j| rms(theta_j) / rms(dx/dt), the same at any units (default; --no-normalize-columns: "
                "raw coefficients, as the paper)");
  sub->add_option("--max-sweeps", o->options.stlsq.max_sweeps, "Maximum threshold-and-refit sweeps")->capture_default_str();
  sub->add_option("--ridge", o->options.stlsq.ridge, "Ridge weight of every least-squares fit")->capture_default_str();
  AddEnumOption(sub, "--backend", &o->options.stlsq.backend,
                "Least squares: reduced (QR factor once), dense (Eigen QR), spqr (SuiteSparseQR)");
  AddNegatedFlag(sub, "--no-split", &o->options.split_at_input_jumps, "Do not cut the log into smooth segments at input jumps");
  sub->add_option("--t-end", o->t_end, "Use only samples with t <= T (0: all)")->default_str("all");
  sub->add_option("--time-tolerance", o->time_tolerance, "Relative tolerance on the uniform time step")->capture_default_str();
}

// The derivatives: smoothing, the strong or weak formulation and how inputs were held.
void AddDerivativeOptions(CLI::App* sub, IdentifyCliOptions* o) {
  sub->add_option("--sg-window", o->sg_window,
                  "Savitzky-Golay window 2M+1 (1: no smoothing; auto: window and order by generalized cross-validation)")
      ->capture_default_str();
  sub->add_option("--sg-order", o->sg_order, "Savitzky-Golay polynomial order (auto: 3 with a given window)")
      ->capture_default_str();
  sub->add_option("--formulation", o->formulation,
                  "strong (regress on derivatives, eq. 7), weak (integrate against test functions over windows), or auto "
                  "(weak with --refine trajectory, else strong)")
      ->capture_default_str();
  sub->add_option("--weak-window", o->options.weak.window, "Weak form: samples per window (0: automatic)")->default_str("auto");
  sub->add_option("--weak-stride", o->options.weak.stride, "Weak form: samples between window starts (0: window / 4)")
      ->default_str("window/4");
  sub->add_option("--weak-test-order", o->options.weak.test_order, "Weak form: exponent q of the test function (1 - s^2)^q")
      ->capture_default_str();
  AddEnumOption(sub, "--input-hold", &o->options.input_hold,
                "How inputs were applied between samples, for the weak form and the refinement: zoh (held), linear or "
                "cubic (interpolated), or auto (zoh when every input is piecewise constant, else cubic)");
  AddEnumOption(sub, "--derivative", &o->options.derivative,
                "central (eq. 7 on the smoothed signal), savgol (the fitted polynomial's derivative), or auto (with "
                "--sg-window auto: savgol on clean logs, where central differences' truncation error dominates; else "
                "central)");
}

// The sparse optimizers beside STLSQ, the ensemble and the trajectory refinement.
void AddOptimizerOptions(CLI::App* sub, IdentifyCliOptions* o) {
  AddEnumOption(sub, "--optimizer", &o->options.optimizer,
                "Sparse regression: stlsq, lasso, adaptive-lasso, elastic-net, group-lasso");
  sub->add_option("--alpha", o->options.penalized.alpha, "Penalty weight of the penalized optimizers")->capture_default_str();
  sub->add_option("--l1-ratio", o->options.penalized.l1_ratio, "Elastic net: share of the l1 penalty, in [0, 1]")->capture_default_str();
  sub->add_option("--alpha-path", o->options.alpha_path,
                  "Penalized optimizers: fit N alphas from the smallest all-zero one down to 1e-4 of it, keep the least BIC (0: off)")
      ->default_str("off");
  sub->add_flag("--ensemble", o->options.use_ensemble, "Bagging over row blocks (and term dropout) around the optimizer");
  sub->add_option("--ensemble-replicates", o->options.ensemble.replicates, "Ensemble: replicates")->capture_default_str();
  sub->add_option("--ensemble-blocks", o->options.ensemble.blocks, "Ensemble: row blocks for bagging (0 or 1: no bagging)")
      ->capture_default_str();
  sub->add_option("--ensemble-dropout", o->options.ensemble.dropout, "Ensemble: probability a term is left out of a replicate")
      ->capture_default_str();
  sub->add_option("--ensemble-inclusion", o->options.ensemble.inclusion_threshold,
                  "Ensemble: keep terms selected in at least this fraction of the replicates")
      ->capture_default_str();
  sub->add_option("--ensemble-seed", o->options.ensemble.seed, "Ensemble: seed of the replicates")->capture_default_str();
  sub->add_option("--refine", o->refine,
                  "none, or trajectory: adjust the active coefficients to fit the simulated trajectory (output error, "
                  "multiple shooting)")
      ->capture_default_str();
  sub->add_option("--refine-segment", o->options.refinement.segment_samples,
                  "Trajectory refinement: samples per shooting segment (0: two correlation times of the fastest state)")
      ->default_str("auto");
  sub->add_option("--refine-stride", o->options.refinement.stride, "Trajectory refinement: compare every K-th sample")
      ->capture_default_str();
  AddNegatedFlag(sub, "--refine-no-prune", &o->options.refinement.prune,
                 "Trajectory refinement: keep terms whose refined coefficient falls below --threshold");
}

}  // namespace

void AddIdentifyOptions(CLI::App* sub, IdentifyCliOptions* o) {
  AddLogAndRegressionOptions(sub, o);
  AddDerivativeOptions(sub, o);
  AddOptimizerOptions(sub, o);
}

std::uint64_t ParseByteSize(const std::string& option, const std::string& value) {
  const auto refuse = [&](const char* why) {
    return InputError(fmt::format("{} '{}': {}; expected a size in bytes with an optional suffix K, M, G or T "
                                  "(powers of 1024), e.g. 512M or 2G",
                                  option, Echo(value), why));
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

bool StreamCliOptions::ShouldStream(const std::vector<std::string>& paths) const {
  const std::uint64_t budget = MemoryBudget();
  BlockSize();  // refused even when unused
  if (stream) return true;
  std::uint64_t bytes = 0;
  for (const std::string& path : paths) {
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return false;  // the reader says what is wrong
    bytes += static_cast<std::uint64_t>(st.st_size);
  }
  return bytes > budget;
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
    // The distance is at least the difference of the lengths: a long typo (an argument may be 128 KiB)
    // costs no table of its length times the candidate's.
    if (typed.size() > c.size() + static_cast<size_t>(limit) || c.size() > typed.size() + static_cast<size_t>(limit)) continue;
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

void RefuseEmptyNumbers(CLI::App& app) {
  // CLI11 converts an empty word to 0, a valid value of several options (--alpha-path 0: off).
  const CLI::Validator not_empty(
      [](std::string& value) { return value.empty() ? std::string("expected a number, found an empty value") : std::string(); }, "");
  for (CLI::App* sub : app.get_subcommands({})) {
    for (CLI::Option* option : sub->get_options()) {
      const std::string type = option->get_type_name();
      if (type == "INT" || type == "UINT" || type == "FLOAT") option->check(not_empty);
    }
  }
}

}  // namespace mfdc::cli
