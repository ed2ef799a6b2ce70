#pragma once
// Fixed-step integrators shared by the true-dynamics simulator and the learned models.

#include <Eigen/Core>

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

}  // namespace mfdc
