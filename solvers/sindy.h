#pragma once
// Identification, Section II of the paper end to end: measured states X (m x n) and inputs
// U (m x k) sampled every h -> Savitzky-Golay smoothing (eqs. 4-6) -> derivatives (eq. 7) ->
// candidate library Theta(X, U) (eqs. 8-9, 23) -> sparse regression Xdot = Theta Gamma (eq. 10)
// by Algorithm 1; or the feedback law U = Theta(X) Gamma_u (eqs. 11-12).
// Reference (docs/methods.md [1, 2]): Brunton, Proctor and Kutz 2016, SINDy, and its extension
// to inputs, SINDy with control (SINDYc), by the same authors, IFAC-PapersOnLine 2016.
//
// Input jumps: a held random input makes dx/dt jump at each switch; the log is cut there into
// smooth segments, each smoothed and differentiated on its own (edge windows fitted inside the
// segment), so no stencil straddles a jump. The sample at a switch starts the new segment: x is
// continuous there and its right derivative belongs to the new input value.

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "core/csv_log.h"
#include "core/input_hold.h"
#include "core/savitzky_golay_selection.h"
#include "core/sparse_model.h"
#include "solvers/ensemble.h"
#include "solvers/identification_data.h"
#include "solvers/penalized_regression.h"
#include "solvers/stlsq.h"
#include "solvers/trajectory_refinement.h"
#include "solvers/weak_form.h"
#include "core/termination.h"

namespace mfdc {

enum class DerivativeMethod {
  kCentralDifference,  // eq. (7) on the smoothed signal (the paper's choice)
  kSavitzkyGolay,      // the derivative of the fitted polynomial, directly
  kAuto,               // chosen with an automatic window (SavitzkyGolaySelectionOptions::choose_derivative),
                       // else central
};
template <>
struct EnumNames<DerivativeMethod> {
  static constexpr EnumName<DerivativeMethod> kTable[] = {{DerivativeMethod::kCentralDifference, "central"},
                                                          {DerivativeMethod::kSavitzkyGolay, "savgol"},
                                                          {DerivativeMethod::kAuto, "auto"}};
};

/// How the regression's rows are formed.
enum class Formulation {
  kStrong,  // rows are samples: Theta(x_i, u_i) Gamma = xdot_i with xdot from eq. (7) (the paper)
  kWeak,    // rows are windows: the equation integrated against test functions (solvers/weak_form.h)
};
template <>
struct EnumNames<Formulation> {
  static constexpr EnumName<Formulation> kTable[] = {{Formulation::kStrong, "strong"}, {Formulation::kWeak, "weak"}};
};

/// Which sparse regression solves Xdot = Theta Gamma on the reduced problem.
enum class SparseOptimizer {
  kStlsq,          // Algorithm 1 (solvers/stlsq.h)
  kLasso,          // the penalized family of solvers/penalized_regression.h
  kAdaptiveLasso,
  kElasticNet,
  kGroupLasso,
};
template <>
struct EnumNames<SparseOptimizer> {
  static constexpr EnumName<SparseOptimizer> kTable[] = {{SparseOptimizer::kStlsq, "stlsq"},
                                                         {SparseOptimizer::kLasso, "lasso"},
                                                         {SparseOptimizer::kAdaptiveLasso, "adaptive-lasso"},
                                                         {SparseOptimizer::kElasticNet, "elastic-net"},
                                                         {SparseOptimizer::kGroupLasso, "group-lasso"}};
};

enum class RegressionTarget {
  kStateDerivatives,  // eq. (10)
  kInputs,            // eq. (11): feedback-law identification, library over the states only
};
template <>
struct EnumNames<RegressionTarget> {
  static constexpr EnumName<RegressionTarget> kTable[] = {{RegressionTarget::kStateDerivatives, "dynamics"},
                                                          {RegressionTarget::kInputs, "inputs"}};
};

struct IdentifyOptions {
  /// Library spec (CandidateLibrary::FromSpec). Default "paper", eq. (23).
  std::string library = "paper";
  RegressionTarget target = RegressionTarget::kStateDerivatives;
  /// Savitzky-Golay window 2M+1 (1: no smoothing; 0: chosen from the data by generalized
  /// cross-validation, core/savitzky_golay_selection.h, order included) and polynomial order.
  /// Default 11 and 3: on clean data the filter then changes nothing the regression can see, and
  /// it removes rounding-level noise. (The command line's default is automatic.)
  int sg_window = 11;
  int sg_order = 3;
  SavitzkyGolaySelectionOptions sg_selection;  // sg_window = 0
  DerivativeMethod derivative = DerivativeMethod::kCentralDifference;
  /// Cut the log into smooth segments at input jumps (see above). Default true.
  bool split_at_input_jumps = true;
  double jump_ratio = 20.0;  // FindInputJumps' ratio
  Formulation formulation = Formulation::kStrong;
  WeakFormOptions weak;  // kWeak
  SparseOptimizer optimizer = SparseOptimizer::kStlsq;
  StlsqOptions stlsq;
  /// kLasso ... kGroupLasso (penalized.method is set from `optimizer`).
  PenalizedOptions penalized;
  /// >= 2: fit a regularization path of that many alphas (PenalizedPath) and keep the one of least
  /// BIC instead of penalized.alpha. 0: off.
  int alpha_path = 0;
  /// Bagging over row blocks and term dropout around the optimizer (solvers/ensemble.h).
  bool use_ensemble = false;
  EnsembleOptions ensemble;
  /// Output-error refinement of the sparse model against the measured states
  /// (solvers/trajectory_refinement.h); needs the data in memory (Identify, not the stream).
  bool refine = false;
  TrajectoryRefinementOptions refinement;
  /// How the inputs were applied between samples, for the weak form and the refinement
  /// (core/input_hold.h); kAuto: held when every input is piecewise constant, else linear.
  /// Resolved by Identify into weak.zero_order_hold and refinement.zero_order_hold.
  InputHold input_hold = InputHold::kAuto;
  /// Rows of the library evaluated at a time when streaming into the QR factor.
  int block_rows = 512;

