#pragma once
// Automatic choice of the Savitzky-Golay window 2M+1 and order N (eqs. 4-6) from the data, by
// generalized cross-validation of the smoother. A Savitzky-Golay filter is a linear smoother
// x_hat = S x; away from the edges S is a convolution whose diagonal is the filter's central
// weight c0 = w_M (for the least-squares projection, also ||w||^2). GCV is then
//
//     GCV(W, N) = mean_i (x_i - x_hat_i)^2 / (1 - c0(W, N))^2,
//
// an estimate of the prediction error that needs no knowledge of the noise: minimized over a
// geometric grid of odd windows and the given orders, per state. One choice for all states
// minimizes the sum over states of GCV_s(W, N) / min GCV_s (each state's curve normalized by its
// own minimum, so states of different scale weigh the same).
//
// Orders 2k and 2k+1 have the same central weights (the odd term is antisymmetric), so they tie
// exactly; the tie goes to the odd order, whose edge fits (the first and last windows of a
// segment) are better. The residual at the minimum also estimates the noise: for a projection
// smoother E[mean (x - x_hat)^2] = sigma^2 (1 - c0) + bias^2, so noise_variance = RSS / (1 - c0).
//
// GCV targets the smoothed signal, not its derivative. Asymptotically the derivative's noise
// falls like 1 / W^3 against 1 / W for the value while the bias grows with the same power of W,
// which argues for a somewhat wider window; `window` is the GCV window times
// derivative_window_factor (rounded to odd, clipped to the grid's range), `smoothing_window` the
// GCV window itself. Measured on the paper's oscillators (25 s at h = 5e-5, noise std 1e-3, 1e-2,
// 5e-2; identification per segment, STLSQ 0.05) the GCV windows (4603 for osc1, 7951 for osc2 and
// osc3, order 3, at every noise level: the edge fits of the 10,000-sample segments limit wider
// ones) are at or beyond the windows with the smallest coefficient error (2001-4603 for osc1 and
// osc2, 7951 for osc3), so the default factor is 1: no widening.
//
// Cost: each candidate is evaluated at K evenly spaced centres whose full window lies inside one
// segment (no input jump inside it), K = min(valid centres, max(1024, work_per_candidate / W)),
// so a candidate costs O(work_per_candidate) whatever the length of the data (the 500,001 samples
// of the paper's logs: about 0.5 s for every candidate of both states).

#include <Eigen/Core>
#include <string>
#include <vector>

namespace mfdc {

struct SavitzkyGolaySelectionOptions {
  /// Smallest window of the grid (odd, >= 3). Default 5.
  int min_window = 5;
  /// Largest window of the grid (odd); 0 = automatic: the largest odd number not above a quarter
  /// of the data, nor the median segment length (so most segments stay long enough for the
  /// filter), nor 20001.
  int max_window = 0;
  /// Ratio between consecutive windows of the geometric grid (> 1). Default 1.2.
  double window_ratio = 1.2;
  /// Polynomial orders tried (each >= 0 and < the window). Default {2, 3, 4}.
  std::vector<int> orders = {2, 3, 4};
  /// Multiply-adds per candidate and state at most (beyond 1024 centres). Default 2^24.
  double work_per_candidate = 16777216.0;
  /// The window returned for differentiation is the GCV window times this (>= 1, see above).
  /// Default 1: no correction (measured above).
  double derivative_window_factor = 1.0;
  /// Samples that start a new smooth segment (input jumps, FindInputJumps), increasing. Centres
  /// whose window contains one are not used. Empty: the data is one segment.
  std::vector<Eigen::Index> segment_starts;

  bool IsValid(std::string* error) const;
};

/// GCV of one (window, order) candidate, per state.
struct SavitzkyGolayCandidate {
  int window = 0, order = 0;
  double central_weight = 0;     // c0
  Eigen::Index centres = 0;      // evaluation points used
  Eigen::VectorXd residual;      // per state, mean (x - x_hat)^2 over the centres
  Eigen::VectorXd gcv;           // per state, residual / (1 - c0)^2
  double score = 0;              // sum over states of gcv / (that state's minimum over the grid)
};

struct SavitzkyGolaySelection {
  int window = 0, order = 0;     // for identification (window after the derivative correction)
  int smoothing_window = 0;      // the GCV minimizer
  double gcv = 0;                // the combined score at the minimum (n for a common minimum)
  Eigen::VectorXd state_gcv;     // per state, GCV at the chosen candidate
  Eigen::VectorXd noise_variance;  // per state, residual / (1 - c0) at the chosen candidate
  std::vector<int> state_window, state_order;  // each state's own GCV minimizer
  std::vector<SavitzkyGolayCandidate> candidates;  // the grid, in evaluation order
  std::string message;           // one line: the choice and the noise estimate
};

/// Chooses window and order for the states X (m x n) as above. Throws InputError for bad options
/// or data too short for the smallest window (or no window with at least one valid centre).
SavitzkyGolaySelection SelectSavitzkyGolay(const Eigen::Ref<const Eigen::MatrixXd>& X,
                                           const SavitzkyGolaySelectionOptions& options = {});

}  // namespace mfdc
