#pragma once
// Adaptive Taylor integrator for autonomous affine systems dy/dt = M y + c (a linear network's
// closed loop without a time-dependent input), fused like core/dormand_prince.h: every term of the
// series is one pass over the system. One step of h sums the Taylor series of the exact solution,
//   y(t + h) = y + v_1 + v_2 + ...,   v_1 = h (M y + c),   v_k = (h / k) M v_{k-1} (k >= 2),
// so v_k = h^k y^(k)(t) / k!, until two consecutive terms are negligible in the RMS norm of the
// Dormand-Prince controller,
//   err_k = sqrt( (1/M) sum_p (v_k,p / (atol + rtol |s_k,p|))^2 ),   s_k = y + v_1 + ... + v_k,
// the step taking s_k at the first k with err_{k-1} + err_k <= 1 (the stopping rule of Al-Mohy &
// Higham's expmv, SIAM J. Sci. Comput. 33 (2011), in this norm).
// Reference: A. Jorba, M. Zou, "A software package for the numerical integration of ODEs by means
// of high-order Taylor methods", Experiment. Math. 14 (2005) 99-117.
//
// The step is h = theta / R with R >= ||M||_inf (LinearNetwork::InfinityNormBound): then
// ||(h M)^k||_inf / k! <= theta^k / k!, so every mode's series converges within a known number of
// terms however stiff the mode, and no term exceeds about e^theta / sqrt(2 pi theta) times |y|
// (theta = 12: 2e4, whose rounding, 4e-12 |y|, stays far below any tolerance this takes). A step
// whose series has not converged within max_terms is rejected and halved; the step grows back by
// 2 per accepted step. Unlike an explicit Runge-Kutta pair, whose step the fastest modes bound to
// its small stability region, the step here is the same for any tolerance and the tolerance only
// sets the number of terms: a stiff network takes fewer passes than Dormand-Prince takes
// evaluations (bench/bench_network.cpp), and each pass moves about half the bytes of a
// Dormand-Prince stage (one term read, one written, the sum updated).

#include <fmt/format.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>

#include "core/error.h"
#include "core/integrators.h"
#include "core/trapezoid_error.h"
#include "core/termination.h"

