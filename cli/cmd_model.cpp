// mfdc show | predict: a saved model used on its own, outside the study commands.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string_view>

#include "cli/commands.h"
#include "cli/options.h"
#include "core/csv_log.h"
#include "core/echo.h"
#include "core/error.h"
#include "core/sparse_model.h"

namespace mfdc::cli {

namespace {

SparseModel LoadDynamics(const std::string& path) {
  SparseModel m = SparseModel::Load(path);
  if (m.kind() != SparseModel::Kind::kDynamics) throw InputError(fmt::format("{}: a feedback law, not a dynamics model", path));
  return m;
}

// The longest line show prints of one equation or field; longer ones are cut, saying their size.
constexpr std::size_t kMaxShownLine = 100000;

std::string Scalar(const nlohmann::json& j) {
  if (j.is_number_float()) return fmt::format("{:.6g}", j.get<double>());
  if (j.is_string()) return j.get<std::string>();
  return j.dump();
}

}  // namespace

Command AddShowCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("show", "Print a saved model: equations, roles, fit summary, standard errors");
  sub->footer("Example:\n  mfdc show models/osc1.json");
  auto path = std::make_shared<std::string>();
  sub->add_option("model", *path, "Model JSON")->required();
  return [=] {
    const SparseModel m = SparseModel::Load(*path);
    std::string text;  // printed line by line through Echo: names and fit fields are the file's text
    text += fmt::format("{}: {} model, {} active terms\n", *path,
                        m.kind() == SparseModel::Kind::kDynamics ? "dynamics" : "feedback-law", m.NumActiveTerms());
    text += fmt::format("states: {}\ninputs: {}\n", fmt::join(m.states(), ", "), m.inputs().empty() ? "(none)" : fmt::format("{}", fmt::join(m.inputs(), ", ")));
    const auto roles = m.fit.find("roles");
    if (roles != m.fit.end() && roles->is_object() && roles->contains("time")) {
      // Free-form fields: one of another type (a hand-edited model) is shown as absent.
      const auto& t = (*roles)["time"];
      const auto guessed = roles->find("guessed");
      const bool was_guessed = guessed != roles->end() && guessed->is_boolean() && guessed->get<bool>();
      text += fmt::format("time column: {}{}\n", t.is_string() ? t.get<std::string>() : std::string("(none)"),
                          was_guessed ? " (roles guessed from the column names)" : "");
    }
    std::string equations = m.Equations();
    if (!equations.empty() && equations.back() != '\n') equations += '\n';
    text += fmt::format("\n{}", equations);
    const auto se = m.fit.find("standard_errors");
    if (se != m.fit.end() && se->is_object()) {
      const auto kind = m.fit.find("standard_errors_kind");
      text += fmt::format("\nstandard errors ({}):\n", kind != m.fit.end() && kind->is_string() ? kind->get<std::string>() : "least squares");
      for (const auto& [target, terms] : se->items()) {
        if (!terms.is_object()) continue;
        for (const auto& [term, value] : terms.items()) {
          text += fmt::format("  d{}/dt  {:<12} {}  (coefficient {:.6g})\n", target, term, Scalar(value), m.Coefficient(target, term));
        }
      }
    }
    text += "\nfit:\n";
    for (const auto& [key, value] : m.fit.items()) {
      if (key == "standard_errors" || key == "standard_errors_kind" || key == "warnings") continue;
      if (value.is_object()) continue;
      text += fmt::format("  {:<22} {}\n", key, value.is_array() ? value.dump() : Scalar(value));
    }
    const auto warnings = m.fit.find("warnings");
    if (warnings != m.fit.end() && warnings->is_array()) {
      for (const auto& w : *warnings) text += fmt::format("warning: {}\n", Scalar(w));
    }
    for (std::string_view rest = text; !rest.empty();) {
      const size_t end = std::min(rest.find('\n'), rest.size());
      fmt::print("{}\n", Echo(rest.substr(0, end), kMaxShownLine));
      rest.remove_prefix(std::min(end + 1, rest.size()));
    }
    return 0;
  };
}

