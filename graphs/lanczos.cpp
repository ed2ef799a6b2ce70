#include "graphs/lanczos.h"

#include <fmt/format.h>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "core/error.h"

namespace mfdc {

namespace {

using Index = Eigen::Index;

constexpr double kEps = std::numeric_limits<double>::epsilon();
// A Ritz value whose residual bound is below this fraction of the spectral spread is within that
// distance of an eigenvalue, i.e. in the regime where Lanczos converges geometrically.
constexpr double kNearEigenvalue = 1e-4;

// The symmetric tridiagonal T_k of the Lanczos recurrence: diagonal alpha[0..k), squared
// off-diagonal beta2[0..k-1).
struct Tridiagonal {
  const std::vector<double>& alpha;
  const std::vector<double>& beta2;
  Index k;
  double pivmin;  // smallest pivot magnitude allowed in the Sturm sequence (as LAPACK's dstebz)

  // Pivot of row i of the LDL^T factorization of T - x I, kept away from 0.
  double Pivot(Index i, double x, double previous) const {
    double d = alpha[i] - x - (i > 0 ? beta2[i - 1] / previous : 0.0);
    if (std::abs(d) < pivmin) d = -pivmin;
    return d;
  }

  // Number of eigenvalues of T below x (Sturm count: negative pivots of T - x I).
  Index CountBelow(double x) const {
    Index count = 0;
    double d = 1;
    for (Index i = 0; i < k; ++i) {
      d = Pivot(i, x, d);
      if (d < 0) ++count;
    }
    return count;
  }

  // The `index`-th smallest eigenvalue (0-based) by bisection inside the Gershgorin interval.
  double Eigenvalue(Index index) const {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (Index i = 0; i < k; ++i) {
      const double radius =
          (i > 0 ? std::sqrt(beta2[i - 1]) : 0.0) + (i + 1 < k ? std::sqrt(beta2[i]) : 0.0);
      lo = std::min(lo, alpha[i] - radius);
      hi = std::max(hi, alpha[i] + radius);
    }
    const double width = std::max(std::abs(lo), std::abs(hi));
    lo -= 2 * kEps * width + pivmin;
    hi += 2 * kEps * width + pivmin;
    for (int it = 0; it < 200 && hi - lo > 2 * kEps * std::max(std::abs(lo), std::abs(hi)) + pivmin;
         ++it) {
      const double mid = 0.5 * (lo + hi);
      if (CountBelow(mid) > index) {
        hi = mid;
      } else {
        lo = mid;
      }
    }
    return 0.5 * (lo + hi);
  }