  bool IsValid(std::string* error) const;
};

struct IdentifySummary {
  enum class Status {
    kIdentified,  // a model (the stage summaries below say how each stage ended)
    kFailed,      // no model: message says which stage failed and why
  };
  Status status = Status::kFailed;
  std::string message;
  Termination termination() const { return status == Status::kIdentified ? Termination::kSuccess : Termination::kFailure; }
  bool ok() const { return termination() != Termination::kFailure; }
  StlsqSummary stlsq;              // optimizer kStlsq (the ensemble's final refit otherwise)
  PenalizedSummary penalized;      // a penalized optimizer at one alpha
  PenalizedPathSummary path;        // alpha_path >= 2
  EnsembleSummary ensemble;        // use_ensemble
  WeakFormSummary weak;            // Formulation::kWeak
  SavitzkyGolaySelection sg_selection;  // sg_automatic
  TrajectoryRefinementSummary refinement;  // refine
  int sg_window = 0, sg_order = 0;     // as used
  bool sg_automatic = false;           // the window was chosen from the data (sg_selection says how)
  double sample_time = 0;              // h of the data
  InputHold input_hold = InputHold::kZeroOrderHold;  // as resolved (the weak form and the refinement)
  /// (column, unit) of the state and input columns whose header gave a unit (the streamed path).
  std::vector<std::pair<std::string, std::string>> units;
  /// Per target, sqrt(||Theta g - y||^2 / rows) of the final coefficients on the regression's rows.
  Eigen::VectorXd residual_rms;
  /// Per target: the residual rms of the least-squares fit on the whole library (the floor of
  /// any model on this library and data: noise plus what the library cannot express) and the rms
  /// of the target. IdentifyWarnings measures the model's residual against the first.
  Eigen::VectorXd full_residual_rms, target_rms;
  /// p x targets: that whole-library fit's coefficients and their block-jackknife standard
  /// errors (JackknifeStandardErrors over kJackknifeBlocks row blocks), for the threshold path's
  /// keep_significant_t and IdentifyWarnings' test of the dropped terms; empty unless
  /// options.stlsq.keep_significant_t > 0 with the STLSQ optimizer, no ensemble and at most
  /// kMaxJackknifeTerms terms, in memory (not streamed).
  Eigen::MatrixXd full_coefficients, full_standard_errors;
  Eigen::VectorXd term_rms;  // p: the rms of each library column over the regression's rows
  /// What a user should know about the model (IdentifyWarnings), also in the model's
  /// fit["warnings"].
  std::vector<std::string> warnings;
  /// p x targets: standard errors of the final coefficients: block-jackknife ones where the rows
  /// were factored in stretches (IdentificationStream::ExpectSamples), else the nominal
  /// LeastSquaresStandardErrors on the regression's factor; the refinement's own when it replaced
  /// the coefficients (empty, "unavailable", when it has none). standard_errors_kind says which.
  Eigen::MatrixXd standard_errors;
  std::string standard_errors_kind = "nominal-least-squares";
  Eigen::Index samples = 0;      // samples in the data
  Eigen::Index rows_used = 0;    // regression rows
  Eigen::Index input_jumps = 0;  // switches found in the inputs
  Eigen::Index segments = 0;     // smooth segments used
  Eigen::Index segments_too_short = 0;  // segments shorter than the window, skipped
  double seconds_smoothing = 0;  // smoothing + derivatives
  double seconds_library = 0;    // library evaluation + reduction to the QR factor
  double seconds_regression = 0; // Algorithm 1
  double seconds_reading = 0;    // reading the log (IdentifyCsvLogStreaming: every pass over it)
  double seconds_refinement = 0; // output-error refinement
};

/// The columns of a log an identification uses: names and their indices in the log's header, and
/// how the roles came about.
struct IdentificationColumns {
  std::vector<std::string> states, inputs;
  std::vector<Eigen::Index> state_columns, input_columns;
  std::string time;                 // the time column's name ("" without one)
  bool states_guessed = false;      // no --states: every column not the time nor an input
  bool inputs_guessed = false;      // no --inputs: the columns LooksLikeInput names
  std::vector<std::string> unused;  // columns that are neither the time, a state nor an input
  /// One line: "time 't', states [x1, x2], inputs [u]" and which of them were guessed.
  std::string Describe() const;
  /// Role doubts, one sentence each: the columns left out of the identification.
  std::vector<std::string> Warnings() const;
};

/// Whether a column's name says it is an input, for the guess without --inputs: it starts with
/// 'u' (u, u1, u_left), or, in any case and with an optional suffix of digits or '_'-separated
/// text, it is force, tau, torque, input, control, ctrl, cmd, command or action.
bool LooksLikeInput(const std::string& name);

/// Resolves the columns to identify against a log's header `names` (time column `time_index`, or
/// -1). Empty `states` means every column that is not the time and not an input; empty `inputs`
/// with `default_inputs` means every column LooksLikeInput names that is not a given state.
/// Throws InputError naming the file (`path`) for no state column, the time as a state, a column
/// that is both a state and an input, or a missing column.
IdentificationColumns SelectIdentificationColumns(const std::string& path, const std::vector<std::string>& names,
                                                  Eigen::Index time_index, std::vector<std::string> states,
                                                  std::vector<std::string> inputs, bool default_inputs = true);

/// Whether a sample at time t is used under --t-end: t <= t_end (1 + 1e-12), or always when
/// t_end <= 0. Rows are used up to the first one that is not.
inline bool WithinTimeEnd(double t, double t_end) { return t_end <= 0 || t <= t_end * (1 + 1e-12); }

/// Picks the named columns of a log (SelectIdentificationColumns). Rows with t > t_end are
/// dropped when t_end > 0 (WithinTimeEnd). Throws InputError naming the file.
IdentificationData SelectIdentificationData(const Log& log, std::vector<std::string> states,
                                            std::vector<std::string> inputs, bool default_inputs = true,
                                            double t_end = 0);

/// The checks Identify makes on its data before any work, for data of `samples` samples sampled
/// every h with `num_inputs` inputs: throws InputError naming `source` (or the option).
void CheckIdentificationData(const IdentifyOptions& options, const std::string& source, Eigen::Index samples,
                             double h, Eigen::Index num_inputs);

/// The pipeline of Identify fed the data a block of samples at a time; Identify feeds it the
/// whole data at once, IdentifyCsvLogStreaming (solvers/streaming_identify.h) a block of a log at
/// a time, so both run this one implementation.
///
/// Samples are held only until every regression row that needs them is done: a segment's rows are
/// cut into pieces, each smoothed (window 2M+1) and differentiated on its samples plus a margin of
/// M+1 on each side (clipped at the segment's ends, where the edge windows are fitted inside the
/// segment exactly as for a whole segment), so each row is computed from the same samples by the
/// same arithmetic whatever the blocks. A row is done once the samples up to M+1 past it are in and
/// no input jump can still fall before them (the jump decision at j waits for sample j+2). The
/// reduced backend folds each piece's library rows into a triangular factor (StreamingQr), merged
/// in data order, so memory is O(block + window + p^2) whatever the data's length; the dense and
/// sparse backends gather every row (memory O(data)). Pieces are processed in parallel.
class IdentificationStream {
 public:
  /// `input_max_abs` (inputs.size()): max |u| of each input over the whole data, for the jump
  /// floor (InputJumpFloor); a first pass over a log finds it. Throws InputError for bad options
  /// or a bad library spec.
  IdentificationStream(const IdentifyOptions& options, std::string source, double h, std::vector<std::string> states,
                       std::vector<std::string> inputs, const Eigen::Ref<const Eigen::VectorXd>& input_max_abs);
  ~IdentificationStream();
  IdentificationStream(const IdentificationStream&) = delete;
  IdentificationStream& operator=(const IdentificationStream&) = delete;

