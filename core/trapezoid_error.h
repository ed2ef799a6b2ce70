#pragma once
// The error of the trapezoid rule over a run of steps, estimated the way Richardson extrapolation
// does: the rule over the steps,
//   T_h  = sum_s h_s (f_s + f_{s+1}) / 2,
// against the rule over pairs of consecutive steps,
//   T_2h = sum_pairs (h_s + h_{s+1}) (f_s + f_{s+2}) / 2,
// gives, for a smooth integrand and steps of one length, T_h - I = (T_2h - T_h) / 3 + O(h^4),
// because the rule's error is c h^2 + O(h^4). An odd step at the end counts in both sums alike.
// Where the steps are long against the integrand's time scale (the Taylor integrator's, seconds
// long) this is not asymptotic, and the estimate then tells the error's size, not its value.

#include <cmath>
#include <limits>

namespace mfdc {

class TrapezoidErrorEstimate {
 public:
  /// The next step: length h, the integrand `left` at its start and `right` at its end.
  void Add(double h, double left, double right) {
    ++steps_;
    fine_ += 0.5 * h * (left + right);
    if (!open_) {
      open_ = true;
      pair_left_ = left;
      pair_h_ = h;
      open_step_ = 0.5 * h * (left + right);
    } else {
      open_ = false;
      coarse_ += 0.5 * (pair_h_ + h) * (pair_left_ + right);
    }
  }
  /// T_h, the rule over the steps added.
  double fine() const { return fine_; }
  /// T_2h - T_h; NaN before two steps (no pair to compare). Linear in the integrand, so the
  /// differences of parts of a sum (MPI ranks' agents) add up to the whole's.
  double Difference() const {
    if (steps_ < 2) return std::numeric_limits<double>::quiet_NaN();
    return coarse_ + (open_ ? open_step_ : 0.0) - fine_;
  }
  /// |T_2h - T_h| / 3: the estimate of |T_h - I| (NaN before two steps).
  double Estimate() const { return ErrorOf(Difference()); }
  /// The estimate from a difference T_2h - T_h kept elsewhere (a sum of Difference() over MPI
  /// ranks, say): |difference| / 3.
  static double ErrorOf(double difference) { return std::abs(difference) / 3; }

 private:
  long steps_ = 0;
  double fine_ = 0, coarse_ = 0;
  bool open_ = false;  // a step waits for its pair
  double pair_left_ = 0, pair_h_ = 0, open_step_ = 0;
};

/// The trapezoid rule over fixed steps of length h when the integrand is known at each step's
/// start only (Horner RK4's stages give e_k at y_k; e_N takes one evaluation more at the end).
/// The caller sums the left-point rule h (e_0 + ... + e_{N-1}) as the steps go, so a run stopped
/// early keeps that sum; Finish's correction turns it into the trapezoidal one,
///   T_h = h sum_{k<N} e_k + h (e_N - e_0) / 2,
/// and estimate() holds the error estimate over the steps.
class LeftPointTrapezoid {
 public:
  /// e_k at the start of step k (k = 0, 1, ... in order).
  void StepStart(double h, double e) {
    if (started_) {
      estimate_.Add(h, last_, e);
    } else {
      first_ = e;
      started_ = true;
    }
    last_ = e;
  }
  /// e_N at the end of the last step; returns h (e_N - e_0) / 2, the left-point sum's correction.
  double Finish(double h, double e_end) {
    estimate_.Add(h, last_, e_end);
    return 0.5 * h * (e_end - first_);
  }
  const TrapezoidErrorEstimate& estimate() const { return estimate_; }

 private:
  bool started_ = false;
  double first_ = 0, last_ = 0;
  TrapezoidErrorEstimate estimate_;
};

}  // namespace mfdc
