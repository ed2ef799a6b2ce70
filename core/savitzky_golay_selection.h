#pragma once
// Automatic choice of the Savitzky-Golay window 2M+1 and order N (eqs. 4-6) from the data, by
// generalized cross-validation of the smoother. A Savitzky-Golay filter is a linear smoother
// x_hat = S x; away from the edges S is a convolution whose diagonal is the filter's central
// weight c0 = w_M (for the least-squares projection, also ||w||^2). GCV is then
//
//     GCV(W, N) = mean_i (x_i - x_hat_i)^2 / (1 - c0(W, N))^2,
//
// an estimate of the prediction error that needs no knowledge of the noise (Craven and Wahba 1979;
// Golub, Heath and Wahba 1979; docs/methods.md [5, 6]): minimized over a
// geometric grid of odd windows and the given orders, per state. One choice for all states
// minimizes the sum over states of GCV_s(W, N) / min GCV_s (each state's curve normalized by its
// own minimum, so states of different scale weigh the same).
//
// Orders 2k and 2k+1 have the same central weights (the odd term is antisymmetric), so they tie
// exactly; the tie goes to the odd order, whose edge fits (the first and last windows of a
// segment) are better. The residual at the minimum also estimates the noise: for a projection
// smoother E[mean (x - x_hat)^2] = sigma^2 (1 - c0) + bias^2, so noise_variance = RSS / (1 - c0).
//
// GCV targets the smoothed signal, not its derivative, and the regression that follows averages
// the derivative's noise over every row while its bias (the smoothing error of a sharp feature)
// goes straight into the coefficients. So the window for identification is then narrowed by
// Lepskii's balancing principle (Lepskii 1990; Mathé 2006): with D_W the Savitzky-Golay first
// derivative of window W (centre weights g_W, unit spacing), the difference of two windows'
// estimates has, under white noise of variance sigma^2 and no bias,
//
//     E mean_c (D_W(c) - D_V(c))^2 = sigma^2 ||g_W - g_V||^2 =: v,
//
// and any excess is the mean squared difference of their biases. The chosen window is the
// largest W of the grid, not above the GCV window, whose excess over every smaller V stays within
// z standard deviations of that mean (z = balance_z; the standard deviation counts the overlap
// of neighbouring centres' windows: v sqrt(c/K sum_l rho(l delta)^2), rho the autocorrelation of
// g_W - g_V at multiples of the centre spacing delta, c the squared coefficient of variation of
// the K squared differences of the two smallest windows, whose bias is negligible, at least its
// Gaussian value 2, so noise with heavier tails widens the test instead of failing it). sigma^2
// is the GCV noise estimate, which a
// smoothing bias can only raise, so an error in it keeps the GCV window rather than narrowing.
// sigma^2's own relative error, sqrt(2 / K_GCV), is added to the test's variance. On the systems
// study (bench/results/systems-study.md: five systems, 1 % and 5 % noise, four seeds each) the
// test narrows the GCV window by a factor of about 0.6-0.7 and lowers the geometric mean of the
// largest coefficient error from 3.6e-3 to 2.6e-3, with every sparsity pattern still exact; Van
// der Pol, whose GCV windows (75, 105) were the furthest from the best, gains the most.
//
// z is 4, not 3: every window is tested against every smaller one, and one false rejection
// against a small window V, whose derivative's noise dominates the difference, rejects every
// larger window too and narrows the choice to V (seen with 1,024 centres on the paper's log at
// noise 0.05: window 7 and one equation zero at z = 3, window 7,951 and the right model at z = 4).
// At z = 3 a one-sided excess beyond z happens in 1.3e-3 of the comparisons, at z = 4 in 3e-5;
// the systems study (six systems, 1 % and 5 % noise, four seeds) keeps every pattern and its
// geometric-mean error (2.84e-3 at z = 3, 2.78e-3 at z = 4).
//
// The derivative (choose_derivative). Central differences of the smoothed signal, eq. (7), carry a
// truncation error x'''/6 (unit spacing) that no smoothing removes; the fitted polynomial's own
// derivative has none at that order but more noise. The regression averages the noise over about
// m / W independent windows, and not the bias, so the polynomial's derivative is taken when
//
//     T_c + sigma ||g_c|| sqrt(W / m) > sigma ||g_s|| sqrt(W / m),
//
// T_c the rms over the centres of x'''/6 (from the third derivative of an order max(N, 3) fit, its
// noise sigma^2 ||g_3||^2 subtracted), g_c the weights of central differences of the smoothed
// signal, g_s those of the polynomial's derivative, m = regression_rows. On clean logs this takes
// the polynomial's derivative: max coefficient errors of 1e-8 to 2e-7 on the systems study, where
// eq. (7) leaves 9e-5 to 3e-4.
//
// Cost: each candidate is evaluated at K evenly spaced centres whose full window lies inside one
// segment (no input jump inside it), K = min(valid centres, max(1024, work_per_candidate / W)),
// so a candidate costs O(work_per_candidate) whatever the length of the data. The orders of one
// window share its centres, and orders 2k and 2k+1 one centre row, so the default orders {2, 3, 4}
// cost two dot products per centre and state (figures in docs/performance.md).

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
  /// Narrow the GCV window where the derivative's bias shows (the balancing test above). Default
  /// true; false returns the GCV window.
  bool balance_derivative = true;
  /// z level of the balancing test (> 0). Default 4 (header).
  double balance_z = 4.0;
  /// Also choose how to differentiate (below): the fitted polynomial's derivative or central
  /// differences of the smoothed signal. Default false: the caller differentiates as it likes.
  bool choose_derivative = false;
  /// Rows the regression will use (for the averaging of the noise in the derivative choice); 0 =
  /// the rows of X.
  Eigen::Index regression_rows = 0;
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
  int window = 0, order = 0;     // for identification (after the balancing test)
  int smoothing_window = 0;      // the GCV minimizer
  int balanced_windows = 0;      // windows of the grid the balancing test compared (0: not run)
  bool polynomial_derivative = false;  // choose_derivative: differentiate the fitted polynomial
  double central_truncation = 0;  // choose_derivative: rms of central differences' truncation error (unit spacing)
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