namespace mfdc {

struct TaylorSettings {
  double t_end = 1;
  double rtol = 1e-6, atol = 1e-9;
  double global_size = 1;  // the number of values of the whole system
  double norm_bound = 0;   // R >= ||M||_inf (0: M = 0, one step)
  double theta = 12;       // h R for a full step
  int max_terms = 60;      // terms before a step is rejected
  double max_step = HUGE_VAL;  // no step longer than this
  bool IsValid(std::string* error) const;
};

inline bool TaylorSettings::IsValid(std::string* error) const {
  if (!(norm_bound >= 0 && std::isfinite(norm_bound))) return Refuse(error, fmt::format("TaylorSettings::norm_bound = {}: expected a finite number >= 0", norm_bound));
  if (!(theta > 0 && theta <= 30)) return Refuse(error, fmt::format("TaylorSettings::theta = {}: expected 0 < theta <= 30", theta));
  if (max_terms < 2 || max_terms > 200) return Refuse(error, fmt::format("TaylorSettings::max_terms = {}: expected 2 .. 200", max_terms));
  if (!(max_step > 0)) return Refuse(error, fmt::format("TaylorSettings::max_step = {}: expected > 0", max_step));
  return true;
}

struct TaylorSummary {
  /// kDone: t_end reached. kStopped: a record asked to stop (it says why, e.g. a divergence).
  /// kStepTooSmall, kNotFinite: the step fell below its floor, or a value stopped being finite.
  /// All but kDone end short of t_end, hence failures. The message is the caller's (the run's
  /// report names the network and the time reached).
  enum class Status { kDone, kStopped, kStepTooSmall, kNotFinite };
  Status status = Status::kDone;
  Termination termination() const { return status == Status::kDone ? Termination::kSuccess : Termination::kFailure; }
  bool ok() const { return termination() != Termination::kFailure; }
  double t = 0;  // the time reached (of the last accepted step)
  double h = 0;  // the full step min(theta / R, max_step, t_end) (the failed one for kStepTooSmall)
  Eigen::Index accepted = 0, rejected = 0, evaluations = 0;
  int min_terms = 0, max_terms = 0;  // terms of the accepted steps (evaluations per step)
  double effort = 0;  // trapezoidal integral of the stages' effort at the accepted steps' ends
  // T_2h - T_h of that rule at the same ends (core/trapezoid_error.h): its error is about a third
  // of this. NaN unless the run reached t_end in two steps or more.
  double effort_difference = std::numeric_limits<double>::quiet_NaN();
  double* y = nullptr;  // which buffer holds the solution at t
};

/// What a run that ended with kStepTooSmall says (one wording for one process and for ranks).
inline std::string TaylorStepTooSmallMessage(const TaylorSummary& r, const TaylorSettings& s) {
  return fmt::format("taylor: the step fell to {:.3g} s at t = {:.6g} s without the series converging in {} terms (rtol {:g}, "
                     "atol {:g})",
                     r.h, r.t, s.max_terms, s.rtol, s.atol);
}

/// Integrates from t = 0 to settings.t_end. Buffers: Y (the initial state, then the solution), S
/// (the partial sums), V0, V1 (the last two terms), each of the system's size; the driver swaps Y
/// and S on every accepted step, so the solution ends in outcome.y. `ops` provides:
///   StageSums stage(double t, double* input, op)    f(input) = M input + c, op(p, f_p) for every
///       value p (op may return a double: the stage sums those in a fixed order);
///   StageSums linear_stage(double* input, double* output, op)   the same with M input alone;
///       output is the array op writes, the next term's input (the network may then gather what
///       the next pass needs of it during this one);
///   double global(double v)                         v summed over the processes (identity on one);
///   bool accept(double t, const double* y, Eigen::Index accepted)   after each accepted step;
///       true stops the run with status kStopped.
/// Per accepted step of k terms: k passes and k reductions of one double.
template <typename Ops>
TaylorSummary IntegrateTaylorFused(const TaylorSettings& s, double* Y, double* S, double* V0, double* V1, Ops& ops) {
  TaylorSummary out;
  const double M = s.global_size, rtol = s.rtol, atol = s.atol;
  // A term's contribution to the stopping norm: (v / (atol + rtol |partial sum|))^2.
  auto scaled_square = [rtol, atol](double v, double sum) {
    const double r = v / (atol + rtol * std::abs(sum));
    return r * r;
  };
  const double h_full = std::min(s.max_step, s.norm_bound > 0 ? std::min(s.t_end, s.theta / s.norm_bound) : s.t_end);
  out.h = h_full;
  double h = h_full;
  double t = 0;
  // The effort at the start of the last accepted step and its length, closed by the next pass at y.
  double effort_left = 0, h_left = 0;
  bool pending = false;
  TrapezoidErrorEstimate effort_estimate;  // the effort's trapezoid rule (out.effort) and its error
  while (t < s.t_end) {
    const bool last = t + h >= s.t_end * (1 - 1e-14);
    if (last) h = s.t_end - t;
    if (!(h > 16 * std::numeric_limits<double>::epsilon() * std::max(1.0, t))) {
      out.status = TaylorSummary::Status::kStepTooSmall;
      out.t = t;
      out.h = h;
      out.y = Y;
      return out;
    }
    // Term 1 from f(y); the sum starts at y + v_1.
    double* prev = V0;
    double* next = V1;
    const StageSums first = ops.stage(t, Y, [&, h](std::int64_t p, double f) {
      const double v = h * f, sum = Y[p] + v;
      prev[p] = v;
      S[p] = sum;
      return scaled_square(v, sum);
    });
    if (pending) {
      effort_estimate.Add(h_left, effort_left, first.effort);
      out.effort = effort_estimate.fine();
      pending = false;
    }
    double err_prev = std::sqrt(ops.global(first.op) / M);
    int k = 1;
    bool converged = false, finite = std::isfinite(err_prev);
    while (finite && k < s.max_terms) {
      ++k;
      const double c = h / k;
      const StageSums term = ops.linear_stage(prev, next, [&, c](std::int64_t p, double f) {
        const double v = c * f, sum = S[p] + v;
        next[p] = v;
        S[p] = sum;
        return scaled_square(v, sum);
      });
      std::swap(prev, next);
      const double err = std::sqrt(ops.global(term.op) / M);
      if (!std::isfinite(err)) {
        finite = false;
        break;
      }
      if (err_prev + err <= 1) {
        converged = true;
        break;
      }
      err_prev = err;
    }
    out.evaluations += k;
    if (!finite) {
      out.status = TaylorSummary::Status::kNotFinite;
      out.t = t + h;
      out.h = h;
      out.y = Y;
      return out;
    }
    if (!converged) {
      ++out.rejected;
      h *= 0.5;
      continue;
    }
    effort_left = first.effort;
    h_left = h;
    pending = true;
    t = last ? s.t_end : t + h;
    std::swap(Y, S);
    out.min_terms = out.accepted == 0 ? k : std::min(out.min_terms, k);
    out.max_terms = std::max(out.max_terms, k);
    ++out.accepted;
    h = std::min(2 * h, h_full);
    if (ops.accept(t, Y, out.accepted)) {
      out.status = TaylorSummary::Status::kStopped;
      out.effort += h_left * effort_left;
      out.t = t;
      out.y = Y;
      return out;
    }
  }
  if (pending) {
    // The effort at the end: one more evaluation, its derivative unused.
    const StageSums end = ops.stage(t, Y, [](std::int64_t, double) {});
    effort_estimate.Add(h_left, effort_left, end.effort);
    out.effort = effort_estimate.fine();
    ++out.evaluations;
  }
  out.effort_difference = effort_estimate.Difference();
  out.t = t;
  out.y = Y;
  return out;
}

}  // namespace mfdc
