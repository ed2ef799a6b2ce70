#pragma once
// Output-error refinement of an identified sparse model: starting from a model of eq. (10)
// (typically Algorithm 1's), adjust its ACTIVE coefficients so that the model's simulated
// trajectory matches the measured states, instead of the derivative-regression fit of eq. (10).
// The regression sees noise amplified by differentiation; the trajectory error sees the raw
// measurement noise, so on noisy logs this is the (Gaussian) maximum-likelihood estimate of the
// coefficients given the sparsity pattern.
//
// Model and simulation. f(x, u) = Gamma^T theta(x, u) over the active terms only, simulated as
// the logs are produced (core/scenario.h SimulateAgent, SparseModel::Simulate): one classical RK4
// step of length h per sample with the input held at its sample value (zero-order hold),
//   x_{i+1} = Phi(x_i, u_i; gamma),  Phi = the RK4 map of dx/dt = f(x, u_i) over [t_i, t_i + h];
// or, for a smooth input (core/input_hold.h), the input interpolated between the samples: the
// RK4 stages at t_i, t_i + h/2, t_i + h see u_i, u(t_i + h/2) and u_{i+1}, the midpoint value
// (u_i + u_{i+1}) / 2 (linear) or (-u_{i-1} + 9 u_i + 9 u_{i+1} - u_{i+2}) / 16 (cubic; at the
// ends of a stretch (3 u_i + 6 u_{i+1} - u_{i+2}) / 8 and (-u_{i-1} + 6 u_i + 3 u_{i+1}) / 8).
//
// Multiple shooting. The samples 0..m-1 are split into S segments of about `segment_samples`
// samples, boundaries a_0 = 0 < a_1 < ... < a_S = m - 1 (evenly spread). Parameters: the active
// coefficients gamma (P values, shared by every segment) and each segment's initial state s_k
// (n values, initialized from the measured X(a_k)). Segment k simulates
//   x_k(a_k) = s_k,  x_k(i + 1) = Phi(x_k(i), U(i); gamma),  i = a_k .. a_{k+1} - 1,
// and the problem solved is
//   min over gamma, s_0..s_{S-1} of
//     sum_k sum_{i in I_k} ||x_k(i) - X(i)||^2  +  sum_{k < S-1} w^2 ||x_k(a_{k+1}) - s_{k+1}||^2,
// where I_k = {a_k, a_k + stride, ...} below a_{k+1} (the last segment also covers sample m-1
// when the stride reaches it) and w is the continuity weight. The second sum makes the segments
// one trajectory in the limit w -> infinity (single shooting); a finite w is the same estimate
// as a model with a small jump of std sigma / w allowed at each boundary. Short segments keep
// the problem almost linear in the parameters and keep a poor starting model from diverging.
// Every state is weighted alike (equal measurement noise on each state, as in the scenarios).
//
// Several stretches (IdentificationData::stretch_starts: several logs of one agent, or a log cut
// at its gaps): each stretch is split into segments as above on its own, and the continuity sum
// runs over consecutive segments of one stretch only; the last segment of each stretch covers the
// stretch's last sample. No simulation crosses from one stretch into the next.
//
// Solution: Levenberg-Marquardt (Ceres), one residual block per segment over the blocks
// (gamma, s_k, s_{k+1}); exact Jacobians of the discrete RK4 map by forward sensitivity through
// the four stages (dPhi/dx needs df/dx = Gamma^T dtheta/dx, dPhi/dgamma needs df/dgamma = theta),
// so the iteration converges to the exact optimum of the discrete problem.
//
// Pruning (optional): after convergence, coefficients with |gamma| < threshold are removed and the
// fit repeated, until none is removed (at most max_prune_rounds refits); the pattern otherwise
// stays the starting model's (no term is ever added).
//
// Never worse than the start. Multiple shooting on segments long against the data's time scale
// (a chaotic log on one segment) may not converge, or converge to a local optimum far from the
// start. Both the start and the result are therefore scored by the same output error, on
// segments of the data's own time scale (AutomaticSegmentSamples), each simulated from its best
// initial state (two Gauss-Newton steps from the measured one, whose noise would otherwise
// dominate the score): E = sqrt(mean over states and samples of (x_k(i) - X(i))^2). The start is
// kept (model untouched, summary.kept_start, summary.warning) when the fit fails or does not
// converge, or when E(result)^2 > E(start)^2 (1 + 3 P / N), P active coefficients and N = m n
// residuals (a difference below 3 sigma^2 P in the sums of squares is within what fitting P
// coefficients explains, chi^2_P: it does not tell the two apart).
//
// Standard errors: with J the Jacobian of all residuals at the optimum, r of them in total and
// q = P + S n parameters, sigma^2 = RSS / (r - q) and cov = sigma^2 (J^T J)^-1; the standard
// error of each coefficient is the square root of the diagonal of the gamma block of cov (the
// segment states marginalized). sqrt(sigma^2) estimates the measurement noise std.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "core/input_hold.h"
#include "core/sparse_model.h"
#include "solvers/identification_data.h"
#include "core/termination.h"

