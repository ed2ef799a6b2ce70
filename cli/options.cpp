#include "cli/options.h"

#include <fmt/format.h>
#include <sys/stat.h>

#include <cctype>
#include <charconv>
#include <cmath>

#include "core/error.h"

namespace mfdc::cli {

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

std::vector<std::string> IdentifyCliOptions::States() const { return SplitList(states); }
std::vector<std::string> IdentifyCliOptions::Inputs() const { return SplitList(inputs); }

CsvReadOptions IdentifyCliOptions::CsvOptions() const {
  CsvReadOptions csv;
  csv.time_column = time;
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
  o.sg_window = sg_window;
  o.sg_order = sg_order;
  o.derivative = ParseDerivativeMethod(derivative);
  o.split_at_input_jumps = !no_split;
  o.stlsq.threshold = threshold;
  o.stlsq.normalize_columns = normalize;
  o.stlsq.max_sweeps = max_sweeps;
  o.stlsq.ridge = ridge;
  o.stlsq.backend = ParseLeastSquaresBackend(backend);
  std::string error;
  if (!o.IsValid(&error)) throw InputError("--" + error);
  return o;
}

void AddIdentifyOptions(CLI::App* sub, IdentifyCliOptions* o) {
  sub->add_option("--time", o->time, "Name of the time column")->capture_default_str();
  sub->add_option("--states", o->states, "State columns, comma separated (default: all but time and inputs)");
  sub->add_option("--inputs", o->inputs, "Input columns, comma separated (default: columns starting with 'u')");
  sub->add_option("--library", o->library, "Candidate library: paper, or families const,poly:D,input,state*input,polyxu:D,trig:K")
      ->capture_default_str();
  sub->add_option("--target", o->target, "dynamics (eq. 10) or inputs (feedback law, eq. 11)")->capture_default_str();
  sub->add_option("--threshold", o->threshold, "Sparsification threshold lambda of Algorithm 1")->capture_default_str();
  sub->add_flag("--normalize-columns", o->normalize, "Threshold coefficients of unit-rms library columns");
  sub->add_option("--max-sweeps", o->max_sweeps, "Maximum threshold-and-refit sweeps")->capture_default_str();
  sub->add_option("--ridge", o->ridge, "Ridge weight of every least-squares fit")->capture_default_str();
  sub->add_option("--sg-window", o->sg_window, "Savitzky-Golay window 2M+1 (1: no smoothing)")->capture_default_str();
  sub->add_option("--sg-order", o->sg_order, "Savitzky-Golay polynomial order")->capture_default_str();
  sub->add_option("--derivative", o->derivative, "central (eq. 7 on the smoothed signal) or savgol")->capture_default_str();
  sub->add_option("--backend", o->backend, "Least squares: reduced (QR factor once), dense (Eigen QR), spqr (SuiteSparseQR)")
      ->capture_default_str();
  sub->add_flag("--no-split", o->no_split, "Do not cut the log into smooth segments at input jumps");
  sub->add_option("--t-end", o->t_end, "Use only samples with t <= T (0: all)")->capture_default_str();
  sub->add_option("--time-tolerance", o->time_tolerance, "Relative tolerance on the uniform time step")->capture_default_str();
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

}  // namespace mfdc::cli
