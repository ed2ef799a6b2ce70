#pragma once
// Extreme eigenvalues of a large symmetric Laplacian-type operator by the Lanczos three-term
// recurrence, in O(N) memory and one operator product per step.
// Reference (docs/methods.md [26]): Lanczos 1950, the three-term recurrence.
//
// Only the two ends of the spectrum are wanted, not eigenvectors, so no basis is stored and no
// reorthogonalization is done (besides a local one against the current vector): in finite
// precision lost orthogonality only produces extra copies ("ghosts") of eigenvalues that have
// already converged, which do not move the extreme Ritz values (Paige 1976). The Ritz values of
// the k x k tridiagonal are found by Sturm-sequence bisection, and their residual bounds
// beta_k |s_k| (s_k the last eigenvector component) from the same pivot recurrence, both O(k).
// A breakdown (beta_k ~ 0: the Krylov space is invariant, as for the complete graph, whose
// deflated Laplacian has a single eigenvalue) makes the Ritz values exact and ends the run.
//
// Implicitly restarted Lanczos (Spectra's SymEigsSolver) was the first choice; it returned
// garbage (|lambda| ~ 1e42) on the complete graph, where the Krylov space is invariant after one
// or two steps, and its repeated full reorthogonalization made it several times slower on
// Watts-Strogatz graphs of a million agents.

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>

#include "graphs/laplacian_operator.h"
#include "core/termination.h"

namespace mfdc {

struct LanczosOptions {
  /// An end of the spectrum has converged when its Ritz residual bound is at most tolerance *
  /// spread (spread = the larger |extreme Ritz value|; the eigenvalue error is then at most that),
  /// or - because without reorthogonalization the residual bounds level off near sqrt(eps) *
  /// spread once ghosts appear - when the bound is below 1e-4 * spread (the Ritz value is that
  /// close to an eigenvalue and converging geometrically) and the Ritz value moved by at most
  /// tolerance * |value| + 16 eps spread over the last third of the steps. Default 1e-10.
  double tolerance = 1e-10;
  /// Maximum number of operator products before giving up. Lanczos needs about
  /// log(1 / tolerance) / (2 sqrt(gap ratio)) steps, where the gap ratio is
  /// (lambda_3 - lambda_2) / (lambda_max - lambda_2): a few hundred for a Watts-Strogatz small
  /// world, but thousands for a 1000 x 1000 grid. Default 20000.
  Eigen::Index max_iterations = 20000;
  /// Work on the complement of the constant vector (P = I - 1 1^T / N applied to every Lanczos
  /// vector), so that a Laplacian's eigenvalue 0 is left out: the smallest eigenvalue found is
  /// then lambda_2. Default false.
  bool deflate_constant = false;
  /// Seed of the random start vector (fixed so that results are reproducible). Default 0x5eed.
  std::uint64_t seed = 0x5eed;
  /// Which ends must converge; an end not wanted is still reported (its last Ritz value) but does
  /// not hold the run. Shift-invert runs want only the largest. Defaults true, true.
  bool want_smallest = true;
  bool want_largest = true;

  /// Returns false and fills *error (naming the option and its value) when an option is invalid.
  bool IsValid(std::string* error) const;
};

enum class LanczosStatus {
  kConverged,          // the wanted ends converged (see LanczosOptions::tolerance)
  kInvariantSubspace,  // breakdown: the Ritz values are eigenvalues (to rounding)
  kMaxIterations,      // gave up; smallest/largest are the last Ritz values
};

struct LanczosSummary {
  LanczosStatus status = LanczosStatus::kMaxIterations;
  /// Smallest and largest Ritz values: the extreme eigenvalues of M (on 1^perp when deflating).
  double smallest = 0;
  double largest = 0;
  /// Residual bounds beta_k |s_k| of the two Ritz values when they were accepted.
  double smallest_residual = 0;
  double largest_residual = 0;
  /// Lanczos steps taken (= operator products).
  Eigen::Index iterations = 0;
  /// One line: status, values, residuals, iterations.
  std::string message;

  Termination termination() const {
    return status == LanczosStatus::kMaxIterations ? Termination::kNoConvergence : Termination::kSuccess;
  }
  bool ok() const { return termination() != Termination::kFailure; }
};

/// Smallest and largest eigenvalue of the symmetric operator `m` (its rows() >= 2, or >= 3 when
/// deflating). Asserts valid options; does not throw on non-convergence (see status).
LanczosSummary LanczosExtremeEigenvalues(const LaplacianOperator& m,
                                         const LanczosOptions& options = {});

/// The same for a symmetric operator given as y = M x on `dim` entries (e.g. a shift-invert
/// solve), with the same requirements on dim.
LanczosSummary LanczosExtremeEigenvalues(Eigen::Index dim,
                                         const std::function<void(const double* x, double* y)>& apply,
                                         const LanczosOptions& options = {});

}  // namespace mfdc
