#pragma once
// Continuous algebraic Riccati equation (CARE)
//
//     A^T P + P A - P G P + Q = 0,        G = B R^-1 B^T  (or any symmetric G),
//
// solved for the stabilizing P (all eigenvalues of A - G P in the open left half-plane) by the
// Schur method (Laub 1979): the Hamiltonian H = [A, -G; -Q, -A^T] (2n x 2n), first scaled by a
// symplectic diagonal similarity (Benner 2001, as scipy's solve_continuous_are), is brought to real
// Schur form U^T H U = T with the n stable eigenvalues ordered first, and the first n Schur vectors
// [U11; U21] span the stable invariant subspace, so P = U21 U11^-1. A few Newton-Kleinman steps
// (Kleinman 1968; each a balanced Lyapunov solve) then take the residual down to rounding level; in
// the B, R form they apply R^-1 by an LU solve, never through the formed G (CAREX example 8).
// docs/riccati-carex.md has the CAREX benchmark results.
//
// This gives the gain of the Riccati-based consensus design that docs/paper-map.md puts beside the
// paper's condition (16): K = R^-1 B^T P, with the coupling gain scaled by 1 / lambda_2.

#include <Eigen/Core>
#include <string>

#include "core/enum_names.h"
#include "core/termination.h"

namespace mfdc {

enum class RiccatiStatus {
  kSolved,  // P is the stabilizing solution, its residual checked
  /// Some eigenvalue lambda of A with Re(lambda) >= 0 fails the PBH test rank [A - lambda I, B] = n:
  /// no feedback can move it, so no stabilizing solution exists.
  kNotStabilizable,
  /// H has eigenvalues on (or numerically at) the imaginary axis: no stabilizing solution.
  kImaginaryAxisEigenvalues,
  /// U11 is nearly singular, the Schur reordering failed, or the residual stayed large.
  kIllConditioned,
  /// The computed P does not stabilize A - G P (e.g. an indefinite G without a stabilizing solution).
  kNoStabilizingSolution,
  /// LAPACK reported a failure of its QR iteration or Sylvester solver.
  kLapackFailure,
};

/// "solved", "not stabilizable", ... for messages and logs.
template <>
struct EnumNames<RiccatiStatus> {
  static constexpr EnumName<RiccatiStatus> kTable[] = {
      {RiccatiStatus::kSolved, "solved"},
      {RiccatiStatus::kNotStabilizable, "not stabilizable"},
      {RiccatiStatus::kImaginaryAxisEigenvalues, "imaginary-axis eigenvalues"},
      {RiccatiStatus::kIllConditioned, "ill-conditioned"},
      {RiccatiStatus::kNoStabilizingSolution, "no stabilizing solution"},
      {RiccatiStatus::kLapackFailure, "LAPACK failure"}};
};

struct RiccatiOptions {
  /// An eigenvalue lambda of the symplectically balanced H_b counts as on the imaginary axis when
  /// |Re(lambda)| <= imaginary_axis_tolerance * eps ||H_b||_F / s(lambda), s the reciprocal
  /// condition number of lambda (LAPACK dtrsna; eps ||H_b||_F / s is its rounding error bound), and
  /// |Re(lambda)| <= sqrt(eps) ||H_b||_F (a defective pair meeting on the axis splits by about that
  /// much). So a well-conditioned eigenvalue close to the axis (CAREX example 14, |Re| / |lambda| =
  /// 5e-13, 356 times its error bound) is kept, and a defective pair on the axis (example 11, 0.06
  /// times its bound) is refused. Default 10.
  double imaginary_axis_tolerance = 10;
  /// kIllConditioned when the reciprocal condition estimate of U11 is below this.
  double min_reciprocal_condition = 1e-13;
  /// Newton-Kleinman steps after the Schur solution; 0 keeps the Schur solution as it is.
  int max_refinement_steps = 4;
  /// Refinement stops once relative_residual <= refinement_tolerance.
  double refinement_tolerance = 1e-15;
  /// kIllConditioned when the final relative_residual exceeds this.
  double max_relative_residual = 1e-8;
  /// When the solve fails, run the PBH stabilizability test (rank [A - lambda I, B] = n at every
  /// eigenvalue of A with Re >= 0) so an unstabilizable pair is reported as such. A successful solve
  /// needs no test: A - B K is then Hurwitz, which proves stabilizability. For the G form the test is
  /// on (A, G) and only when G is positive semidefinite (for an indefinite G it is not the question).
  /// Reference: M. L. J. Hautus, "Controllability and observability conditions of linear
  /// autonomous systems", Indag. Math. 31 (1969) 443-448 (the PBH test).
  bool check_stabilizability = true;
  /// A PBH matrix is rank deficient when its smallest singular value is below rank_tolerance times
  /// its largest. Only eigenvalues of A that are not clearly stable are tested: Re(lambda) >=
  /// -(rank_tolerance |lambda| + 64 eps ||A||_F); a stable mode is stabilizable and detectable.
  double rank_tolerance = 1e-10;
  /// Fill RiccatiSummary::detectable by the PBH test on (Q, A). It costs an eigen decomposition of A
  /// when Q is singular; turn it off when the answer is not wanted.
  bool check_detectability = true;
  /// Q, R and G count as symmetric when max |M - M^T| <= symmetry_tolerance * max(1, max |M|);
  /// they are then symmetrised.
  double symmetry_tolerance = 1e-10;