  // Squared last component of the unit eigenvector for eigenvalue theta. With d_i(x) the pivots
  // of T - x I, det(T - x I) = prod d_i and at an eigenvalue s_k^2 = -1 / d_k'(theta), where
  // d_i' = -1 + beta_{i-1}^2 d_{i-1}' / d_{i-1}^2 follows from differentiating the recurrence.
  double LastComponentSquared(double theta) const {
    double d = 1, derivative = 0;
    for (Index i = 0; i < k; ++i) {
      const double next_derivative = i > 0 ? -1.0 + beta2[i - 1] * derivative / (d * d) : -1.0;
      d = Pivot(i, theta, d);
      derivative = next_derivative;
      if (!std::isfinite(derivative)) return 0.0;  // theta is an eigenvalue of a leading block
    }
    return std::min(1.0, -1.0 / derivative);
  }
};

}  // namespace

bool LanczosOptions::IsValid(std::string* error) const {
  if (!(tolerance > 0 && tolerance < 1))
    return Refuse(error, fmt::format("LanczosOptions::tolerance = {}: expected a number in (0, 1)", tolerance));
  if (max_iterations < 1)
    return Refuse(error, fmt::format("LanczosOptions::max_iterations = {}: expected >= 1", max_iterations));
  return true;
}

LanczosSummary LanczosExtremeEigenvalues(const LaplacianOperator& m,
                                         const LanczosOptions& options) {
  return LanczosExtremeEigenvalues(
      m.rows(), [&m](const double* x, double* y) { m.perform_op(x, y); }, options);
}

LanczosSummary LanczosExtremeEigenvalues(Index n, const std::function<void(const double*, double*)>& apply,
                                         const LanczosOptions& options) {
  assert(options.IsValid(nullptr));
  assert(n >= (options.deflate_constant ? 3 : 2));
  const bool deflate = options.deflate_constant;

  Eigen::VectorXd v(n), v_previous = Eigen::VectorXd::Zero(n), w(n);
  std::mt19937_64 rng(options.seed);
  for (Index i = 0; i < n; ++i) v[i] = static_cast<double>(rng() >> 11) * 0x1.0p-53 - 0.5;
  if (deflate) v.array() -= v.mean();
  v.normalize();

  std::vector<double> alpha, beta2;
  double beta_previous = 0, scale = 0;
  LanczosSummary s;
  bool smallest_done = false, largest_done = false;
  struct Checkpoint {
    Index steps;
    double smallest, largest;
  };
  std::vector<Checkpoint> history;
  for (Index k = 1; k <= options.max_iterations; ++k) {
    apply(v.data(), w.data());
    if (k > 1) w -= beta_previous * v_previous;
    double a = v.dot(w);
    w -= a * v;
    // One local reorthogonalization against v keeps alpha accurate when w nearly cancels.
    const double correction = v.dot(w);
    w -= correction * v;
    a += correction;
    // Project after the recurrence, not before: the recurrence itself amplifies a rounding-level
    // component along 1 like a Lanczos polynomial at the eigenvalue 0, which otherwise surfaces as
    // a spurious Ritz value 0 after ~log(1/eps) / sqrt(lambda_2 / lambda_max) steps.
    if (deflate) w.array() -= w.mean();
    const double beta = w.norm();
    alpha.push_back(a);
    beta2.push_back(beta * beta);
    scale = std::max(scale, std::abs(a) + beta + beta_previous);
    s.iterations = k;

    const bool breakdown = beta <= 1e-12 * scale;
    // Checking costs O(k); every 1 + k/64 steps keeps it negligible and overshoots by < 2 %.
    const bool check = breakdown || k == options.max_iterations || k % (1 + k / 64) == 0;
    if (check) {
      double max_beta2 = 1;
      for (Index i = 0; i + 1 < k; ++i) max_beta2 = std::max(max_beta2, beta2[i]);
      const Tridiagonal t{alpha, beta2, k, std::numeric_limits<double>::min() * max_beta2};
      const double smallest = t.Eigenvalue(0);
      const double largest = k > 1 ? t.Eigenvalue(k - 1) : smallest;
      const double spread = std::max(std::abs(smallest), std::abs(largest));
      const Checkpoint* earlier = nullptr;  // the last check at or before 2k/3 steps
      for (auto it = history.rbegin(); it != history.rend(); ++it) {
        if (3 * it->steps <= 2 * k) {
          earlier = &*it;
          break;
        }
      }
      auto converged = [&](double value, double residual, double earlier_value) {
        if (residual <= options.tolerance * spread) return true;
        return earlier != nullptr && residual <= kNearEigenvalue * spread &&
               std::abs(value - earlier_value) <=
                   options.tolerance * std::abs(value) + 16 * kEps * spread;
      };
      // Each end is frozen once converged: later, ghost copies of a converged eigenvalue make its
      // tridiagonal eigenvector ill-determined and the residual estimate meaningless, though the
      // Ritz value itself stays put.
      if (!smallest_done || breakdown) {
        s.smallest = smallest;
        s.smallest_residual = beta * std::sqrt(t.LastComponentSquared(smallest));
        smallest_done = converged(smallest, s.smallest_residual, earlier ? earlier->smallest : 0.0);
      }
      if (!largest_done || breakdown) {
        s.largest = largest;
        s.largest_residual = beta * std::sqrt(t.LastComponentSquared(largest));
        largest_done = converged(largest, s.largest_residual, earlier ? earlier->largest : 0.0);
      }
      history.push_back({k, smallest, largest});
      if (breakdown) {
        s.status = LanczosStatus::kInvariantSubspace;
        break;
      }
      if ((smallest_done || !options.want_smallest) && (largest_done || !options.want_largest)) {
        s.status = LanczosStatus::kConverged;
        break;
      }
    }
    v_previous.swap(v);
    v = w / beta;
    beta_previous = beta;
  }
  const char* status = s.status == LanczosStatus::kConverged           ? "converged"
                       : s.status == LanczosStatus::kInvariantSubspace ? "invariant subspace"
                                                                       : "not converged";
  s.message = fmt::format(
      "Lanczos {} after {} steps (N = {}{}): smallest {:.12g} (residual {:.2g}), largest {:.12g} "
      "(residual {:.2g})",
      status, s.iterations, n, deflate ? ", constant vector deflated" : "", s.smallest,
      s.smallest_residual, s.largest, s.largest_residual);
  return s;
}

}  // namespace mfdc
