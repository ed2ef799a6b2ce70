#pragma once
// Adaptive Dormand-Prince 5(4) with error control over a large flat state, fused like
// FusedRk4Step (core/integrators.h): every stage is one pass over the system that evaluates the
// right-hand side and, while each value is in cache, forms the next stage state from it. One
// driver for the single-process network (graphs/network_simulation.cpp) and the network split
// over MPI ranks (distributed/distributed_network.cpp): the system reaches the driver only
// through the operations below, so the ranks' version differs only in that its sums are global.
//
// Tableau: Dormand & Prince (1980); Hairer, Norsett & Wanner, Solving ODEs I, Table II.5.2. The
// step is accepted when the scaled RMS error
//   err = sqrt( (1/M) sum_p (e_p / (atol + rtol max(|y_p|, |y_new,p|)))^2 ),
//   e = h sum_s E_s k_s,  E = b - b_hat,
// over all M values of the system is at most 1; the next step is h min(10, 0.9 err^(-1/5))
// (no growth right after a rejection; a rejected step shrinks by max(0.2, 0.9 err^(-1/5))). No step
// is longer than Dp45Settings::max_step.
// The first step is Hairer's (II.4): h0 = 0.01 |y0| / |f0| in the scaled norm, refined by an
// estimate of the second derivative from one Euler step.

#include <fmt/format.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <type_traits>
#include <utility>

#include "core/integrators.h"
#include "core/termination.h"

