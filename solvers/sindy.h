#pragma once
// Identification, Section II of the paper end to end: measured states X (m x n) and inputs
// U (m x k) sampled every h -> Savitzky-Golay smoothing (eqs. 4-6) -> derivatives (eq. 7) ->
// candidate library Theta(X, U) (eqs. 8-9, 23) -> sparse regression Xdot = Theta Gamma (eq. 10)
// by Algorithm 1; or the feedback law U = Theta(X) Gamma_u (eqs. 11-12).
//
// Input jumps: a held random input makes dx/dt jump at each switch; the log is cut there into
// smooth segments, each smoothed and differentiated on its own (edge windows fitted inside the
// segment), so no stencil straddles a jump. The sample at a switch starts the new segment: x is
// continuous there and its right derivative belongs to the new input value.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/csv_log.h"
#include "core/sparse_model.h"
#include "solvers/stlsq.h"

namespace mfdc {

enum class DerivativeMethod {
  kCentralDifference,  // eq. (7) on the smoothed signal (the paper's choice)
  kSavitzkyGolay,      // the derivative of the fitted polynomial, directly
};
DerivativeMethod ParseDerivativeMethod(const std::string& name);  // "central" | "savgol"

enum class RegressionTarget {
  kStateDerivatives,  // eq. (10)
  kInputs,            // eq. (11): feedback-law identification, library over the states only
};

struct IdentifyOptions {
  /// Library spec (CandidateLibrary::FromSpec). Default "paper", eq. (23).
  std::string library = "paper";
  RegressionTarget target = RegressionTarget::kStateDerivatives;
  /// Savitzky-Golay window 2M+1 (1: no smoothing) and polynomial order. Default 11 and 3: on
  /// clean data the filter then changes nothing the regression can see, and it removes
  /// rounding-level noise.
  int sg_window = 11;
  int sg_order = 3;
  DerivativeMethod derivative = DerivativeMethod::kCentralDifference;
  /// Cut the log into smooth segments at input jumps (see above). Default true.
  bool split_at_input_jumps = true;
  double jump_ratio = 20.0;  // FindInputJumps' ratio
  StlsqOptions stlsq;
  /// Rows of the library evaluated at a time when streaming into the QR factor.
  int block_rows = 512;

  bool IsValid(std::string* error) const;
};

struct IdentifySummary {
  bool ok = false;
  std::string message;
  StlsqSummary stlsq;
  Eigen::Index samples = 0;      // samples in the data
  Eigen::Index rows_used = 0;    // regression rows
  Eigen::Index input_jumps = 0;  // switches found in the inputs
  Eigen::Index segments = 0;     // smooth segments used
  Eigen::Index segments_too_short = 0;  // segments shorter than the window, skipped
  double seconds_smoothing = 0;  // smoothing + derivatives
  double seconds_library = 0;    // library evaluation + reduction to the QR factor
  double seconds_regression = 0; // Algorithm 1
};

/// The data of one identification: uniformly sampled states and inputs with their names.
struct IdentificationData {
  std::string source;  // for messages (a file name)
  double h = 0;
  Eigen::MatrixXd X;   // m x n
  Eigen::MatrixXd U;   // m x k
  std::vector<std::string> states, inputs;
};

/// Picks the named columns of a log. Empty `states` means every column that is not the time and
/// not an input; empty `inputs` with `default_inputs` means every column whose name starts with
/// 'u'. Rows with t > t_end are dropped when t_end > 0. Throws InputError naming the file.
IdentificationData SelectIdentificationData(const Log& log, std::vector<std::string> states,
                                            std::vector<std::string> inputs, bool default_inputs = true,
                                            double t_end = 0);

/// Runs the pipeline. Returns false with summary->message (and no model) on numerical trouble
/// (a rank-deficient library); throws InputError on bad options or too little data.
bool Identify(const IdentifyOptions& options, const IdentificationData& data, SparseModel* model,
              IdentifySummary* summary);

/// Simulates a dynamics model from the data's first state under its inputs and returns the RMS
/// error of each state over the whole trajectory (infinite when the simulation diverges).
Eigen::VectorXd SimulationRmse(const SparseModel& model, const IdentificationData& data, Eigen::MatrixXd* simulated = nullptr);

}  // namespace mfdc
