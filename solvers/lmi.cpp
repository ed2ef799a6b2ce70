#include "solvers/lmi.h"

#include <dsdp5.h>
#include <fmt/format.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <utility>

#include "core/error.h"

namespace mfdc {
namespace {

using Eigen::MatrixXd;
using ConstMatrixRef = Eigen::Ref<const MatrixXd>;

// Owns a DSDP solver and the data arrays it points into (DSDP does not copy them).
class DsdpProblem {
 public:
  DsdpProblem(int variables, int blocks) : variables_(variables) {
    Check(DSDPCreate(variables, &dsdp_), "DSDPCreate");
    Check(DSDPCreateSDPCone(dsdp_, blocks, &cone_), "DSDPCreateSDPCone");
  }
  ~DsdpProblem() {
    if (dsdp_ != nullptr) DSDPDestroy(dsdp_);
  }
  DsdpProblem(const DsdpProblem&) = delete;
  DsdpProblem& operator=(const DsdpProblem&) = delete;

  DSDP solver() const { return dsdp_; }

  void SetBlockSize(int block, int size) { Check(SDPConeSetBlockSize(cone_, block, size), "SDPConeSetBlockSize"); }

  // Data matrix of `variable` (1..m; 0 is the constant C) in `block`, from a dense symmetric matrix,
  // in DSDP's packed lower-triangular order: (i, j), i >= j, at i (i + 1) / 2 + j.
  void SetMatrix(int block, int variable, const MatrixXd& symmetric) {
    std::vector<int> index;
    std::vector<double> value;
    for (Eigen::Index i = 0; i < symmetric.rows(); ++i) {
      for (Eigen::Index j = 0; j <= i; ++j) {
        if (symmetric(i, j) != 0.0) {
          index.push_back(static_cast<int>(i * (i + 1) / 2 + j));
          value.push_back(symmetric(i, j));
        }
      }
    }
    if (index.empty()) return;
    indices_.push_back(std::move(index));
    values_.push_back(std::move(value));
    Check(SDPConeSetASparseVecMat(cone_, block, variable, static_cast<int>(symmetric.rows()), 1.0, 0,
                                  indices_.back().data(), values_.back().data(),
                                  static_cast<int>(indices_.back().size())),
          "SDPConeSetASparseVecMat");
  }

  void SetObjective(int variable, double b) { Check(DSDPSetDualObjective(dsdp_, variable, b), "DSDPSetDualObjective"); }

  std::vector<double> Y() const {
    std::vector<double> y(static_cast<std::size_t>(variables_));
    Check(DSDPGetY(dsdp_, y.data(), variables_), "DSDPGetY");
    return y;
  }

  static void Check(int info, const char* call) {
    if (info != 0) throw NumericalError(fmt::format("SolvePaper16Lmi: DSDP call {} failed (error {})", call, info));
  }

