#include "solvers/experiment_logs.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "core/csv_parsing.h"
#include "core/echo.h"
#include "core/error.h"
#include "core/input_jumps.h"
#include "solvers/sindy.h"

namespace mfdc {

namespace {

// The cubic (or lower, with fewer samples) through samples [a, b] of `values` (at most 4 of them,
// the nearest to tau inside [lo, hi]) at times t, evaluated at tau. j: the last sample <= tau.
double Interpolate(const Eigen::Ref<const Eigen::VectorXd>& t, const double* values, Eigen::Index stride,
                   Eigen::Index j, Eigen::Index lo, Eigen::Index hi, double tau) {
  Eigen::Index a = std::max(lo, j - 1);
  Eigen::Index b = std::min(hi, a + 3);
  a = std::max(lo, b - 3);
  double sum = 0;
  for (Eigen::Index i = a; i <= b; ++i) {
    double w = 1;
    for (Eigen::Index q = a; q <= b; ++q)
      if (q != i) w *= (tau - t[q]) / (t[i] - t[q]);
    sum += w * values[i * stride];
  }
  return sum;
}

std::string UnitOf(const LogHeader& log, std::size_t column) {
  return column < log.units.size() ? log.units[column] : std::string();
}

bool Has(const LogHeader& log, const std::string& name) {
  return std::find(log.names.begin(), log.names.end(), name) != log.names.end();
}

}  // namespace

LogHeader LogHeader::Of(const Log& log) { return {log.path, log.names, log.units, log.time_index, log.step}; }

void CheckSameAgentLog(const LogHeader& first, const LogHeader& log) {
  const double h = first.step;
  for (std::size_t c = 0; c < first.names.size(); ++c) {
    if (!Has(log, first.names[c])) {
      throw InputError(fmt::format("{}: no column '{}', which {} has: several logs of one agent need the same columns "
                                   "(columns: {})",
                                   log.path, Echo(first.names[c]), first.path, csv::JoinNames(log.names)));
    }
    const auto at = static_cast<std::size_t>(std::find(log.names.begin(), log.names.end(), first.names[c]) - log.names.begin());
    const std::string unit = UnitOf(log, at);
    if (unit != UnitOf(first, c)) {
      throw InputError(fmt::format("{}: column '{}' is in [{}], in {} it is in [{}]: several logs of one agent need "
                                   "the same units",
                                   log.path, Echo(first.names[c]), Echo(unit), first.path, Echo(UnitOf(first, c))));
    }
  }
  for (const std::string& name : log.names) {
    if (!Has(first, name)) {
      throw InputError(fmt::format("{}: column '{}' is not in {}: several logs of one agent need the same columns "
                                   "(columns of {}: {})",
                                   log.path, Echo(name), first.path, first.path, csv::JoinNames(first.names)));
    }
  }
  if (log.time_index < 0 || log.names[static_cast<std::size_t>(log.time_index)] !=
                                first.names[static_cast<std::size_t>(first.time_index)]) {
    throw InputError(fmt::format("{}: time column '{}', but {} has '{}' (CsvReadOptions::time_column names one for all logs)", log.path,
                                 log.time_index < 0 ? "" : Echo(log.names[static_cast<std::size_t>(log.time_index)]),
                                 first.path, Echo(first.names[static_cast<std::size_t>(first.time_index)])));
  }
  if (log.step > csv::kJitterFactor * h || log.step * csv::kJitterFactor < h) {
    throw InputError(fmt::format("{}: sample time {} s, but {} has {} s: several logs of one agent need sample times "
                                 "within a factor of {} (they are resampled onto the first's)",
                                 log.path, log.step, first.path, h, csv::kJitterFactor));
  }
}

void ResampleStretch(const Eigen::Ref<const Eigen::VectorXd>& t, const Eigen::Ref<const Eigen::MatrixXd>& X,
                     const Eigen::Ref<const Eigen::MatrixXd>& U, const std::vector<Eigen::Index>& jumps, double h,
                     std::vector<Eigen::MatrixXd>* X_runs, std::vector<Eigen::MatrixXd>* U_runs,
                     std::vector<Eigen::VectorXd>* t_runs) {
  const Eigen::Index m = t.size();
  X_runs->clear();
  U_runs->clear();
  if (t_runs) t_runs->clear();
  for (std::size_t run = 0; run <= jumps.size(); ++run) {
    const Eigen::Index run_begin = run == 0 ? 0 : jumps[run - 1];
    const Eigen::Index run_last = run < jumps.size() ? jumps[run] - 1 : m - 1;
    // The state is smooth up to the switching sample, the input only before it; the run's grid
    // starts at its switch and stops before the next (at the last sample for the last run).
    const Eigen::Index x_hi = std::min(m - 1, run_last + 1);
    const double t_stop = run < jumps.size() ? t[x_hi] : t[m - 1];
    Eigen::Index rows = static_cast<Eigen::Index>(std::floor((t_stop - t[run_begin]) / h * (1 + 1e-9))) + 1;
    if (run < jumps.size() && t[run_begin] + static_cast<double>(rows - 1) * h >= t_stop - 1e-9 * h) --rows;
    rows = std::max<Eigen::Index>(rows, 1);
    Eigen::MatrixXd Xr(rows, X.cols()), Ur(rows, U.cols());
    Eigen::VectorXd tr(rows);
    Eigen::Index j = run_begin;  // last sample at or before tau
    for (Eigen::Index i = 0; i < rows; ++i) {
      const double tau = std::min(t[run_begin] + static_cast<double>(i) * h, t[x_hi]);
      tr[i] = tau;
      while (j < run_last && t[j + 1] <= tau) ++j;
      for (Eigen::Index c = 0; c < X.cols(); ++c) {
        Xr(i, c) = Interpolate(t, X.data() + c * X.outerStride(), 1, j, run_begin, x_hi, tau);
      }
      for (Eigen::Index c = 0; c < U.cols(); ++c) {
        Ur(i, c) = Interpolate(t, U.data() + c * U.outerStride(), 1, j, run_begin, run_last, tau);
      }
    }
    X_runs->push_back(std::move(Xr));
    U_runs->push_back(std::move(Ur));
    if (t_runs) t_runs->push_back(std::move(tr));
  }
}

ExperimentData GatherExperimentLogs(const std::vector<Log>& logs, std::vector<std::string> states,
                                    std::vector<std::string> inputs, bool default_inputs, double t_end,
                                    double jump_ratio) {
  if (logs.empty()) throw InputError("no CSV log to identify from");
  const Log& first = logs.front();
  ExperimentData out;
  out.columns = SelectIdentificationColumns(first.path, first.names, first.time_index, std::move(states),
                                            std::move(inputs), default_inputs);
  const IdentificationColumns& columns = out.columns;
  out.logs = static_cast<Eigen::Index>(logs.size());
  const double h = first.step;
  std::vector<Eigen::MatrixXd> xs, us;
  std::vector<Eigen::VectorXd> ts;
  Eigen::Index total = 0;
  for (const Log& log : logs) {
    if (&log != &first) CheckSameAgentLog(LogHeader::Of(first), LogHeader::Of(log));
    std::vector<Eigen::Index> sc, ic;
    for (const auto& s : columns.states) sc.push_back(log.Column(s));
    for (const auto& u : columns.inputs) ic.push_back(log.Column(u));
    const auto t = log.Time();
    Eigen::Index rows = log.rows();
    if (t_end > 0) {
      rows = 0;
      while (rows < t.size() && WithinTimeEnd(t[rows], t_end)) ++rows;
    }
    // Stretches [a, b) between the gaps.
    std::vector<Eigen::Index> cuts{0};
    for (const Eigen::Index g : log.gaps)
      if (g < rows) cuts.push_back(g);
    cuts.push_back(rows);
    out.gaps += static_cast<Eigen::Index>(cuts.size()) - 2;
    const bool same_grid = log.uniform && !csv::StepIsNonUniform(log.step, h, 1e-9);
    if (!log.uniform) out.max_step_deviation = std::max(out.max_step_deviation, log.max_step_deviation);
    for (std::size_t s = 0; s + 1 < cuts.size(); ++s) {
      const Eigen::Index a = cuts[s], len = cuts[s + 1] - a;
      if (len == 0) continue;
      Eigen::MatrixXd X(len, static_cast<Eigen::Index>(sc.size())), U(len, static_cast<Eigen::Index>(ic.size()));
      for (std::size_t c = 0; c < sc.size(); ++c) X.col(static_cast<Eigen::Index>(c)) = log.values.col(sc[c]).segment(a, len);
      for (std::size_t c = 0; c < ic.size(); ++c) U.col(static_cast<Eigen::Index>(c)) = log.values.col(ic[c]).segment(a, len);
      // A stretch already on the grid of step h (every step within the reader's tolerance) is
      // used as logged.
      bool on_grid = same_grid;
      if (!on_grid && len >= 2) {
        on_grid = true;
        for (Eigen::Index k = a + 1; k < a + len && on_grid; ++k) on_grid = !csv::StepIsNonUniform(t[k] - t[k - 1], h, 1e-3);
      }
      auto add = [&](Eigen::MatrixXd&& x, Eigen::MatrixXd&& u, Eigen::VectorXd&& times) {
        if (total > 0) out.data.stretch_starts.push_back(total);
        total += x.rows();
        xs.push_back(std::move(x));
        us.push_back(std::move(u));
        ts.push_back(std::move(times));
      };
      if (!on_grid && len >= 2) {
        // Each run between input jumps on its own grid, a stretch of its own.
        std::vector<Eigen::MatrixXd> x_runs, u_runs;
        std::vector<Eigen::VectorXd> t_runs;
        ResampleStretch(t.segment(a, len), X, U, U.cols() > 0 ? FindInputJumps(U, jump_ratio) : std::vector<Eigen::Index>{},
                        h, &x_runs, &u_runs, &t_runs);
        for (std::size_t r = 0; r < x_runs.size(); ++r) add(std::move(x_runs[r]), std::move(u_runs[r]), std::move(t_runs[r]));
        ++out.resampled_stretches;
      } else {
        add(std::move(X), std::move(U), t.segment(a, len));
      }
    }
  }
  IdentificationData& d = out.data;
  d.source = first.path;
  if (logs.size() > 1) d.source += fmt::format(" (+{} more logs)", logs.size() - 1);
  d.h = h;
  d.X.resize(total, static_cast<Eigen::Index>(columns.states.size()));
  d.U.resize(total, static_cast<Eigen::Index>(columns.inputs.size()));
  out.times.resize(total);
  Eigen::Index at = 0;
  for (std::size_t s = 0; s < xs.size(); ++s) {
    d.X.middleRows(at, xs[s].rows()) = xs[s];
    d.U.middleRows(at, us[s].rows()) = us[s];
    out.times.segment(at, xs[s].rows()) = ts[s];
    at += xs[s].rows();
  }
  d.states = columns.states;
  d.inputs = columns.inputs;
  for (std::size_t c = 0; c < first.names.size(); ++c)
    if (c < first.units.size() && !first.units[c].empty()) out.units[first.names[c]] = first.units[c];
  return out;
}

}  // namespace mfdc
