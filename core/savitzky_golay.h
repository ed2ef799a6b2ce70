#pragma once
// Savitzky-Golay smoothing and differentiation, eqs. (4)-(6) of the paper: a polynomial of order N
// fitted by least squares to each window of 2M+1 samples, evaluated (or differentiated) at a point
// of the window. The fit is linear in the samples, so each output is a fixed weighted sum, eq. (6)
// (Savitzky and Golay 1964; Schafer 2011 on its properties: docs/methods.md [3, 4]).

#include <Eigen/Core>
#include <memory>

namespace mfdc {

/// The weights are W = E pinv(L): L (2M+1 x N+1) holds the Legendre polynomials P_j(n/M) at the
/// window positions n = -M..M, E (2M+1 x N+1) their d-th derivatives in n. This is the same least
/// squares fit as with the Vandermonde matrix V(k, j) = (k-M)^j of the paper (same column space),
/// but L stays well conditioned for windows of thousands of samples.
class SavitzkyGolayFilter {
 public:
  /// window = 2M+1 (odd, >= 3), order N with 0 <= N < window, derivative d with 0 <= d <= N.
  /// Throws InputError naming the option and value when these do not hold.
  SavitzkyGolayFilter(int window, int order, int derivative = 0);

  int window() const { return window_; }
  int half_width() const { return window_ / 2; }
  int order() const { return order_; }
  int derivative() const { return derivative_; }

  /// Weights for the output at window position p = -M..M (row p+M), in data order, for unit sample
  /// spacing: y = sum_k W(p+M, k) x[k]. Row M is the centre, eq. (6) (classical tables; with
  /// h[m] of eq. (6) read as W(M, M-m)). Mirror symmetric: W(2M-r, 2M-k) = (-1)^d W(r, k).
  /// Built on the first call (window^2 doubles, 32 MB at window 2001; thread-safe); Apply and
  /// CenterWeights do not need it.
  const Eigen::MatrixXd& weights() const;
  /// Centre weights, row M of weights(); exactly symmetric (d even) or antisymmetric (d odd).
  Eigen::VectorXd CenterWeights() const { return center_weights_; }

  /// Filters x (n >= window samples) with sample spacing h: the centre weights for samples M..n-M-1
  /// and, at each edge, the polynomial fitted to the first (last) full window evaluated at the edge
  /// positions (no padding). The result is divided by h^d. Throws InputError when n < window or h
  /// is not positive and finite. Cost O(n M) for the interior (O(n log M) by FFT from M = 512 on,
  /// where that is faster), O(M N) for the edges.
  Eigen::VectorXd Apply(const Eigen::Ref<const Eigen::VectorXd>& x, double h = 1.0) const;
  /// In-place form into `out` (same size as x; must not alias x).
  void Apply(const Eigen::Ref<const Eigen::VectorXd>& x, double h, Eigen::Ref<Eigen::VectorXd> out) const;

 private:
  struct WeightsCache;

  int window_, order_, derivative_;
  Eigen::MatrixXd pinv_legendre_;        // pinv(L), N+1 x 2M+1: window samples -> fit coefficients
  Eigen::MatrixXd legendre_derivatives_;  // E / M^d, 2M+1 x N+1: fit coefficients -> output rows
  Eigen::VectorXd center_weights_;        // row M of E pinv(L) / M^d, (anti)symmetrized
  std::shared_ptr<WeightsCache> weights_cache_;  // shared by copies: the filter is immutable
};

/// First derivative by central differences of a uniformly sampled signal, eq. (7):
/// d[k] = (x[k+1] - x[k-1]) / (2h), with the second-order one-sided formulas at the ends,
/// d[0] = (-3x[0] + 4x[1] - x[2]) / (2h) and its mirror. Needs n >= 3 and h > 0 (throws InputError).
Eigen::VectorXd CentralDifference(const Eigen::Ref<const Eigen::VectorXd>& x, double h);
void CentralDifference(const Eigen::Ref<const Eigen::VectorXd>& x, double h, Eigen::Ref<Eigen::VectorXd> out);

}  // namespace mfdc