 private:
  int variables_;
  DSDP dsdp_ = nullptr;
  SDPCone cone_ = nullptr;
  std::vector<std::vector<int>> indices_;
  std::vector<std::vector<double>> values_;
};

SdpTermination FromDsdp(DSDPTerminationReason reason) {
  switch (reason) {
    case DSDP_CONVERGED: return SdpTermination::kConverged;
    case DSDP_MAX_IT: return SdpTermination::kMaxIterations;
    case DSDP_SMALL_STEPS: return SdpTermination::kSmallSteps;
    case DSDP_INDEFINITE_SCHUR_MATRIX: return SdpTermination::kIndefiniteSchurMatrix;
    case DSDP_INFEASIBLE_START: return SdpTermination::kInfeasibleStart;
    case DSDP_NUMERICAL_ERROR: return SdpTermination::kNumericalError;
    default: return SdpTermination::kOther;
  }
}

const char* SolutionTypeName(DSDPSolutionType type) {
  switch (type) {
    case DSDP_PDFEASIBLE: return "primal and dual feasible";
    case DSDP_UNBOUNDED: return "dual unbounded";
    case DSDP_INFEASIBLE: return "dual infeasible";
    default: return "feasibility unknown";
  }
}

void CheckInputs(const Paper16Options& options, const std::vector<MatrixXd>& A, const ConstMatrixRef& B, double beta,
                 double eta0) {
  constexpr const char* kFunction = "SolvePaper16Lmi";
  std::string error;
  if (!options.IsValid(&error)) throw InputError(fmt::format("{}: {}", kFunction, error));
  if (A.empty()) throw InputError(fmt::format("{}: no agents (A is an empty list)", kFunction));
  const Eigen::Index n = A[0].rows();
  if (n == 0) throw InputError(fmt::format("{}: A[0] is empty", kFunction));
  for (std::size_t i = 0; i < A.size(); ++i) {
    if (A[i].rows() != n || A[i].cols() != n) {
      throw InputError(
          fmt::format("{}: A[{}] must be {}x{} like A[0], got {}x{}", kFunction, i, n, n, A[i].rows(), A[i].cols()));
    }
    if (!A[i].allFinite()) throw InputError(fmt::format("{}: A[{}] has a non-finite entry", kFunction, i));
  }
  if (B.rows() != n || B.cols() == 0) {
    throw InputError(fmt::format("{}: B must be {}xk with k >= 1 (the agents are {}x{}), got {}x{}", kFunction, n, n, n,
                                 B.rows(), B.cols()));
  }
  if (!B.allFinite()) throw InputError(fmt::format("{}: B has a non-finite entry", kFunction));
  if (!(std::isfinite(beta) && beta > 0.0)) {
    throw InputError(fmt::format("{}: beta must be finite and > 0, got {}", kFunction, beta));
  }
  if (!(std::isfinite(eta0) && eta0 > 0.0)) {
    throw InputError(fmt::format("{}: eta0 must be finite and > 0, got {}", kFunction, eta0));
  }
  if (B.norm() == 0.0) throw InputError(fmt::format("{}: B is zero", kFunction));
}

}  // namespace

bool Paper16Options::IsValid(std::string* error) const {
  if (!(std::isfinite(gap_tolerance) && gap_tolerance > 0.0 && gap_tolerance < 1.0)) {
    return Refuse(error, fmt::format("Paper16Options::gap_tolerance = {}: expected a number in (0, 1)", gap_tolerance));
  }
  if (max_iterations < 1) {
    return Refuse(error, fmt::format("Paper16Options::max_iterations = {}: expected >= 1", max_iterations));
  }
  if (!(std::isfinite(max_relative_input_weight) && max_relative_input_weight > 0.0)) {
    return Refuse(error, fmt::format("Paper16Options::max_relative_input_weight = {}: expected a finite number > 0",
                            max_relative_input_weight));
  }
  if (!(std::isfinite(certification_tolerance) && certification_tolerance >= 0.0)) {
    return Refuse(error, fmt::format("Paper16Options::certification_tolerance = {}: expected a finite number >= 0",
                            certification_tolerance));
  }
  return true;
}

MatrixXd Paper16LeftHandSide(const ConstMatrixRef& A, const ConstMatrixRef& B, const ConstMatrixRef& P, double xi,
                             double beta, double eta0) {
  const Eigen::Index n = A.rows();
  if (n == 0 || A.cols() != n || B.rows() != n || P.rows() != n || P.cols() != n) {
    throw InputError(fmt::format("Paper16LeftHandSide: need A n x n, B n x k, P n x n; got A {}x{}, B {}x{}, P {}x{}",
                                 A.rows(), A.cols(), B.rows(), B.cols(), P.rows(), P.cols()));
  }
  const MatrixXd PB = P * B;
  MatrixXd lhs = A.transpose() * P;
  lhs += lhs.transpose().eval();
  lhs.noalias() -= 2.0 * beta * PB * PB.transpose();
  lhs.noalias() += xi * P * P;
  lhs.diagonal().array() += eta0 * eta0 / xi;
  return 0.5 * (lhs + lhs.transpose());
}

namespace {

// The normalised homogeneous problem: Q = Q0 + sum_k y_k Qk with trace(Q) = 1, xi, sigma and
// (in the first phase) the margin t.
struct NormalizedProblem {
  const std::vector<MatrixXd>* A = nullptr;
  MatrixXd BBt;
  double eta0_sq = 0;
  double sigma_max = 0;
  MatrixXd Q0;
  std::vector<MatrixXd> q_basis;
};

struct NormalizedPoint {
  MatrixXd Q;
  double xi = 0, sigma = 0, t = 0;
  SdpTermination status = SdpTermination::kOther;
  int iterations = 0;
  std::string note;
};

NormalizedProblem MakeProblem(const Paper16Options& options, const std::vector<MatrixXd>& A, const ConstMatrixRef& B,
                              double eta0) {
  NormalizedProblem problem;
  const Eigen::Index n = A[0].rows();
  problem.A = &A;
  problem.BBt = B * B.transpose();
  problem.eta0_sq = eta0 * eta0;
  double a_scale = 1.0;
  for (const MatrixXd& Ai : A) a_scale = std::max(a_scale, Eigen::JacobiSVD<MatrixXd>(Ai).singularValues()(0));
  const double b_norm = Eigen::JacobiSVD<MatrixXd>(MatrixXd(B)).singularValues()(0);
  problem.sigma_max = options.max_relative_input_weight * a_scale / (b_norm * b_norm);
  // Q = I/n + sum_a d_a (E_aa - E_nn) + sum_{i<j} q_ij (E_ij + E_ji): trace(Q) = 1 for every y.
  problem.Q0 = MatrixXd::Identity(n, n) / static_cast<double>(n);
  for (Eigen::Index a = 0; a + 1 < n; ++a) {
    MatrixXd D = MatrixXd::Zero(n, n);
    D(a, a) = 1.0;
    D(n - 1, n - 1) = -1.0;
    problem.q_basis.push_back(std::move(D));
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = i + 1; j < n; ++j) {
      MatrixXd S = MatrixXd::Zero(n, n);
      S(i, j) = S(j, i) = 1.0;
      problem.q_basis.push_back(std::move(S));
    }
  }
  return problem;
}

// Without `fixed_margin`: maximise t subject to LMI_i + t I <= 0, Q >= t I, 0 <= sigma <= sigma_max.
// With it: the same constraints at t = *fixed_margin, minimising sigma (the least feedback that
// keeps that margin), which gives a far better scaled certificate than the max-margin point, where
// sigma sits at its bound.
NormalizedPoint SolveNormalized(const Paper16Options& options, const NormalizedProblem& problem,
                                const double* fixed_margin) {
  // DSDP keeps process-wide state (operation tables, event logs), so one solve at a time.
  static std::mutex dsdp_mutex;
  const std::lock_guard<std::mutex> lock(dsdp_mutex);
  const std::vector<MatrixXd>& A = *problem.A;
  const int agents = static_cast<int>(A.size());
  const Eigen::Index n = problem.Q0.rows();
  const int n_int = static_cast<int>(n);
  const int q_count = static_cast<int>(problem.q_basis.size());
  // DSDP numbers variables from 1.
  const int xi_var = q_count + 1, sigma_var = q_count + 2;
  const int t_var = fixed_margin == nullptr ? q_count + 3 : 0;
  const int variables = fixed_margin == nullptr ? q_count + 3 : q_count + 2;
  const double tau = fixed_margin == nullptr ? 0.0 : *fixed_margin;

  // Blocks 0..agents-1: the LMI of each agent plus t I; block `agents`: t I - Q; last: the bounds of
  // sigma. Each is F0 + sum_k y_k F_k <= 0, i.e. DSDP's C - sum_k y_k A_k >= 0 with C = -F0, A_k = F_k.
  DsdpProblem sdp(variables, agents + 2);
  const MatrixXd I2n = MatrixXd::Identity(2 * n, 2 * n);
  const MatrixXd In = MatrixXd::Identity(n, n);
  for (int i = 0; i < agents; ++i) {
    sdp.SetBlockSize(i, 2 * n_int);
    auto lmi_term = [&](const MatrixXd& Qpart) {
      MatrixXd F = MatrixXd::Zero(2 * n, 2 * n);
      F.topLeftCorner(n, n) = A[i] * Qpart + Qpart * A[i].transpose();
      F.topRightCorner(n, n) = Qpart;
      F.bottomLeftCorner(n, n) = Qpart;
      return F;
    };
    sdp.SetMatrix(i, 0, -(lmi_term(problem.Q0) + tau * I2n));
    for (int k = 0; k < q_count; ++k) sdp.SetMatrix(i, k + 1, lmi_term(problem.q_basis[k]));
    MatrixXd F_xi = MatrixXd::Zero(2 * n, 2 * n);
    F_xi.topLeftCorner(n, n).diagonal().setOnes();
    F_xi.bottomRightCorner(n, n).diagonal().setConstant(-1.0 / problem.eta0_sq);
    sdp.SetMatrix(i, xi_var, F_xi);
    MatrixXd F_sigma = MatrixXd::Zero(2 * n, 2 * n);
    F_sigma.topLeftCorner(n, n) = -problem.BBt;
    sdp.SetMatrix(i, sigma_var, F_sigma);
    if (t_var != 0) sdp.SetMatrix(i, t_var, I2n);
  }
  sdp.SetBlockSize(agents, n_int);
  sdp.SetMatrix(agents, 0, problem.Q0 - tau * In);
  for (int k = 0; k < q_count; ++k) sdp.SetMatrix(agents, k + 1, -problem.q_basis[k]);
  if (t_var != 0) sdp.SetMatrix(agents, t_var, In);
  sdp.SetBlockSize(agents + 1, 2);
  MatrixXd bound_c = MatrixXd::Zero(2, 2), bound_sigma = MatrixXd::Zero(2, 2);
  bound_c(1, 1) = problem.sigma_max;
  bound_sigma(0, 0) = -1.0;
  bound_sigma(1, 1) = 1.0;
  sdp.SetMatrix(agents + 1, 0, bound_c);
  sdp.SetMatrix(agents + 1, sigma_var, bound_sigma);
  if (t_var != 0) {
    sdp.SetObjective(t_var, 1.0);
  } else {
    sdp.SetObjective(sigma_var, -1.0 / problem.sigma_max);
  }

  DsdpProblem::Check(DSDPSetGapTolerance(sdp.solver(), options.gap_tolerance), "DSDPSetGapTolerance");
  DsdpProblem::Check(DSDPSetMaxIts(sdp.solver(), options.max_iterations), "DSDPSetMaxIts");
  DsdpProblem::Check(DSDPSetup(sdp.solver()), "DSDPSetup");
  const int solve_info = DSDPSolve(sdp.solver());
  DSDPTerminationReason reason = CONTINUE_ITERATING;
  DSDPStopReason(sdp.solver(), &reason);
  DSDPSolutionType type = DSDP_PDUNKNOWN;
  DSDPGetSolutionType(sdp.solver(), &type);

  NormalizedPoint point;
  DSDPGetIts(sdp.solver(), &point.iterations);
  point.status = solve_info != 0 ? SdpTermination::kNumericalError : FromDsdp(reason);
  point.note = fmt::format("DSDP {}: {}, {}, {} iterations", fixed_margin == nullptr ? "max-margin" : "min-gain",
                           NameOf(point.status), SolutionTypeName(type), point.iterations);
  const std::vector<double> y = sdp.Y();
  point.Q = problem.Q0;
  for (int k = 0; k < q_count; ++k) point.Q += y[static_cast<std::size_t>(k)] * problem.q_basis[k];
  point.xi = y[static_cast<std::size_t>(xi_var - 1)];
  point.sigma = y[static_cast<std::size_t>(sigma_var - 1)];
  point.t = t_var != 0 ? y[static_cast<std::size_t>(t_var - 1)] : tau;
  return point;
}

struct Certificate {
  bool recovered = false;  // Q > 0 and xi > 0, so P and xi for (16) exist
  bool certified = false;
  double margin = std::numeric_limits<double>::infinity();
  int worst_agent = 0;
  std::vector<double> agent_margins;
  MatrixXd P;
  double xi = std::numeric_limits<double>::quiet_NaN();
};

// Maps a normalised point back to the given beta, (Q, xi, sigma) -> (s Q, s xi) with s sigma = 2 beta,
// and checks (16) itself. A larger sigma only adds -sigma B B^T to the LMI, so a vanishing sigma may
// be raised to a small floor without losing anything.
Certificate Certify(const Paper16Options& options, const NormalizedProblem& problem, const NormalizedPoint& point,
                    const ConstMatrixRef& B, double beta, double eta0) {
  Certificate out;
  const Eigen::Index n = point.Q.rows();
  const double sigma_used = std::max(point.sigma, 1e-6 * problem.sigma_max);
  const double s = 2.0 * beta / sigma_used;
  const MatrixXd Q = 0.5 * s * (point.Q + point.Q.transpose());
  const Eigen::LLT<MatrixXd> q_llt(Q);
  const bool q_positive = q_llt.info() == Eigen::Success &&
                          Eigen::SelfAdjointEigenSolver<MatrixXd>(Q, Eigen::EigenvaluesOnly).eigenvalues()(0) > 0.0;
  if (!q_positive || !(point.xi > 0.0) || !std::isfinite(s)) return out;
  out.recovered = true;
  out.P = q_llt.solve(MatrixXd::Identity(n, n));
  out.P = 0.5 * (out.P + out.P.transpose()).eval();
  out.xi = s * point.xi;
  const std::vector<MatrixXd>& A = *problem.A;
  const MatrixXd PB = out.P * B;
  out.certified = true;
  out.agent_margins.resize(A.size());
  for (std::size_t i = 0; i < A.size(); ++i) {
    const MatrixXd lhs = Paper16LeftHandSide(A[i], B, out.P, out.xi, beta, eta0);
    const double largest = Eigen::SelfAdjointEigenSolver<MatrixXd>(lhs, Eigen::EigenvaluesOnly).eigenvalues()(n - 1);
    out.agent_margins[i] = largest;
    const double term_scale = 2.0 * (A[i].transpose() * out.P).norm() + 2.0 * beta * PB.squaredNorm() +
                              out.xi * out.P.squaredNorm() +
                              problem.eta0_sq / out.xi * std::sqrt(static_cast<double>(n));
    if (!(largest < -options.certification_tolerance * term_scale)) out.certified = false;
    if (i == 0 || largest > out.margin) {
      out.margin = largest;
      out.worst_agent = static_cast<int>(i);
    }
  }
  return out;
}

}  // namespace

