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

}  // namespace mfdc
