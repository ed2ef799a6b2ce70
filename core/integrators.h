#pragma once
// Fixed-step integrators shared by the true-dynamics simulator and the learned models, and the
// fused stage contract of the large-network integrators (FusedRk4Step; core/dormand_prince.h).

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <type_traits>

#include "core/simd.h"

namespace mfdc {

/// Scratch vectors for Rk4Step, sized once per trajectory.
template <typename Vector = Eigen::VectorXd>
struct Rk4Workspace {
  explicit Rk4Workspace(Eigen::Index n) {
    if constexpr (Vector::SizeAtCompileTime == Eigen::Dynamic) {
      for (Vector* v : {&k1, &k2, &k3, &k4, &tmp}) v->resize(n);
    }
  }
  Vector k1, k2, k3, k4, tmp;
};

/// Advances x by `substeps` classical RK4 steps of size dt with the input u held constant
/// (zero-order hold). f(x, u, dx) evaluates dx/dt = f(x, u) on raw pointers. Vector is a dynamic
/// or fixed-size Eigen column vector (fixed sizes let small agents run without loops).
template <typename Rhs, typename Vector>
void Rk4Step(const Rhs& f, const double* u, double dt, int substeps, Vector& x, Rk4Workspace<Vector>& w) {
  for (int s = 0; s < substeps; ++s) {
    f(x.data(), u, w.k1.data());
    w.tmp = x + 0.5 * dt * w.k1;
    f(w.tmp.data(), u, w.k2.data());
    w.tmp = x + 0.5 * dt * w.k2;
    f(w.tmp.data(), u, w.k3.data());
    w.tmp = x + dt * w.k3;
    f(w.tmp.data(), u, w.k4.data());
    x += (dt / 6.0) * (w.k1 + 2.0 * w.k2 + 2.0 * w.k3 + w.k4);
  }
}

/// What one pass of a fused stage reports: `effort`, what the evaluation itself returns (e.g. the
/// protocol's sum |u_i|^2), and `op`, the sum of the op's return values when it returns a double
/// (0 when it returns nothing), both summed in a fixed block order whatever the thread count.
struct StageSums {
  double effort = 0;
  double op = 0;
};

/// op(offset + p, f[p]) for p in [0, count); returns the sum of op's values, or 0 when op returns
/// nothing. The body of every fused stage's per-block loop.
template <typename Op>
double ApplyStageOp(Op& op, std::int64_t offset, const double* f, std::int64_t count) {
  if constexpr (std::is_void_v<std::invoke_result_t<Op&, std::int64_t, double>>) {
    for (std::int64_t p = 0; p < count; ++p) op(offset + p, f[p]);
    return 0.0;
  } else {
    double sum = 0;
    for (std::int64_t p = 0; p < count; ++p) sum += op(offset + p, f[p]);
    return sum;
  }
}

/// Eight consecutive values of a state vector in one vector (core/simd.h: one 512-bit register,
/// or narrower ones): the width at which a vector kernel hands its values to a stage op
/// that takes them (ApplyStageOp8), so the op's loads, arithmetic and stores are vectors too.
using StageLanes = simd::Double8;
/// The value at p (T = double) or the eight from p on (T = StageLanes).
template <typename T>
T LoadLanes(const double* p) {
  if constexpr (std::is_same_v<T, double>) {
    return *p;
  } else {
    T v;
    std::memcpy(&v, p, sizeof v);
    return v;
  }
}
inline void StoreLanes(double* p, double v) { *p = v; }
inline void StoreLanes(double* p, const StageLanes& v) { std::memcpy(p, &v, sizeof v); }
/// |v|, lane by lane for StageLanes (a NaN stays a NaN).
template <typename V>
V AbsLanes(const V& v) {
  return simd::Select(v < 0, -v, v);
}
/// How many of the values are not within [-bound, bound] (NaN included).
inline int CountBeyond(double v, double bound) { return std::abs(v) <= bound ? 0 : 1; }
inline int CountBeyond(const StageLanes& v, double bound) {
  const StageLanes a = AbsLanes(v);
  const auto within = a <= bound;  // -1 where within, 0 elsewhere (NaN)
  int n = 8;
  for (int l = 0; l < 8; ++l) n += static_cast<int>(within[l]);
  return n;
}

/// op(offset, f) on the eight values f at once where op takes StageLanes (a generic stage op
/// written with LoadLanes and StoreLanes, returning nothing or a count), else ApplyStageOp on them
/// one by one. Returns op's sum.
template <typename Op>
double ApplyStageOp8(Op& op, std::int64_t offset, const StageLanes& f) {
  if constexpr (std::is_invocable_v<Op&, std::int64_t, StageLanes>) {
    if constexpr (std::is_void_v<std::invoke_result_t<Op&, std::int64_t, StageLanes>>) {
      op(offset, f);
      return 0.0;
    } else {
      return static_cast<double>(op(offset, f));
    }
  } else {
    alignas(64) double values[8];
    std::memcpy(values, &f, sizeof values);
    return ApplyStageOp(op, offset, values, 8);
  }
}

/// One classical RK4 step from t0 to t1 = t0 + h over a state stored flat, fused for large
/// systems: no stage derivative is stored. stage(t, input, op) evaluates f at the stage state
/// `input` (time t) and calls op(index, f[index]) for every index while that value is in cache;
/// it returns StageSums. The step returns (e_1 + 2 e_2 + 2 e_3 + e_4) / 6 of the stages' efforts:
/// h times it is RK4's step of the effort integral E(t) = int e dt taken as one more state, whose
/// stages are the same (E does not feed back), so the effort is integrated to RK4's order. A and
/// B hold the stage states, S the running y + h/6 (k1 + 2 k2 + 2 k3) until the last stage writes
/// Y in place (that stage reads A only). `input` is writable: a distributed stage fills in the
/// halo part of it.
template <typename Stage>
double FusedRk4Step(double t0, double t1, double* Y, double* A, double* B, double* S, Stage&& stage) {
  const double h = t1 - t0, t_half = t0 + 0.5 * h;
  const double e1 = stage(t0, Y, [&](std::int64_t p, double f) {
    A[p] = Y[p] + 0.5 * h * f;
    S[p] = Y[p] + (h / 6.0) * f;
  }).effort;
  const double e2 = stage(t_half, A, [&](std::int64_t p, double f) {
    B[p] = Y[p] + 0.5 * h * f;
    S[p] += (h / 3.0) * f;
  }).effort;
  const double e3 = stage(t_half, B, [&](std::int64_t p, double f) {
    A[p] = Y[p] + h * f;
    S[p] += (h / 3.0) * f;
  }).effort;
  const double e4 = stage(t1, A, [&](std::int64_t p, double f) { Y[p] = S[p] + (h / 6.0) * f; }).effort;
  return (e1 + 2 * e2 + 2 * e3 + e4) / 6.0;
}

/// The classical RK4 step of an autonomous affine system f(y) = M y + c in Horner form. For such
/// f the four stages of FusedRk4Step combine to
///   y_new = y + h f(w3),  w3 = y + (h/2) f(w2),  w2 = y + (h/3) f(w1),  w1 = y + (h/4) f(y),
/// that is y_new = T(hM) y + h (I + hM/2 + (hM)^2/6 + (hM)^3/24) c with T(z) = 1 + z + z^2/2 +
/// z^3/6 + z^4/24, the same step in exact arithmetic. Each pass reads y and one stage vector and
/// writes one; no accumulator is kept, and the last pass updates Y in place (it reads A only):
/// 11 state-vector streams a step where FusedRk4Step moves 16. A and B hold the stage vectors.
/// stage(t, input, output, op) is FusedRk4Step's stage(t, input, op), told the array op writes
/// (the next pass's input: Y, A, B, A, then Y for the next step).
/// `check(p, y_new_p)` returns a count summed over the values in the last pass (CountBeyond a
/// divergence bound, say, so the new state is not read once more), or nothing (no sum is taken);
/// like the passes' ops it takes one value or eight (StageLanes, the eight from p on). Returns the
/// first stage's effort (the effort at y: the stage states are not RK4's, so they give no RK4
/// quadrature of it; a driver takes the trapezoid rule over the steps) and the sum of check. Not
/// for a time-dependent f: the stages' times are not those of RK4.
template <typename Stage, typename Check>
StageSums HornerRk4Step(double t0, double t1, double* Y, double* A, double* B, Stage&& stage, Check&& check) {
  const double h = t1 - t0;
  StageSums sums;
  // The ops take one value (f a double) or eight (StageLanes): the same arithmetic either way.
  // They hold their coefficients and arrays by value, so that a kernel working on its own copy
  // of an op keeps them in registers: held by reference, they are reloaded (and h divided by 3)
  // after each of the op's stores, which the compiler must assume may write anywhere.
  const double c1 = 0.25 * h, c2 = h / 3.0, c3 = 0.5 * h;
  sums.effort = stage(t0, Y, A, [Y, A, c1](std::int64_t p, auto f) {
    StoreLanes(A + p, LoadLanes<decltype(f)>(Y + p) + c1 * f);
  }).effort;
  stage(t0, A, B, [Y, B, c2](std::int64_t p, auto f) { StoreLanes(B + p, LoadLanes<decltype(f)>(Y + p) + c2 * f); });
  stage(t0, B, A, [Y, A, c3](std::int64_t p, auto f) { StoreLanes(A + p, LoadLanes<decltype(f)>(Y + p) + c3 * f); });
  sums.op = stage(t0, A, Y, [Y, h, check](std::int64_t p, auto f) {
    const auto v = LoadLanes<decltype(f)>(Y + p) + h * f;
    StoreLanes(Y + p, v);
    return check(p, v);
  }).op;
  return sums;
}

}  // namespace mfdc