Paper16Summary SolvePaper16Lmi(const Paper16Options& options, const std::vector<MatrixXd>& A, const ConstMatrixRef& B,
                              double beta, double eta0) {
  CheckInputs(options, A, B, beta, eta0);
  const NormalizedProblem problem = MakeProblem(options, A, B, eta0);

  Paper16Summary result;
  result.margin = std::numeric_limits<double>::infinity();
  result.xi = std::numeric_limits<double>::quiet_NaN();
  const NormalizedPoint best = SolveNormalized(options, problem, nullptr);
  result.normalized_margin = best.t;
  result.status = best.status;
  result.solver_iterations = best.iterations;
  std::string notes = best.note;

  Certificate certificate;
  if (best.t > 0.0) {
    const double half = 0.5 * best.t;
    const NormalizedPoint economical = SolveNormalized(options, problem, &half);
    notes += "; " + economical.note;
    certificate = Certify(options, problem, economical, B, beta, eta0);
    result.solver_iterations += economical.iterations;
  }
  if (!certificate.certified) {
    Certificate at_best = Certify(options, problem, best, B, beta, eta0);
    if (at_best.certified || !certificate.recovered) certificate = std::move(at_best);
  }

  result.feasible = certificate.certified;
  if (certificate.recovered) {
    result.margin = certificate.margin;
    result.agent_margins = certificate.agent_margins;
    result.P = certificate.P;
    result.K = B.transpose() * certificate.P;
    result.xi = certificate.xi;
  }
  const int agents = static_cast<int>(A.size());
  if (result.feasible) {
    result.message = fmt::format(
        "(16) holds for all {} agents: largest eigenvalue of its left-hand side {:.6g} (agent {}), xi = {:.6g}, "
        "||K|| = {:.6g}; normalised SDP margin {:.6g} ({})",
        agents, result.margin, certificate.worst_agent, result.xi, result.K.norm(), result.normalized_margin, notes);
  } else if (result.normalized_margin > 0.0) {
    result.message = fmt::format(
        "undecided: the SDP reports margin {:.6g} > 0 but the check of (16) fails (largest eigenvalue {:.6g}, agent "
        "{}); the margin is too small to certify in double precision ({})",
        result.normalized_margin, result.margin, certificate.worst_agent, notes);
  } else {
    result.message = fmt::format(
        "(16) cannot be met (for any beta > 0, which only scales P): best normalised SDP margin {:.6g} <= 0 ({})",
        result.normalized_margin, notes);
  }
  return result;
}

}  // namespace mfdc