  /// False, with a message naming the option and its value, when an option is out of range.
  bool IsValid(std::string* error) const;
};

struct RiccatiSummary {
  RiccatiStatus status = RiccatiStatus::kLapackFailure;
  /// Empty on success; otherwise says what failed, with the offending eigenvalue or number.
  std::string message;
  Termination termination() const { return status == RiccatiStatus::kSolved ? Termination::kSuccess : Termination::kFailure; }
  bool ok() const { return termination() != Termination::kFailure; }
  /// ||A^T P + P A - P G P + Q||_F at the returned P.
  double residual_norm = 0;
  /// residual_norm / ||P||_F (residual_norm itself when P = 0).
  double relative_residual = 0;
  /// Eigenvalues of A - G P (n of them).
  Eigen::VectorXcd closed_loop_eigenvalues;
  /// Reciprocal condition estimate of U11 (1-norm).
  double u11_reciprocal_condition = 0;
  /// Newton-Kleinman steps taken.
  int refinement_steps = 0;
  /// PBH on (Q, A) at the eigenvalues of A with Re(lambda) >= 0: with Q >= 0 and a detectable
  /// pair the stabilizing P is also positive semidefinite. Information only: not a failure; false
  /// when RiccatiOptions::check_detectability is off.
  bool detectable = false;
};

/// Stabilizing solution P (n x n, symmetric) of A^T P + P A - P B R^-1 B^T P + Q = 0.
/// A: n x n, B: n x k, Q: n x n symmetric, R: k x k symmetric positive definite.
/// Returns true when summary->status is kSolved; *P is then the solution. On failure *P holds
/// the best candidate found (possibly empty) and the summary says why.
/// Throws InputError on mismatched sizes, non-finite entries, non-symmetric Q/R, R not positive
/// definite or invalid options.
bool SolveContinuousRiccati(const RiccatiOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& A,
                            const Eigen::Ref<const Eigen::MatrixXd>& B, const Eigen::Ref<const Eigen::MatrixXd>& Q,
                            const Eigen::Ref<const Eigen::MatrixXd>& R, Eigen::MatrixXd* P, RiccatiSummary* summary);

/// The same for a general symmetric G (n x n), possibly indefinite, as in H-infinity design
/// (G = B B^T - gamma^-2 E E^T): A^T P + P A - P G P + Q = 0.
bool SolveContinuousRiccati(const RiccatiOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& A,
                            const Eigen::Ref<const Eigen::MatrixXd>& G, const Eigen::Ref<const Eigen::MatrixXd>& Q,
                            Eigen::MatrixXd* P, RiccatiSummary* summary);

/// LQR gain K = R^-1 B^T P (k x n) for B (n x k), R (k x k, symmetric positive definite), P (n x n).
/// Throws InputError on mismatched sizes or an R that is not symmetric positive definite.
Eigen::MatrixXd LqrGain(const Eigen::Ref<const Eigen::MatrixXd>& B, const Eigen::Ref<const Eigen::MatrixXd>& R,
                        const Eigen::Ref<const Eigen::MatrixXd>& P);

/// Solves the Lyapunov equation F^T X + X F = C (F, C: n x n) by Bartels-Stewart on the real Schur
/// form of F. Needs lambda_i(F) + lambda_j(F) != 0 for all i, j (true for a stable F); throws
/// NumericalError otherwise. X is symmetric when C is.
Eigen::MatrixXd SolveContinuousLyapunov(const Eigen::Ref<const Eigen::MatrixXd>& F,
                                        const Eigen::Ref<const Eigen::MatrixXd>& C);

}  // namespace mfdc
