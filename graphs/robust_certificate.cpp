#include "graphs/robust_certificate.h"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "graphs/laplacian_spectrum.h"
#include "solvers/riccati.h"

namespace mfdc {

bool RobustCertificateOptions::IsValid(std::string* error) const {
  if (!(confidence > 0 && std::isfinite(confidence))) {
    return Refuse(error, fmt::format("RobustCertificateOptions::confidence = {}: expected a finite number > 0", confidence));
  }
  if (max_states < 1) {
    return Refuse(error, fmt::format("RobustCertificateOptions::max_states = {}: expected at least 1", max_states));
  }
  return true;
}

namespace {

// The largest singular value of a small dense matrix (0 for an empty one).
double SpectralNorm(const Eigen::MatrixXd& M) {
  if (M.size() == 0) return 0;
  return Eigen::JacobiSVD<Eigen::MatrixXd>(M).singularValues()[0];
}

}  // namespace

RobustCertificate CertifyRobustStability(const RobustCertificateOptions& options, const Eigen::SparseMatrix<double>& A_cl,
                                         const Graph& graph, const Eigen::Ref<const Eigen::VectorXd>& pinning,
                                         const GainDesign& design, const ProtocolOptions& protocol,
                                         const std::vector<AgentUncertainty>& uncertainty) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  const Eigen::Index N = graph.num_nodes();
  if (static_cast<Eigen::Index>(uncertainty.size()) != N) {
    throw InputError(fmt::format("{} agent uncertainties for {} agents", uncertainty.size(), N));
  }
  RobustCertificate c;
  c.confidence = options.confidence;
  if (A_cl.rows() > options.max_states) {
    c.message = fmt::format("robust certificate not computed: {} closed-loop states, more than {} (its Lyapunov equation is "
                            "dense)",
                            A_cl.rows(), options.max_states);
    return c;
  }
  // beta: the perturbation's norm per standard error.
  double sa = 0, sb = 0, k_max = 0, ki_max = 0;
  for (Eigen::Index i = 0; i < N; ++i) {
    const auto& u = uncertainty[static_cast<size_t>(i)];
    sa = std::max(sa, SpectralNorm(u.A.cwiseAbs()));
    sb = std::max(sb, SpectralNorm(u.B.cwiseAbs()));
    k_max = std::max(k_max, SpectralNorm(design.K[design.K.size() == 1 ? 0 : static_cast<size_t>(i)]));
    if (design.integral_gain.size()) ki_max = std::max(ki_max, std::abs(design.integral_gain[i]));
  }
  double beta = sa;
  if (protocol.protocol != Protocol::kNone) {
    const bool tracking = protocol.protocol == Protocol::kTracking;
    const double l_max = std::isfinite(design.lambda_max) ? design.lambda_max : ComputeLaplacianSpectrum(graph).lambda_max;
    // lambda_max(L + G) <= lambda_max(L) + max a_0i (Weyl).
    const double h_max = l_max + (tracking ? pinning.maxCoeff() : 0.0);
    beta = sa + sb * (h_max * k_max + ki_max);
  }
  const Eigen::MatrixXd F(A_cl);
  Eigen::MatrixXd X;
  try {
    X = SolveContinuousLyapunov(F, -Eigen::MatrixXd::Identity(F.rows(), F.cols()));
  } catch (const NumericalError& e) {
    c.message = fmt::format("robust certificate not computed: the nominal closed loop has no Lyapunov matrix ({})", e.what());
    return c;
  }
  const Eigen::VectorXd x_eigenvalues = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(0.5 * (X + X.transpose()), Eigen::EigenvaluesOnly).eigenvalues();
  if (!(x_eigenvalues.minCoeff() > 0) || !x_eigenvalues.allFinite()) {
    c.message = "robust certificate not computed: the nominal closed loop is not stable (its Lyapunov matrix is not positive definite)";
    return c;
  }
  c.computed = true;
  c.perturbation_per_sigma = beta;
  c.lyapunov_norm = x_eigenvalues.maxCoeff();
  const double per_sigma = 2 * c.lyapunov_norm * c.perturbation_per_sigma;
  c.largest_confidence = per_sigma > 0 ? 1 / per_sigma : std::numeric_limits<double>::infinity();
  c.margin = 1 - options.confidence * per_sigma;
  c.holds = c.margin > 0;
  c.message = fmt::format("robust certificate {} at {:g} standard errors: margin {:.4g}, holds up to {:.4g} standard errors "
                          "(||X||_2 = {:.4g}, ||E||_2 <= {:.4g} per standard error)",
                          c.holds ? "holds" : "FAILS", options.confidence, c.margin, c.largest_confidence, c.lyapunov_norm,
                          c.perturbation_per_sigma);
  return c;
}

}  // namespace mfdc
