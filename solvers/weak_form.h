#pragma once
// Weak (integral) formulation of the sparse regression of eq. (10). Instead of differentiating
// noisy data (eq. 7), the model dx_k/dt = sum_j Gamma_jk theta_j(x, u) is integrated against
// compactly supported test functions phi_q over windows [a_q, b_q]. Integration by parts (phi_q
// vanishes at both ends of its window) moves the derivative onto phi_q:
//
//     -int phi_q'(t) x_k(t) dt = sum_j Gamma_jk int phi_q(t) theta_j(x(t), u(t)) dt,
//
// so no derivative of the data is ever taken and the noise enters only through weighted averages.
// One regression row per window:
//
//     G(q, j) = c int phi_q theta_j(x(t), u(t)) dt,   b(q, k) = -c int phi_q' x_k dt,
//
// with c = 1 / int phi_q dt (every row is a phi-weighted local mean of the strong equation, in the
// units of Theta and dx/dt: residuals and thresholds read as in the strong form; all windows have
// the same length, so every row has the same weight in the least-squares fit). G Gamma = b is then
// solved by Algorithm 1 exactly like Theta Gamma = Xdot: the rows [G | b] are reduced to a
// triangular factor (StreamingQr, p + n columns) and StlsqReduced (or any solver on R) runs on it
// unchanged.
//
// Test functions: phi(t) = (1 - s^2)^q, s = 2 (t - a) / (b - a) - 1 in [-1, 1], q = test_order.
// Windows of `window` samples start every `stride` samples (overlapping when stride < window).
//
// Quadrature: the composite trapezoid rule on the samples. phi and its first q - 1 derivatives
// vanish at the window ends, so for smooth integrands the rule is of very high order
// (Euler-Maclaurin); x is continuous with kinks where a held input switches (at samples), which
// costs O(h^2) per switch. Inputs are held between samples (zero-order hold, as the scenarios are
// simulated and as a digital controller applies them): on [t_i, t_{i+1}] the input is u_i, so the
// trapezoid on that interval uses theta(x_i, u_i) and theta(x_{i+1}, u_i), i.e. sample i enters
// with (theta(x_i, u_i) + theta(x_i, u_{i-1})) / 2. With `zero_order_hold` off the inputs are
// taken as continuous signals (the plain trapezoid on theta(x_i, u_i)); on held inputs that
// misplaces every switch by half a sample, a bias of about h / (2 window duration) relative on the
// rows that contain one (about 1e-4 on the paper's data at the default window).
//
// Reference (docs/methods.md [10]): Messenger and Bortz 2021, weak SINDy, whose test functions
// (1 - s^2)^q and integration by parts these are.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/candidate_library.h"
#include "solvers/least_squares.h"
#include "solvers/stlsq.h"
#include "core/termination.h"

namespace mfdc {

struct WeakFormOptions {
  /// Samples per window (the support of each test function), >= 5; 0 = automatic: m / 50 samples
  /// for m samples of data (50 window lengths over the data), at least 8 (test_order + 1) + 1 and
  /// at most m. On the paper's 25 s at h = 5e-5 that is 10,000 samples = 0.5 s, below the
  /// oscillators' periods of 2.5-6.3 s; measured there (STLSQ, threshold 0.05, noise std 1e-2),
  /// the worst coefficient error is 3.3e-4 at 0.125 s, 1.8e-4 at 0.5 s and 2.6e-4 at 2 s: shorter
  /// windows average less noise, longer ones make the columns of G smoother and more alike.
  int window = 0;
  /// Samples between the starts of consecutive windows, >= 1; 0 = automatic: window / 4 (rounded
  /// down, at least 1), so every sample is covered by about four windows.
  int stride = 0;
  /// Exponent q of the test function (1 - s^2)^q, >= 1 (phi must vanish at the ends). Default 4:
  /// phi'' ... phi''' vanish at the ends too, so the trapezoid rule is accurate to rounding on
  /// smooth stretches.
  int test_order = 4;
  /// Inputs held constant between samples (see above). Default true.
  bool zero_order_hold = true;

  /// The window and stride used for data of m samples (the automatic rules above resolved).
  int ResolvedWindow(Eigen::Index m) const;
  int ResolvedStride(Eigen::Index m) const;

  /// Messages name the field and its value: "WeakFormOptions::window = 3: expected ...".
  bool IsValid(std::string* error) const;
};

struct WeakFormSummary {
  enum class Status {
    kAssembled,
    kTooFewWindows,  // fewer windows than library terms: the regression is underdetermined
  };
  Status status = Status::kAssembled;
  std::string message;
  Termination termination() const { return status == Status::kAssembled ? Termination::kSuccess : Termination::kFailure; }
  bool ok() const { return termination() != Termination::kFailure; }
  int window = 0, stride = 0, test_order = 0;  // as resolved
  double window_seconds = 0;   // (window - 1) h
  Eigen::Index samples = 0;    // m
  Eigen::Index samples_used = 0;  // samples inside some window (the tail beyond the last is unused)
  Eigen::Index windows = 0;    // regression rows
  Eigen::Index input_switches = 0;  // samples where some input differs from the previous sample
};

/// Quadrature weights of one window of W samples spaced h: phi_weights[i] = c h phi(t_i) and
/// dphi_weights[i] = -c h phi'(t_i) (trapezoid; the end weights are zero because phi is), with
/// c = 1 / sum_i h phi(t_i). A row is then G = phi_weights^T Theta_window, b = dphi_weights^T X_window.
void WeakFormTestWeights(int window, int test_order, double h, Eigen::VectorXd* phi_weights,
                         Eigen::VectorXd* dphi_weights);

/// Folds the weak rows [G | b] of X (m x n states), U (m x k inputs, k may be 0) sampled every h
/// into *qr, which must have library.size() + n columns (fresh or holding other rows). Windows are
/// processed in parallel in tasks of consecutive windows, each reduced to its own factor, merged
/// in window order, so the factor does not depend on the thread count. Throws InputError for bad
/// options, shapes that do not match the library, h not positive, or a window longer than the data.
/// Fewer windows than terms is reported (status kTooFewWindows) after folding the rows.
WeakFormSummary ReduceWeakForm(const WeakFormOptions& options, const CandidateLibrary& library,
                               const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& U,
                               double h, StreamingQr* qr);

/// The same rows materialized, windows x (p + n): [G | b] (for inspection and small data).
Eigen::MatrixXd WeakFormRows(const WeakFormOptions& options, const CandidateLibrary& library,
                             const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& U,
                             double h, WeakFormSummary* summary = nullptr);

/// ReduceWeakForm then Algorithm 1 (StlsqReduced) on the factor: Gamma (p x n) of
/// G Gamma = b. Returns false with the reason in the summaries (too few windows, or a library
/// whose columns are dependent on this data); Gamma is then untouched.
bool IdentifyWeakForm(const WeakFormOptions& options, const StlsqOptions& stlsq, const CandidateLibrary& library,
                      const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& U, double h,
                      Eigen::MatrixXd* gamma, WeakFormSummary* summary, StlsqSummary* stlsq_summary);

}  // namespace mfdc