namespace mfdc {

struct TrajectoryRefinementOptions {
  /// Samples per shooting segment (about; the segments are spread evenly). 0 (default): automatic,
  /// AutomaticSegmentSamples(X) (two correlation times of the fastest state: about 19,000
  /// samples, 0.95 s, on the paper's logs; 100-300 on a Lorenz log at h = 2e-3). Else >= 2.
  Eigen::Index segment_samples = 0;
  /// Compare every stride-th sample of a segment only (the simulation still steps every
  /// sample). Default 1 (every sample). Must be >= 1 and < segment_samples.
  Eigen::Index stride = 1;
  /// w of the continuity residuals w (x_k(a_{k+1}) - s_{k+1}). 0 (default): automatic,
  /// w = 10 sqrt(compared samples per segment), so a boundary jump costs 100 times more than the
  /// data of a segment can pay for moving its initial state (continuity holds to well below the
  /// statistical error of the s_k). Must be >= 0.
  double continuity_weight = 0;
  /// Levenberg-Marquardt iterations per fit. Default 100.
  int max_iterations = 100;
  /// Convergence when the relative decrease of the cost in an iteration is below this. Default
  /// 1e-12 (the coefficients are then converged to far below their standard errors).
  double function_tolerance = 1e-12;
  /// Remove coefficients with |gamma| < threshold after convergence and refit. Default true.
  bool prune = true;
  /// Pruning threshold. Default 0.05, Algorithm 1's default lambda.
  double threshold = 0.05;
  /// At most this many prune-and-refit rounds. Default 5.
  int max_prune_rounds = 5;
  /// How the inputs go between samples (core/input_hold.h): held at their sample value over each
  /// step (kZeroOrderHold, default), or interpolated (kLinear, kCubic). kAuto is resolved by the
  /// caller (ResolveInputHold) and refused here.
  InputHold input_hold = InputHold::kZeroOrderHold;
  /// Threads for evaluating the segments; 0 (default): ThreadCount() of core/parallel_for.h.
  int num_threads = 0;
  /// A segment's simulation has diverged when a state leaves divergence_factor (1 + max |X|).
  /// Default 1e3.
  double divergence_factor = 1e3;

  /// False with *error naming the option and its value when an option is out of range.
  bool IsValid(std::string* error) const;
};

struct TrajectoryRefinementSummary {
  enum class Status {
    kConverged,      // the last fit converged; the model holds the refined coefficients
    kNoConvergence,  // max_iterations reached; the model holds the last (best) iterate
    kDiverged,       // the starting model's simulation blew up on a segment; model untouched
    kFailed,         // the solver failed (e.g. no active term, non-finite values); model untouched
  };
  Status status = Status::kFailed;
  std::string message;
  Termination termination() const {
    return status == Status::kConverged ? Termination::kSuccess : status == Status::kNoConvergence ? Termination::kNoConvergence : Termination::kFailure;
  }
  bool ok() const { return termination() != Termination::kFailure; }
  int iterations = 0;   // Levenberg-Marquardt iterations, every round
  int fits = 0;         // fits run (1 + refits after pruning)
  Eigen::Index segments = 0;
  Eigen::Index segment_samples = 0;  // as used (the automatic rule resolved)
  Eigen::Index residuals = 0;   // r of the last fit (data and continuity)
  Eigen::Index parameters = 0;  // q = P + S n of the last fit
  double continuity_weight = 0;  // w used
  double initial_cost = 0;  // 1/2 of the objective above at the start (first fit)
  double final_cost = 0;    // at the end (last fit)
  /// Per state, sqrt(mean over compared samples of (x_k(i) - X(i))^2): before with the starting
  /// model and s_k = X(a_k), after with the refined model and the fitted s_k.
  Eigen::VectorXd rms_before, rms_after;
  /// sqrt(sigma^2), the estimated measurement noise std.
  double noise_std = 0;
  /// Removed coefficients, as "dx1/dt: x1^3".
  std::vector<std::string> pruned_terms;
  /// p x n like SparseModel::coefficients(): the standard error of each active coefficient, 0 for
  /// inactive ones. Empty when J^T J is singular at the optimum (said in the message).
  Eigen::MatrixXd standard_errors;
  /// The output error E of the header of the starting model and of the fit's result (infinite
  /// when its simulation diverges or the fit failed), on segments of evaluation_segment_samples.
  double output_error_start = 0, output_error_refined = 0;
  Eigen::Index evaluation_segment_samples = 0;
  /// True when the start was kept (see the header); `warning` then says why, with both errors.
  bool kept_start = false;
  std::string warning;
  double seconds = 0;
};

template <>
struct EnumNames<TrajectoryRefinementSummary::Status> {
  using Status = TrajectoryRefinementSummary::Status;
  static constexpr EnumName<Status> kTable[] = {{Status::kConverged, "converged"},
                                                {Status::kNoConvergence, "no convergence"},
                                                {Status::kDiverged, "diverged"},
                                                {Status::kFailed, "failed"}};
};

/// The data's time scale in samples, for the shooting segments: twice the smallest, over the
/// states that vary, of the first lag at which a state's autocorrelation falls below 1/e
/// (estimated on at most 4,096 evenly spaced samples, so the lag is resolved to m / 4,096), at
/// least 10 and at most m - 1 (m - 1 when no state decorrelates within the data). A segment of
/// two correlation times is long enough to pin the dynamics and short enough that a chaotic or
/// poorly started simulation stays near the data (Bock's multiple shooting: Bock and Plitt,
/// IFAC 1984).
Eigen::Index AutomaticSegmentSamples(const Eigen::Ref<const Eigen::MatrixXd>& X);

/// Refines *model (a kDynamics model over the data's states and inputs) on the data as above.
/// Returns true when *model holds the better of the start and the refined coefficients (same
/// library, fit and options; pattern the starting one minus pruned terms; summary->kept_start
/// says which), false (model untouched) when the start diverges on the fit's segments or has no
/// active term. Throws InputError for bad options (naming the option)
/// or data that do not match the model.
bool RefineTrajectory(const TrajectoryRefinementOptions& options, const IdentificationData& data, SparseModel* model,
                      TrajectoryRefinementSummary* summary);

}  // namespace mfdc
