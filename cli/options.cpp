#include "cli/options.h"

#include <fmt/format.h>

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