namespace mfdc {

struct Dp45Tableau {
  // a (rows 1..6 the stage coefficients, row 6 = b, the 5th-order weights), c, and
  // e = b - b_hat with b_hat the embedded 4th-order weights (5179/57600, 0, 7571/16695, 393/640,
  // -92097/339200, 187/2100, 1/40).
  static constexpr double a[7][6] = {
      {0, 0, 0, 0, 0, 0},
      {1.0 / 5, 0, 0, 0, 0, 0},
      {3.0 / 40, 9.0 / 40, 0, 0, 0, 0},
      {44.0 / 45, -56.0 / 15, 32.0 / 9, 0, 0, 0},
      {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729, 0, 0},
      {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656, 0},
      {35.0 / 384, 0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84},
  };
  static constexpr double c[7] = {0, 1.0 / 5, 3.0 / 10, 4.0 / 5, 8.0 / 9, 1, 1};
  static constexpr double e[7] = {71.0 / 57600, 0, -71.0 / 16695, 71.0 / 1920, -17253.0 / 339200, 22.0 / 525, -1.0 / 40};
};

struct Dp45Settings {
  double t_end = 1;
  double rtol = 1e-6, atol = 1e-9;
  double global_size = 1;  // M: the number of values of the whole system (over all ranks)
  double max_step = HUGE_VAL;  // no step longer than this
};

struct Dp45Summary {
  /// kDone: t_end reached. kStopped: a record asked to stop (it says why, e.g. a divergence).
  /// kStepTooSmall, kNotFinite: the step fell below its floor, or a value stopped being finite.
  /// All but kDone end short of t_end, hence failures. The message is the caller's (the run's
  /// report names the network and the time reached).
  enum class Status { kDone, kStopped, kStepTooSmall, kNotFinite };
  Status status = Status::kDone;
  Termination termination() const { return status == Status::kDone ? Termination::kSuccess : Termination::kFailure; }
  bool ok() const { return termination() != Termination::kFailure; }
  double t = 0;  // the time reached (of the last accepted step)
  double h = 0;  // the step size at the end (of the failed attempt for kStepTooSmall)
  Eigen::Index accepted = 0, rejected = 0, evaluations = 0;
  double effort = 0;  // integral of the stages' reported effort over the accepted steps, by the
                      // method's own weights (this process's part)
  double* y = nullptr;  // which of the buffers holds the solution at t
};

/// What a run that ended with kStepTooSmall says (one wording for one process and for ranks).
inline std::string Dp45StepTooSmallMessage(const Dp45Summary& r, const Dp45Settings& s) {
  return fmt::format("dp45: the step size fell to {:.3g} s at t = {:.6g} s (the system is too stiff for rtol {:g}, atol {:g}, "
                     "or diverging)",
                     r.h, r.t, s.rtol, s.atol);
}

/// Integrates from t = 0 to settings.t_end. Buffers: Y (the initial state, then the solution),
/// K[0..6] (stage derivatives) and YA, YB (stage states), each of the system's local size; the
/// driver swaps them among themselves, so the solution ends in outcome.y. `ops` provides:
///   StageSums stage(double t, double* input, op)  f at `input`, op(p, f_p) for every local
///       value p (op may return a double: the stage sums those in a fixed order);
///   void for_each(g)                     g(p) for every local value p;
///   double sum(g)                        sum_p g(p) over the whole system (all ranks);
///   double global(double v)              v summed over the ranks (the identity on one);
///   bool accept(double t, const double* y, Eigen::Index accepted)   after each accepted step;
///       true stops the run (a record found it diverged, say) with status kStopped.
/// Per accepted step without rejections: 6 stages and one call of global() (the error norm).
template <typename Ops>
Dp45Summary IntegrateDp45Fused(const Dp45Settings& s, double* Y, double* K[7], double* YA, double* YB, Ops& ops) {
  using T = Dp45Tableau;
  Dp45Summary out;
  const double M = s.global_size, rtol = s.rtol, atol = s.atol;
  auto rms = [&](auto&& g) { return std::sqrt(ops.sum(g) / M); };

  double effort_now = ops.stage(0.0, Y, [&](std::int64_t p, double f) { K[0][p] = f; }).effort;
  auto scale0 = [&](std::int64_t p) { return atol + rtol * std::abs(Y[p]); };
  const double d0 = rms([&](std::int64_t p) { return std::pow(Y[p] / scale0(p), 2); });
  const double d1 = rms([&](std::int64_t p) { return std::pow(K[0][p] / scale0(p), 2); });
  const double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
  ops.for_each([&](std::int64_t p) { YA[p] = Y[p] + h0 * K[0][p]; });
  ops.stage(h0, YA, [&](std::int64_t p, double f) { YB[p] = f; });
  out.evaluations = 2;
  const double d2 = rms([&](std::int64_t p) { return std::pow((YB[p] - K[0][p]) / scale0(p), 2); }) / h0;
  const double h1 = (d1 <= 1e-15 && d2 <= 1e-15) ? std::max(1e-6, h0 * 1e-3) : std::pow(0.01 / std::max(d1, d2), 1.0 / 5);
  double h = std::min({100 * h0, h1, s.t_end, s.max_step});

  double t = 0;
  while (t < s.t_end) {
    const bool last = t + h >= s.t_end * (1 - 1e-14);
    if (last) h = s.t_end - t;
    if (!(h > 16 * std::numeric_limits<double>::epsilon() * std::max(1.0, t))) {
      out.status = Dp45Summary::Status::kStepTooSmall;
      break;
    }
    bool rejected = false;
    for (;;) {
      ops.for_each([&](std::int64_t p) { YA[p] = Y[p] + h * T::a[1][0] * K[0][p]; });
      // Stages 2..6: k_s from the stage state, the next stage state from it while the value is in
      // cache. The stage states alternate between YA and YB.
      double* in = YA;
      double* next = YB;
      // The effort E(t) = int e dt as one more state of the method (it does not feed back, so the
      // stages are the same): E += h sum_s b_s e_s, the 5th-order weights (b_7 = 0).
      double effort_step = T::a[6][0] * effort_now;
      // One stage with its index fixed at compile time: the sum over the earlier stages is
      // unrolled and reads each K_l through a local pointer (same order of operations as a loop).
      auto run_stage = [&](auto index) {
        constexpr int st = decltype(index)::value;
        const double* a = T::a[st + 1];
        double* Ks = K[st];
        const double* Kl[st];
        for (int l = 0; l < st; ++l) Kl[l] = K[l];
        double* to = next;
        // One value (f a double) or eight (StageLanes, core/integrators.h): the same arithmetic.
        effort_step += T::a[6][st] * ops.stage(t + T::c[st] * h, in, [&, Ks, to](std::int64_t p, auto f) {
          using V = decltype(f);
          StoreLanes(Ks + p, f);
          V v = a[st] * f;
          for (int l = 0; l < st; ++l) v += a[l] * LoadLanes<V>(Kl[l] + p);
          StoreLanes(to + p, LoadLanes<V>(Y + p) + h * v);
        }).effort;
        std::swap(in, next);
      };
      run_stage(std::integral_constant<int, 1>{});
      run_stage(std::integral_constant<int, 2>{});
      run_stage(std::integral_constant<int, 3>{});
      run_stage(std::integral_constant<int, 4>{});
      run_stage(std::integral_constant<int, 5>{});
      // Stage 7 at the new solution (first same as last), the error estimate in the same pass.
      double* ynew = in;
      const double* Ke[7];
      for (int l = 0; l < 7; ++l) Ke[l] = K[l];
      double* K6 = K[6];
      // One value or eight, the same arithmetic lane by lane; eight return their squares summed
      // in lane order from 0, as ApplyStageOp8 sums a scalar op's, so the two give the same bits.
      const StageSums last_stage = ops.stage(t + T::c[6] * h, ynew, [&](std::int64_t p, auto f) {
        using V = decltype(f);
        StoreLanes(K6 + p, f);
        V e{};
        for (int l = 0; l < 7; ++l) e += T::e[l] * LoadLanes<V>(Ke[l] + p);
        e *= h;
        const V y0 = AbsLanes(LoadLanes<V>(Y + p)), y1 = AbsLanes(LoadLanes<V>(ynew + p));
        const V sc = atol + rtol * simd::Select(y0 < y1, y1, y0);
        const V q = (e / sc) * (e / sc);
        if constexpr (std::is_same_v<V, double>) {
          return q;
        } else {
          double sum = 0;
          for (int l = 0; l < 8; ++l) sum += q[l];
          return sum;
        }
      });
      out.evaluations += 6;
      const double err = std::sqrt(ops.global(last_stage.op) / M);
      if (!std::isfinite(err)) {
        out.status = Dp45Summary::Status::kNotFinite;
        out.t = t + h;
        out.h = h;
        out.y = Y;
        return out;
      }
      if (err <= 1) {
        double factor = err == 0 ? 10.0 : std::min(10.0, 0.9 * std::pow(err, -0.2));
        if (rejected) factor = std::min(1.0, factor);
        out.effort += h * effort_step;
        effort_now = last_stage.effort;
        t = last ? s.t_end : t + h;
        // Accept: the new solution becomes y, its derivative the next k1; y's old buffer is a
        // stage buffer from now on.
        if (ynew == YA) {
          std::swap(Y, YA);
        } else {
          std::swap(Y, YB);
        }
        std::swap(K[0], K[6]);
        h = std::min(h * factor, s.max_step);
        break;
      }
      rejected = true;
      ++out.rejected;
      h *= std::max(0.2, 0.9 * std::pow(err, -0.2));
    }
    ++out.accepted;
    if (ops.accept(t, Y, out.accepted)) {
      out.status = Dp45Summary::Status::kStopped;
      break;
    }
  }
  out.t = t;
  out.h = h;
  out.y = Y;
  return out;
}

}  // namespace mfdc
