#pragma once
// Fixed-step integrators shared by the true-dynamics simulator and the learned models.

#include <Eigen/Core>
#include <cstdint>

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

/// One classical RK4 step from t0 to t1 = t0 + h over a state stored flat, fused for large
/// systems: no stage derivative is stored. stage(t, input, op) evaluates f at the stage state
/// `input` (time t) and calls op(index, f[index]) for every index while that value is in cache;
/// it returns what the evaluation reports (e.g. the control effort), which is returned for the
/// first stage. A and B hold the stage states, S the running y + h/6 (k1 + 2 k2 + 2 k3) until the
/// last stage writes Y in place (that stage reads A only). `input` is writable: a distributed
/// stage fills in the halo part of it.
template <typename Stage>
double FusedRk4Step(double t0, double t1, double* Y, double* A, double* B, double* S, Stage&& stage) {
  const double h = t1 - t0, t_half = t0 + 0.5 * h;
  const double first = stage(t0, Y, [&](std::int64_t p, double f) {
    A[p] = Y[p] + 0.5 * h * f;
    S[p] = Y[p] + (h / 6.0) * f;
  });
  stage(t_half, A, [&](std::int64_t p, double f) {
    B[p] = Y[p] + 0.5 * h * f;
    S[p] += (h / 3.0) * f;
  });
  stage(t_half, B, [&](std::int64_t p, double f) {
    A[p] = Y[p] + h * f;
    S[p] += (h / 3.0) * f;
  });
  stage(t1, A, [&](std::int64_t p, double f) { Y[p] = S[p] + (h / 6.0) * f; });
  return first;
}

}  // namespace mfdc
