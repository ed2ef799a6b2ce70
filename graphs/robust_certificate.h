#pragma once
// A certificate that a designed network controller stays stable for every agent model within
// kappa standard errors of the identified one: "identified, then designed" as a guarantee.
//
// The networked closed loop on the identified models is y' = A_cl y (graphs/consensus_design.h),
// and an agent whose coefficients lie in the box |A_i - Â_i| <= kappa S_A,i,
// |B_i - B̂_i| <= kappa S_B,i (entrywise, S the standard errors identification reports) changes it
// to A_cl + E with
//   E = blkdiag(dA_i) + blkdiag(dB_i) G,   G: the protocol's map from the state y to the inputs u,
// so ||E||_2 <= kappa beta,  beta = max_i ||S_A,i||_2 + max_i ||S_B,i||_2 ||G||_2
// (a matrix bounded entrywise by a nonnegative S has ||.||_2 <= ||S||_2; a block diagonal's norm is
// its largest block's), and ||G||_2 <= lambda_max(L + G_pin) max_i ||K_i||_2 + max_i |k_I,i|.
// With X > 0 from the Lyapunov equation A_cl^T X + X A_cl = -I, V = y^T X y decreases along
// A_cl + E whenever 2 ||X||_2 ||E||_2 < 1 (Patel & Toda, "Quantitative measures of robustness for
// multivariable systems", JACC 1980). The certificate therefore holds for kappa when
//   margin = 1 - 2 kappa beta ||X||_2 > 0,   the largest such kappa being 1 / (2 beta ||X||_2).
// It is sufficient, not necessary: a box can fail it and still hold only stable loops. Only the
// linear terms' errors enter (the design models are the linear parts); terms a model does not
// hold are taken as known to be absent.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <limits>
#include <string>
#include <vector>

#include "graphs/consensus_design.h"
#include "graphs/graph.h"

namespace mfdc {

/// One agent's standard errors, entrywise: S_A (n x n) and S_B (n x k), >= 0.
struct AgentUncertainty {
  Eigen::MatrixXd A, B;
};

struct RobustCertificateOptions {
  /// kappa, in standard errors. Default 3.
  double confidence = 3;
  /// Closed loops of more states are not certified (the Lyapunov equation is dense, O(states^3)).
  /// Default 2000.
  Eigen::Index max_states = 2000;
  bool IsValid(std::string* error) const;
};

struct RobustCertificate {
  bool computed = false;  // false: too large, no standard errors, or an unstable nominal loop
  bool holds = false;     // margin > 0 at options.confidence
  double confidence = 0;  // kappa asked
  // NaN unless computed:
  double margin = std::numeric_limits<double>::quiet_NaN();              // 1 - 2 kappa beta ||X||_2
  double largest_confidence = std::numeric_limits<double>::quiet_NaN();  // 1 / (2 beta ||X||_2) (inf when beta = 0)
  double lyapunov_norm = std::numeric_limits<double>::quiet_NaN();       // ||X||_2
  double perturbation_per_sigma = std::numeric_limits<double>::quiet_NaN();  // beta
  std::string message;
};

/// Certifies `A_cl` (the loop of `design` on the identified models, ClosedLoopMatrix's order)
/// against the uncertainty box of every agent. lambda_max(L) is the design's own
/// (GainDesign::lambda_max), computed here only for a design that has none (a given gain). Throws InputError for invalid options or an
/// uncertainty of the wrong size.
RobustCertificate CertifyRobustStability(const RobustCertificateOptions& options, const Eigen::SparseMatrix<double>& A_cl,
                                         const Graph& graph, const Eigen::Ref<const Eigen::VectorXd>& pinning,
                                         const GainDesign& design, const ProtocolOptions& protocol,
                                         const std::vector<AgentUncertainty>& uncertainty);

}  // namespace mfdc
