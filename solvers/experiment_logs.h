#pragma once
// Real loggers' CSV for identification: jittered time stamps, gaps, and several logs (experiments)
// of one agent, turned into one IdentificationData on a uniform grid with its stretch breaks.
//
// A stretch is a run of samples without a gap (a step longer than csv::kJitterFactor median
// steps) inside one log. Each stretch becomes a run of the data; the pipeline (solvers/sindy.h)
// cuts the data at each stretch start as at an input jump, so no smoothing window, derivative or
// weak-form window spans two stretches.
//
// Jitter (steps within a factor of 2 of the median, CsvReadOptions::irregular_time) is resampled
// onto uniform grids of step h (the log's mean step over its stretches), one per run between
// input jumps starting at the switch, by a cubic through the 4 nearest samples
// (Lagrange form on the actual times). Its error, |x''''| h^4 / 24 times a factor below 1 for
// steps within a factor of 2, is below the Savitzky-Golay filter's own bias (of order
// |x''''| (M h)^4 for window 2M + 1) for any window wider than 3; on noisy data it averages
// neighbours (weights of squares summing to at most 1), so it adds no noise. The stencil never
// crosses an input jump (FindInputJumps on the stretch): the state's cubic uses the samples of the
// jump-free run up to and including the switching sample (x is continuous and smooth there),
// the input's those before it, so a held input is resampled exactly and switches at its logged
// time. (Each run is then a stretch of its own; fit.input_jumps does not count these.) A held input is taken to switch at a logged
// sample (as a controller logs the tick at which it applies a new value): a switch between two
// samples cannot be placed better than a step, whatever the reading.

#include <Eigen/Core>
#include <map>
#include <string>
#include <vector>

#include "core/csv_log.h"
#include "solvers/identification_data.h"
#include "solvers/sindy.h"

namespace mfdc {

/// The data of several logs of one agent and how it was formed.
struct ExperimentData {
  IdentificationData data;  // X, U of every stretch, stacked in log order; h the common step;
                            // data.stretch_starts where each stretch after the first starts
  IdentificationColumns columns;  // the roles, as SelectIdentificationColumns chose them on the first log
  Eigen::VectorXd times;          // the time of each row of data: as logged, or its resampled grid time
  Eigen::Index logs = 0;
  Eigen::Index gaps = 0;                // gaps inside the logs (each starts a stretch)
  Eigen::Index resampled_stretches = 0; // stretches with jitter, resampled onto the grid
  double max_step_deviation = 0;        // the largest |step - median| / median of a jittered log
  std::map<std::string, std::string> units;  // column -> unit, for the columns with one
};

/// What identifies a log as one of an agent's experiments: its columns, their units, its time
/// column and sample time (Log's, or a log read in blocks: CsvBlockReader and ScanCsvLog).
struct LogHeader {
  std::string path;
  std::vector<std::string> names, units;  // units: one per name ("" for none) or empty
  Eigen::Index time_index = -1;
  double step = 0;

  static LogHeader Of(const Log& log);
};

/// Throws InputError naming log.path unless `log` is like `first`: the same columns in any order,
/// the same units and time column, a sample time within a factor csv::kJitterFactor of first's.
void CheckSameAgentLog(const LogHeader& first, const LogHeader& log);

/// Picks the named columns (SelectIdentificationColumns on the first log) of every log, drops
/// rows with t > t_end (t_end > 0), cuts each log at its gaps and resamples jittered stretches
/// onto the sample time h of the first log (its mean step when uniform, its median step
/// otherwise). Throws InputError naming the file and the column for a log whose columns differ
/// from the first's (same names in any order; same units), and naming the file for a log whose
/// median step differs from h by more than a factor of 2 (csv::kJitterFactor). `jump_ratio` is
/// FindInputJumps' (IdentifyOptions::jump_ratio).
ExperimentData GatherExperimentLogs(const std::vector<Log>& logs, std::vector<std::string> states,
                                    std::vector<std::string> inputs, bool default_inputs = true, double t_end = 0,
                                    double jump_ratio = 20.0);

/// Resamples one stretch of samples at increasing times t (m), as described above, run by run:
/// `jumps` are the input jumps of U (FindInputJumps), and the run starting at sample s (0 or a
/// jump) is resampled onto t[s] + i h, i = 0 .. while before the next jump's sample (the last run:
/// while <= t[m-1]), so every switch is a grid time and each run becomes a stretch of its own.
/// X (m x n), U (m x k); sets one pair of matrices per run (and, when t_runs is given, the grid
/// times of each run's rows).
void ResampleStretch(const Eigen::Ref<const Eigen::VectorXd>& t, const Eigen::Ref<const Eigen::MatrixXd>& X,
                     const Eigen::Ref<const Eigen::MatrixXd>& U, const std::vector<Eigen::Index>& jumps, double h,
                     std::vector<Eigen::MatrixXd>* X_runs, std::vector<Eigen::MatrixXd>* U_runs,
                     std::vector<Eigen::VectorXd>* t_runs = nullptr);

}  // namespace mfdc