namespace {

struct PredictArgs {
  std::string model, x0, input_log, input_const, time, out;
  double t_end = 0, step = 0.01;
  int substeps = 1;
};

// The sample times, the inputs (rows x k) and the step that drive predict's simulation.
struct DrivingInput {
  Eigen::VectorXd t;
  Eigen::MatrixXd U;
  double h = 0;
};

// --input LOG.csv: the log's times and the model's input columns, up to --t-end when given.
DrivingInput InputFromLog(const PredictArgs& a, const SparseModel& m) {
  CsvReadOptions csv;
  csv.time_column = a.time;
  const Log log = ReadCsvLog(a.input_log, csv);
  Eigen::Index rows = log.rows();
  if (a.t_end > 0) {
    const auto time = log.Time();
    while (rows > 2 && time[rows - 1] > time[0] + a.t_end * (1 + 1e-12)) --rows;
  }
  return {log.Time().head(rows), log.Select(m.inputs()).topRows(rows), log.step};
}

// --input-const U (or none for a model without inputs) over --t-end at --step.
DrivingInput ConstantInput(const PredictArgs& a, const SparseModel& m) {
  const auto k = static_cast<Eigen::Index>(m.inputs().size());
  if (k > 0 && a.input_const.empty()) {
    throw InputError(fmt::format("{}: the model has inputs ({}): give --input LOG.csv or --input-const U", a.model,
                                 fmt::join(m.inputs(), ", ")));
  }
  if (!(a.t_end > 0 && std::isfinite(a.t_end))) throw InputError(fmt::format("--t-end {}: expected a time > 0", a.t_end));
  if (!(a.step > 0 && std::isfinite(a.step))) throw InputError(fmt::format("--step {}: expected a time > 0", a.step));
  const double samples = std::floor(a.t_end / a.step + 1e-9) + 1;
  if (samples > 1e8) throw InputError(fmt::format("--t-end {} / --step {}: {:.3g} samples, more than 1e8", a.t_end, a.step, samples));
  const auto rows = static_cast<Eigen::Index>(samples);
  DrivingInput input{Eigen::VectorXd::LinSpaced(rows, 0, static_cast<double>(rows - 1) * a.step), Eigen::MatrixXd::Zero(rows, k),
                     a.step};
  if (k > 0) {
    const std::vector<double> u = ParseNumberList(a.input_const, "--input-const");
    if (static_cast<Eigen::Index>(u.size()) != k) {
      throw InputError(fmt::format("--input-const {}: expected {} values, one per input ({})", a.input_const.substr(0, 60), k,
                                   fmt::join(m.inputs(), ", ")));
    }
    for (Eigen::Index c = 0; c < k; ++c) input.U.col(c).setConstant(u[static_cast<size_t>(c)]);
  }
  return input;
}

}  // namespace

Command AddPredictCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("predict", "Simulate a saved model from an initial state under a given input");
  sub->footer(
      "Examples:\n"
      "  mfdc predict models/osc1.json --x0 1,0 --input-const 0.5 --t-end 10 --out pred.csv\n"
      "  mfdc predict models/osc1.json --x0 1,0 --input logs/osc1.csv --out pred.csv");
  auto a = std::make_shared<PredictArgs>();
  sub->add_option("model", a->model, "Model JSON")->required();
  sub->add_option("--x0", a->x0, "Initial state X1,X2,... (one value per state)")->required();
  auto* log_option = sub->add_option("--input", a->input_log, "CSV log whose time and input columns drive the model (held over each sample)");
  auto* const_option = sub->add_option("--input-const", a->input_const, "A constant input U1,U2,... (one value per input)");
  log_option->excludes(const_option);
  sub->add_option("--time", a->time, "The log's time column (default: t, time or timestamp, in any case)");
  sub->add_option("--t-end", a->t_end, "With --input-const: the simulated time [s] (required); with --input: stop there (default: the whole log)");
  sub->add_option("--step", a->step, "With --input-const: the sample time of the output [s]")->capture_default_str();
  sub->add_option("--substeps", a->substeps, "RK4 steps per sample")->capture_default_str();
  sub->add_option("--out", a->out, "CSV to write: t, the states, the inputs")->required();
  return [=] {
    const SparseModel m = LoadDynamics(a->model);
    const auto n = static_cast<Eigen::Index>(m.states().size()), k = static_cast<Eigen::Index>(m.inputs().size());
    const std::vector<double> x0 = ParseNumberList(a->x0, "--x0");
    if (static_cast<Eigen::Index>(x0.size()) != n) {
      throw InputError(fmt::format("--x0 {}: expected {} values, one per state ({})", a->x0.substr(0, 60), n, fmt::join(m.states(), ", ")));
    }
    if (a->substeps < 1 || a->substeps > 1000) throw InputError(fmt::format("--substeps {}: expected 1 to 1000", a->substeps));
    const DrivingInput input = a->input_log.empty() ? ConstantInput(*a, m) : InputFromLog(*a, m);
    const Eigen::VectorXd& t = input.t;
    const Eigen::MatrixXd& U = input.U;
    Eigen::Index diverged_at = -1;
    const Eigen::MatrixXd X =
        m.Simulate(Eigen::Map<const Eigen::VectorXd>(x0.data(), n), U, input.h, a->substeps, &diverged_at);
    if (diverged_at >= 0) {
      throw NumericalError(fmt::format("{}: the model diverges at t = {:.6g} s under this input; nothing written", a->model,
                                       t[diverged_at]));
    }
    Eigen::MatrixXd out(t.size(), 1 + n + k);
    out.col(0) = t;
    out.middleCols(1, n) = X;
    out.rightCols(k) = U;
    std::vector<std::string> names = {"t"};
    names.insert(names.end(), m.states().begin(), m.states().end());
    names.insert(names.end(), m.inputs().begin(), m.inputs().end());
    WriteCsvLog(a->out, names, out);
    fmt::print("{}: {} samples of {} from t = {:g} to {:g} s\n", a->out, t.size(), fmt::join(m.states(), ", "), t[0], t[t.size() - 1]);
    return 0;
  };
}

}  // namespace mfdc::cli
