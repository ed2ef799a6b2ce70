#pragma once
// The paper's consensus condition (16) as a semidefinite feasibility problem.
//
// (16): find P > 0 and xi > 0 with, for every agent i (A_i: n x n, common B: n x k),
//
//     A_i^T P + P A_i - 2 beta P B B^T P + xi P P + (eta_0^2 / xi) I  <  0.
//
// With Q = P^-1 and a Schur complement this is the linear matrix inequality (docs/paper-map.md)
//
//     [ A_i Q + Q A_i^T - 2 beta B B^T + xi I ,   Q              ]
//     [ Q                                     ,  -(xi/eta_0^2) I ]  <  0,   Q > 0.
//
// The LMI is not homogeneous in (Q, xi) because of the constant -2 beta B B^T, but replacing
// 2 beta by a free variable sigma >= 0 makes it so, and loses nothing: (Q, xi, sigma) solves the
// homogeneous LMI iff (s Q, s xi) solves the original one with 2 beta = s sigma. Consequences:
//   * whether (16) can be met does not depend on beta > 0 at all; beta only sets the size of P
//     (P scales like 1 / beta, and so does the gain K = B^T P);
//   * the homogeneous problem can be normalised by trace(Q) = 1, and its best margin
//         t* = max t  s.t.  LMI_i + t I <= 0 (all i),  Q - t I >= 0,  trace(Q) = 1,  0 <= sigma <= sigma_max
//     is positive when (16) is feasible and negative when it is not (how negative depends on
//     sigma_max: more feedback always gets closer, so an infeasible margin is small).
// A second SDP then finds, at half that margin, the least sigma (the least feedback), which gives a
// far better scaled P than the max-margin point, where sigma sits at its bound. Both SDPs are
// solved with DSDP 5 (one at a time: DSDP keeps global state). The answer is checked on (16) itself
// with Eigen, and feasibility is claimed only when that check passes for every agent.
//
// References (docs/methods.md [31, 32]): the Schur complement and LMI forms, Boyd, El Ghaoui,
// Feron and Balakrishnan 1994; the solver, Benson and Ye 2008 (DSDP5).
//
// For n = 2, B = [1 0]^T (the paper's oscillators) Finsler's lemma gives the exact condition:
// (16) is feasible iff some q with q_2 > 0 has a_i . q + eta_0 |q| < 0 for all i, a_i the second row
// of A_i. For (20)-(22) that is eta_0 < |(-1, -0.21)| = 1.0218, whatever the graph and beta.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "core/termination.h"

namespace mfdc {

/// How the SDP solver stopped (DSDP's termination reasons).
enum class SdpTermination {
  kConverged,
  kMaxIterations,
  kSmallSteps,
  kIndefiniteSchurMatrix,
  kInfeasibleStart,
  kNumericalError,
  kOther,
};

template <>
struct EnumNames<SdpTermination> {
  static constexpr EnumName<SdpTermination> kTable[] = {
      {SdpTermination::kConverged, "converged"},
      {SdpTermination::kMaxIterations, "iteration limit"},
      {SdpTermination::kSmallSteps, "short steps"},
      {SdpTermination::kIndefiniteSchurMatrix, "indefinite Schur matrix"},
      {SdpTermination::kInfeasibleStart, "infeasible start"},
      {SdpTermination::kNumericalError, "numerical error"},
      {SdpTermination::kOther, "other"}};
};

struct Paper16Options {
  /// DSDP's relative duality-gap stopping tolerance.
  double gap_tolerance = 1e-9;
  /// DSDP iteration limit.
  int max_iterations = 500;
  /// Upper bound of sigma (the stand-in for 2 beta in the normalised problem) relative to
  /// max(1, max_i ||A_i||_2) / ||B||_2^2. Feasible points may need a large sigma (feedback that is
  /// strong relative to the drift); the bound keeps the SDP's solution set bounded.
  double max_relative_input_weight = 1e4;
  /// Feasibility is claimed only when, for every agent, the largest eigenvalue of the left-hand
  /// side of (16) is below -certification_tolerance times the sum of the norms of its four terms
  /// (so rounding in forming it cannot make it look negative).
  double certification_tolerance = 1e-12;

  bool IsValid(std::string* error) const;
};

struct Paper16Summary {
  /// True only when the independent check of (16) passed for every agent.
  bool feasible = false;
  /// max over agents of lambda_max(A_i^T P + P A_i - 2 beta P B B^T P + xi P P + eta_0^2/xi I);
  /// negative when (16) is met. +infinity when no P > 0, xi > 0 could be recovered.
  double margin = 0;
  /// The same largest eigenvalue per agent.
  std::vector<double> agent_margins;
  /// t* of the normalised SDP (trace(Q) = 1): > 0 when (16) is feasible, < 0 when it is not.
  double normalized_margin = 0;
  /// P = Q^-1 (n x n) for the given beta, K = B^T P (k x n), xi > 0 (empty / NaN when not recovered).
  Eigen::MatrixXd P, K;
  double xi = 0;
  /// How the max-margin SDP stopped; solver_iterations counts both SDPs. termination() is the
  /// solver's, not the verdict on (16): a converged SDP may well find it infeasible.
  SdpTermination status = SdpTermination::kOther;
  Termination termination() const {
    return status == SdpTermination::kConverged       ? Termination::kSuccess
           : status == SdpTermination::kMaxIterations ? Termination::kNoConvergence
                                                      : Termination::kFailure;
  }
  bool ok() const { return termination() != Termination::kFailure; }
  int solver_iterations = 0;
  std::string message;
};

/// Left-hand side of (16): A^T P + P A - 2 beta P B B^T P + xi P P + (eta_0^2 / xi) I (n x n).
/// Throws InputError on mismatched sizes.
Eigen::MatrixXd Paper16LeftHandSide(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                    const Eigen::Ref<const Eigen::MatrixXd>& B,
                                    const Eigen::Ref<const Eigen::MatrixXd>& P, double xi, double beta, double eta0);

/// Decides (16) for agents A (each n x n, at least one), common input matrix B (n x k), beta > 0
/// (lambda_2 of the Laplacian for an undirected graph) and eta0 > 0 (eq. 17; 2 sqrt(N) for an
/// undirected graph of N agents). Throws InputError on empty or mismatched inputs, non-finite
/// entries, beta <= 0, eta0 <= 0 or invalid options. An SDP that stops early is reported in
/// status and the message, not thrown; `feasible` follows the check of (16) alone.
Paper16Summary SolvePaper16Lmi(const Paper16Options& options, const std::vector<Eigen::MatrixXd>& A,
                              const Eigen::Ref<const Eigen::MatrixXd>& B, double beta, double eta0);

}  // namespace mfdc
