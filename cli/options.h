#pragma once
// identify's options, shared by the commands that identify (identify, paper, and later batch).

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "core/csv_log.h"
#include "solvers/sindy.h"

namespace mfdc::cli {

struct IdentifyCliOptions {
  std::string time = "t";
  std::string states, inputs;  // comma-separated; empty: defaults
  std::string library = "paper";
  std::string target = "dynamics";
  double threshold = StlsqOptions{}.threshold;
  bool normalize = false;
  int max_sweeps = StlsqOptions{}.max_sweeps;
  double ridge = 0;
  int sg_window = IdentifyOptions{}.sg_window;
  int sg_order = IdentifyOptions{}.sg_order;
  std::string derivative = "central";
  std::string backend = "reduced";
  bool no_split = false;
  double t_end = 0;
  double time_tolerance = CsvReadOptions{}.time_step_tolerance;

  std::vector<std::string> States() const;
  std::vector<std::string> Inputs() const;
  CsvReadOptions CsvOptions() const;
  /// Validated options; throws InputError naming the option.
  IdentifyOptions Resolve() const;
};

void AddIdentifyOptions(CLI::App* sub, IdentifyCliOptions* o);

/// Comma-separated items, blanks trimmed, empty items dropped.
std::vector<std::string> SplitList(const std::string& s);

}  // namespace mfdc::cli