  /// Appends the next samples: X (rows x states), U (rows x inputs).
  void Append(const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& U);
  /// Ends a stretch (IdentificationData::stretch_starts): the next samples start a new one, cut as
  /// at an input jump, except that the last sample before the cut keeps its row (it ends its data,
  /// as the last sample of the whole data does). No-op before any sample or right after a cut.
  void EndStretch();
  /// The number of samples the data will have, when known before it (the log's size): the rows
  /// are then also factored in kJackknifeBlocks stretches of samples, for the block-jackknife
  /// errors of the whole library's fit (IdentifySummary::full_standard_errors) that the threshold
  /// path's keep_significant_t and IdentifyWarnings use, when the options want them. Call before
  /// the first Append.
  void ExpectSamples(Eigen::Index total);
  /// Ends the data and runs Algorithm 1; same contract as Identify. Call once.
  bool Finish(SparseModel* model, IdentifySummary* summary);

  Eigen::Index samples() const;
  /// The most samples held at once (a measure of the memory used beyond the factor).
  Eigen::Index max_held_samples() const;

 private:
  struct State;
  std::unique_ptr<State> s_;
};

/// The automatic Savitzky-Golay choice looks at a log's first rows only (bounded memory and time
/// for a log of any length; a sensor's noise does not change along its log), so a log read in
/// blocks gets the same choice as in memory.
constexpr Eigen::Index kSavitzkyGolaySelectionRows = Eigen::Index{1} << 19;

/// Resolves an automatic Savitzky-Golay choice (options->sg_window == 0) on the first
/// kSavitzkyGolaySelectionRows rows of the states X (m x n) and inputs U: segments cut at input
/// jumps when options->split_at_input_jumps and at `stretch_starts`, then SelectSavitzkyGolay; writes the window and
/// order into *options. No-op otherwise.
void ResolveSavitzkyGolay(IdentifyOptions* options, const Eigen::Ref<const Eigen::MatrixXd>& X,
                          const Eigen::Ref<const Eigen::MatrixXd>& U, SavitzkyGolaySelection* selection,
                          const std::vector<Eigen::Index>& stretch_starts = {});

/// Runs the pipeline: the automatic Savitzky-Golay choice when asked, the strong (through
/// IdentificationStream) or weak formulation, the optimizer, and the trajectory refinement when
/// asked. The data is cut at data.stretch_starts (each stretch its own segments; the weak form's
/// windows inside one stretch; refinement refused with more than one stretch). Returns false with summary->message (and no model) on numerical trouble
/// (a rank-deficient library); throws InputError on bad options or too little data.
bool Identify(const IdentifyOptions& options, const IdentificationData& data, SparseModel* model,
              IdentifySummary* summary);

/// The significance of a term in the whole library's fit, |g_j| / se_j with block-jackknife errors
/// over kJackknifeBlocks blocks, above which the command line's threshold auto keeps it
/// (StlsqOptions::keep_significant_t) and IdentifyWarnings reports it dropped: at 19 degrees of
/// freedom |t| > 5 has probability 8e-5 under a zero coefficient (at 4 a short noisy log kept a
/// spurious x1*x2 at |t| 4.3).
inline constexpr double kSignificantT = 5;
inline constexpr int kJackknifeBlocks = 20;

/// The doubts about a fitted model, one sentence each: no active term; a dynamics library with no
/// term in the inputs although there are inputs; an input no active term uses; a target whose
/// residual rms the residual rule of the threshold path (ResidualAccepted with options.stlsq's
/// tolerance and floor) rejects against summary.full_residual_rms (a term is likely missing).
/// And a dropped term that the whole library's least-squares fit holds significant: nominal
/// |g_j / se_j| > options.stlsq.keep_significant_t in summary.full_coefficients /
/// full_standard_errors, carrying more than the residual floor of the target (|g_j| rms(theta_j) >
/// residual_floor rms(y_k)): the path keeps such terms, so this is said only when the path found
/// no acceptable model with them.
/// Identify stores them in summary->warnings and the model's fit["warnings"].
std::vector<std::string> IdentifyWarnings(const IdentifyOptions& options, const SparseModel& model,
                                          const IdentifySummary& summary);

/// Simulates a dynamics model from the first state of each stretch of the data under its inputs and returns the RMS
/// error of each state over the whole trajectory (infinite when the simulation diverges).
Eigen::VectorXd SimulationRmse(const SparseModel& model, const IdentificationData& data, Eigen::MatrixXd* simulated = nullptr);

}  // namespace mfdc
