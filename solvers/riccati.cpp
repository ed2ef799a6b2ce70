#include "solvers/riccati.h"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <complex>
#include <cstddef>
#include <limits>
#include <vector>

#include "core/error.h"

// Fortran LAPACK (LP64, gfortran calling convention: trailing hidden lengths of CHARACTER arguments).
extern "C" {
using LapackSelect2 = int (*)(const double* real_part, const double* imag_part);
void dgees_(const char* jobvs, const char* sort, LapackSelect2 select, const int* n, double* a, const int* lda,
            int* sdim, double* wr, double* wi, double* vs, const int* ldvs, double* work, const int* lwork, int* bwork,
            int* info, std::size_t jobvs_len, std::size_t sort_len);
void dtrsyl_(const char* trana, const char* tranb, const int* isgn, const int* m, const int* n, const double* a,
             const int* lda, const double* b, const int* ldb, double* c, const int* ldc, double* scale, int* info,
             std::size_t trana_len, std::size_t tranb_len);
void dtrevc_(const char* side, const char* howmny, int* select, const int* n, const double* t, const int* ldt,
             double* vl, const int* ldvl, double* vr, const int* ldvr, const int* mm, int* m, double* work, int* info,
             std::size_t side_len, std::size_t howmny_len);
void dtrsna_(const char* job, const char* howmny, const int* select, const int* n, const double* t, const int* ldt,
             const double* vl, const int* ldvl, const double* vr, const int* ldvr, double* s, double* sep,
             const int* mm, int* m, double* work, const int* ldwork, int* iwork, int* info, std::size_t job_len,
             std::size_t howmny_len);
void dgebal_(const char* job, const int* n, double* a, const int* lda, int* ilo, int* ihi, double* scale, int* info,
             std::size_t job_len);
}

namespace mfdc {
namespace {

using Eigen::MatrixXcd;
using Eigen::MatrixXd;
using Eigen::VectorXcd;
using Eigen::VectorXd;
using ConstMatrixRef = Eigen::Ref<const MatrixXd>;

int SelectOpenLeftHalfPlane(const double* real_part, const double* /*imag_part*/) { return *real_part < 0.0 ? 1 : 0; }

struct RealSchur {
  MatrixXd T;  // quasi-upper-triangular
  MatrixXd Z;  // orthogonal Schur vectors: M = Z T Z^T
  VectorXd wr, wi;
  int selected = 0;  // number of leading eigenvalues with Re < 0 when sorted
  int info = 0;
};

// Real Schur form by LAPACK dgees; with sort_stable the eigenvalues with Re < 0 lead.
RealSchur ComputeRealSchur(MatrixXd M, bool sort_stable) {
  const int n = static_cast<int>(M.rows());
  RealSchur out;
  out.wr.resize(n);
  out.wi.resize(n);
  out.Z.resize(n, n);
  const char jobvs = 'V';
  const char sort = sort_stable ? 'S' : 'N';
  std::vector<int> bwork(static_cast<std::size_t>(n));
  int lwork = -1;
  double work_size = 0;
  dgees_(&jobvs, &sort, SelectOpenLeftHalfPlane, &n, M.data(), &n, &out.selected, out.wr.data(), out.wi.data(),
         out.Z.data(), &n, &work_size, &lwork, bwork.data(), &out.info, 1, 1);
  lwork = std::max(static_cast<int>(work_size), std::max(1, 3 * n));
  std::vector<double> work(static_cast<std::size_t>(lwork));
  dgees_(&jobvs, &sort, SelectOpenLeftHalfPlane, &n, M.data(), &n, &out.selected, out.wr.data(), out.wi.data(),
         out.Z.data(), &n, work.data(), &lwork, bwork.data(), &out.info, 1, 1);
  out.T = std::move(M);
  return out;
}

std::string FormatComplex(std::complex<double> z) { return fmt::format("{:.6g}{:+.6g}i", z.real(), z.imag()); }

void CheckFinite(const char* function, const char* name, const ConstMatrixRef& M) {
  if (!M.allFinite()) {
    throw InputError(fmt::format("{}: {} ({}x{}) has a non-finite entry", function, name, M.rows(), M.cols()));
  }
}

void CheckShape(const char* function, const char* name, const ConstMatrixRef& M, Eigen::Index rows, Eigen::Index cols,
                const char* why) {
  if (M.rows() != rows || M.cols() != cols) {
    throw InputError(
        fmt::format("{}: {} must be {}x{} ({}), got {}x{}", function, name, rows, cols, why, M.rows(), M.cols()));
  }
}

// Symmetric part of M, after checking that M is symmetric to `tolerance` (relative).
MatrixXd CheckedSymmetricPart(const char* function, const char* name, const ConstMatrixRef& M, double tolerance) {
  const double scale = std::max(1.0, M.cwiseAbs().maxCoeff());
  Eigen::Index row = 0, col = 0;
  const double asymmetry = (M - M.transpose()).cwiseAbs().maxCoeff(&row, &col);
  if (asymmetry > tolerance * scale) {
    throw InputError(fmt::format("{}: {} ({}x{}) is not symmetric: {}({},{}) = {:.17g} but {}({},{}) = {:.17g}",
                                 function, name, M.rows(), M.cols(), name, row, col, M(row, col), name, col, row,
                                 M(col, row)));
  }
  return 0.5 * (M + M.transpose());
}

void CheckPositiveDefinite(const char* function, const char* name, const MatrixXd& symmetric_matrix) {
  const Eigen::SelfAdjointEigenSolver<MatrixXd> eig(symmetric_matrix, Eigen::EigenvaluesOnly);
  const double smallest = eig.eigenvalues()(0);
  if (!(smallest > 0.0) || symmetric_matrix.llt().info() != Eigen::Success) {
    throw InputError(fmt::format("{}: {} ({}x{}) must be positive definite; its smallest eigenvalue is {:.6g}",
                                 function, name, symmetric_matrix.rows(), symmetric_matrix.cols(), smallest));
  }
}

// First eigenvalue lambda of A that is not clearly stable, Re(lambda) >= -threshold(lambda), at
// which the PBH matrix built by `pbh(lambda)` loses rank relative to `scale(lambda)`; returns false
// when there is none. A stable mode is stabilizable and detectable whatever B and Q are, so only the
// modes near or right of the axis need the O(n^3) test. A is real, so testing one eigenvalue of each
// conjugate pair suffices.
template <typename Window, typename BuildPbh, typename Scale>
bool FindRankDeficientMode(const VectorXcd& eigenvalues, const Window& threshold, double rank_tolerance, BuildPbh pbh,
                           Scale scale, std::complex<double>* mode, double* relative_sigma) {
  for (Eigen::Index i = 0; i < eigenvalues.size(); ++i) {
    const std::complex<double> lambda = eigenvalues(i);
    if (lambda.real() < -threshold(lambda) || lambda.imag() < 0.0) continue;
    const Eigen::JacobiSVD<MatrixXcd> svd(pbh(lambda));
    const VectorXd& s = svd.singularValues();
    const double reference = scale(lambda);
    const double smallest = s.size() == 0 ? 0.0 : s(s.size() - 1);
    if (!(smallest > rank_tolerance * reference)) {
      *mode = lambda;
      *relative_sigma = reference > 0.0 ? smallest / reference : 0.0;
      return true;
    }
  }
  return false;
}

// How far left of the axis an eigenvalue of A must be to count as clearly stable: its computed real
// part is off by about eps ||A||_F (a normal A) plus a relative rank_tolerance |lambda| for the rest.
// The former window rank_tolerance ||A||_F took in 413 of the 421 modes of CAREX example 20
// (||A||_F = 6.1e11, every Re lambda in [-145, -0.016]), each an O(n^3) SVD; this window takes none.
auto StabilityWindow(const MatrixXd& A, const RiccatiOptions& options) {
  const double absolute = 64 * std::numeric_limits<double>::epsilon() * A.norm();
  const double relative = options.rank_tolerance;
  return [absolute, relative](std::complex<double> lambda) { return absolute + relative * std::abs(lambda); };
}

// PBH stabilizability of (A, M): rank [A - lambda I, M] = n at every lambda(A) with Re >= 0.
bool IsStabilizable(const MatrixXd& A, const MatrixXd& M, const RiccatiOptions& options, std::string* message) {
  const Eigen::Index n = A.rows();
  const VectorXcd eigenvalues = Eigen::EigenSolver<MatrixXd>(A, false).eigenvalues();
  const auto threshold = StabilityWindow(A, options);
  auto pbh = [&](std::complex<double> lambda) {
    MatrixXcd out(n, n + M.cols());
    out.leftCols(n) = A.cast<std::complex<double>>();
    out.leftCols(n).diagonal().array() -= lambda;
    out.rightCols(M.cols()) = M.cast<std::complex<double>>();
    return out;
  };
  auto scale = [&](std::complex<double> lambda) { return A.norm() + std::abs(lambda) + M.norm(); };
  std::complex<double> mode;
  double relative_sigma = 0;
  if (FindRankDeficientMode(eigenvalues, threshold, options.rank_tolerance, pbh, scale, &mode, &relative_sigma)) {
    *message = fmt::format(
        "(A, B) is not stabilizable: the eigenvalue {} of A is uncontrollable (PBH: smallest singular value of "
        "[A - lambda I, B] is {:.3g} of its scale, below rank_tolerance {:.3g})",
        FormatComplex(mode), relative_sigma, options.rank_tolerance);
    return false;
  }
  return true;
}

// PBH detectability of (Q, A): no v != 0 with A v = lambda v, Q v = 0 and Re(lambda) >= 0. Such v lie
// in the null space N of Q, so the test is the column rank of (A - lambda I) N, which is cheap and
// needs no eigenvalues of A at all when Q is nonsingular (the usual case).
bool IsDetectable(const MatrixXd& A, const MatrixXd& Q, const RiccatiOptions& options) {
  const Eigen::SelfAdjointEigenSolver<MatrixXd> q_eig(Q);
  const VectorXd& q_values = q_eig.eigenvalues();
  const double q_scale = q_values.cwiseAbs().maxCoeff();
  std::vector<Eigen::Index> null_columns;
  for (Eigen::Index i = 0; i < q_values.size(); ++i) {
    if (std::abs(q_values(i)) <= options.rank_tolerance * q_scale) null_columns.push_back(i);
  }
  if (null_columns.empty()) return true;
  MatrixXd N(Q.rows(), static_cast<Eigen::Index>(null_columns.size()));
  for (std::size_t c = 0; c < null_columns.size(); ++c)
    N.col(static_cast<Eigen::Index>(c)) = q_eig.eigenvectors().col(null_columns[c]);
  const VectorXcd eigenvalues = Eigen::EigenSolver<MatrixXd>(A, false).eigenvalues();
  const auto threshold = StabilityWindow(A, options);
  auto pbh = [&](std::complex<double> lambda) {
    MatrixXcd shifted = A.cast<std::complex<double>>();
    shifted.diagonal().array() -= lambda;
    return MatrixXcd(shifted * N.cast<std::complex<double>>());
  };
  auto scale = [&](std::complex<double> lambda) { return A.norm() + std::abs(lambda) + Q.norm(); };
  std::complex<double> mode;
  double relative_sigma = 0;
  return !FindRankDeficientMode(eigenvalues, threshold, options.rank_tolerance, pbh, scale, &mode, &relative_sigma);
}

// The quadratic term G P of the equation. In the B, R form G = B R^-1 B^T is applied as
// B (R^-1 (B^T P)) through a Cholesky solve with R, never formed: with R nearly singular (CAREX
// example 8, cond(R) ~ 4e6) the formed G carries cond(R) eps relative error into every residual
// and Newton step, while the factored product keeps the residual at the level of its data.
struct QuadraticTerm {
  const MatrixXd* G = nullptr;  // G form
  const MatrixXd* B = nullptr;  // B, R form
  const Eigen::PartialPivLU<MatrixXd>* r_factor = nullptr;

  MatrixXd Times(const MatrixXd& P) const {
    if (G != nullptr) return *G * P;
    return *B * r_factor->solve(B->transpose() * P);
  }
  // P G P, associated as (P B) R^-1 (P B)^T: the error of the solve along R's ill-conditioned
  // directions then meets P B on both sides, as in the residual scipy reports.
  MatrixXd Sandwich(const MatrixXd& P) const {
    if (G != nullptr) return P * (*G * P);
    const MatrixXd PB = P * *B;
    return PB * r_factor->solve(PB.transpose());
  }
};

MatrixXd CareResidual(const MatrixXd& A, const QuadraticTerm& g, const MatrixXd& Q, const MatrixXd& P) {
  MatrixXd residual = A.transpose() * P;
  residual += residual.transpose().eval();
  MatrixXd pgp = g.Sandwich(P);
  residual -= 0.5 * (pgp + pgp.transpose());
  residual += Q;
  return residual;
}

void FillResidualAndClosedLoop(const MatrixXd& A, const QuadraticTerm& g, const MatrixXd& Q, const MatrixXd& P,
                               RiccatiSummary* summary) {
  const MatrixXd residual = CareResidual(A, g, Q, P);
  summary->residual_norm = residual.norm();
  const double p_norm = P.norm();
  summary->relative_residual = p_norm > 0.0 ? summary->residual_norm / p_norm : summary->residual_norm;
  summary->closed_loop_eigenvalues = Eigen::EigenSolver<MatrixXd>(A - g.Times(P), false).eigenvalues();
}

// Diagonal scaling s (powers of 2) that balances the row and column norms of M, as LAPACK dgebal
// with job 'S' (no permutation): s^-1 M s has about equal row and column norms. Ones on failure.
VectorXd BalancingScale(const MatrixXd& M) {
  const int size = static_cast<int>(M.rows());
  MatrixXd work = M;
  VectorXd scale(size);
  int ilo = 0, ihi = 0, info = 0;
  const char job = 'S';
  dgebal_(&job, &size, work.data(), &size, &ilo, &ihi, scale.data(), &info, 1);
  if (info != 0 || !scale.allFinite()) return VectorXd::Ones(size);
  return scale;
}

// Reciprocal condition numbers s_j of the eigenvalues of a quasi-triangular Schur form T (LAPACK
// dtrevc for the eigenvectors of T, dtrsna for s_j = |y_j^H x_j| with unit left and right
// eigenvectors). Zeros when LAPACK fails (every eigenvalue then counts as ill-conditioned).
VectorXd EigenvalueReciprocalConditions(const MatrixXd& T) {
  const int size = static_cast<int>(T.rows());
  MatrixXd vl(size, size), vr(size, size);
  std::vector<double> work(static_cast<std::size_t>(3 * size));
  std::vector<int> select(static_cast<std::size_t>(size), 1);
  int m = 0, info = 0;
  dtrevc_("B", "A", select.data(), &size, T.data(), &size, vl.data(), &size, vr.data(), &size, &size, &m,
          work.data(), &info, 1, 1);
  VectorXd s = VectorXd::Zero(size);
  if (info != 0) return s;
  VectorXd sep(size);
  int ldwork = 1;
  std::vector<int> iwork(1);
  dtrsna_("E", "A", select.data(), &size, T.data(), &size, vl.data(), &size, vr.data(), &size, s.data(), sep.data(),
          &size, &m, work.data(), &ldwork, iwork.data(), &info, 1, 1);
  if (info != 0) s.setZero();
  return s;
}

// Symplectic diagonal scaling of the Hamiltonian (the balancing of Benner 2001, "Symplectic
// balancing of Hamiltonian matrices", SISC 22(5), as scipy's solve_continuous_are does it): dgebal scales
// H to s^-1 H s with powers of 2, and d_i = 2^round((log2 s_i - log2 s_{n+i}) / 2) keeps the
// structure: with S = diag(d, d^-1), S^-1 H S is the Hamiltonian of A_b = D^-1 A D, G_b = D^-1 G
// D^-1, Q_b = D Q D, whose solution is P_b = D P D. Returns d (n entries).
VectorXd SymplecticScaling(const MatrixXd& H) {
  const Eigen::Index n = H.rows() / 2;
  const VectorXd scale = BalancingScale(H);
  VectorXd d = VectorXd::Ones(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double exponent = std::round(0.5 * (std::log2(scale(i)) - std::log2(scale(n + i))));
    if (std::isfinite(exponent)) d(i) = std::ldexp(1.0, static_cast<int>(std::clamp(exponent, -500.0, 500.0)));
  }
  return d;
}

// Schur method and Newton-Kleinman refinement on validated, symmetrised data; G is the formed
// quadratic term for the Hamiltonian, g its product for the residual and the refinement.
bool SolveWithG(const RiccatiOptions& options, const MatrixXd& A, const MatrixXd& G, const QuadraticTerm& g,
                const MatrixXd& Q, MatrixXd* P, RiccatiSummary* summary) {
  const Eigen::Index n = A.rows();
  P->resize(0, 0);

  MatrixXd H(2 * n, 2 * n);
  H << A, -G, -Q, -A.transpose();
  const VectorXd d = SymplecticScaling(H);
  const VectorXd d_inverse = d.cwiseInverse();
  // S^-1 H S with S = diag(d, d^-1): rows scaled by (d^-1, d), columns by (d, d^-1).
  VectorXd row_scale(2 * n), col_scale(2 * n);
  row_scale << d_inverse, d;
  col_scale << d, d_inverse;
  H = row_scale.asDiagonal() * H * col_scale.asDiagonal();
  const RealSchur schur = ComputeRealSchur(H, /*sort_stable=*/true);
  const int n_int = static_cast<int>(n);
  if (schur.info > 0 && schur.info <= 2 * n_int) {
    summary->status = RiccatiStatus::kLapackFailure;
    summary->message =
        fmt::format("dgees: the QR algorithm failed to converge on the Hamiltonian (info = {})", schur.info);
    return false;
  }
  if (schur.info != 0) {
    summary->status = RiccatiStatus::kIllConditioned;
    summary->message = fmt::format(
        "dgees: the stable eigenvalues of the Hamiltonian could not be reordered reliably (info = {}): they are "
        "too close to the unstable ones",
        schur.info);
    return false;
  }
  // On the axis: |Re lambda_j| <= imaginary_axis_tolerance * eps ||H_b||_F / s_j, s_j the reciprocal
  // condition number of lambda_j (LAPACK dtrsna; eps ||H||_F / s_j is its first-order error bound,
  // LAPACK Users' Guide 4.8). So an eigenvalue counts as on the axis when its distance from the axis
  // is within what rounding can move it. A bound relative to ||H||_F alone refused every small
  // eigenvalue of a badly scaled H (CAREX examples 6 and 13); a bound relative to |lambda| alone
  // cannot tell the well-conditioned pair of example 14 (|Re| / |lambda| = 5e-13, solvable) from a
  // defective pair meeting on the axis (example 11: split ~ sqrt(eps), s_j ~ sqrt(eps)).
  const VectorXd s = EigenvalueReciprocalConditions(schur.T);
  const double h_norm = H.norm();
  Eigen::Index closest = -1;
  double closest_ratio = std::numeric_limits<double>::infinity();  // |Re lambda| / error bound
  for (Eigen::Index i = 0; i < 2 * n; ++i) {
    const double bound = std::numeric_limits<double>::epsilon() * h_norm / std::max(s(i), 1e-300);
    // A defective pair meeting on the axis splits by about sqrt(eps) times the scale, never more.
    if (std::abs(schur.wr(i)) > std::sqrt(std::numeric_limits<double>::epsilon()) * h_norm) continue;
    const double ratio = std::abs(schur.wr(i)) / bound;
    if (ratio < closest_ratio) {
      closest_ratio = ratio;
      closest = i;
    }
  }
  if (closest >= 0 && closest_ratio <= options.imaginary_axis_tolerance) {
    summary->status = RiccatiStatus::kImaginaryAxisEigenvalues;
    summary->message = fmt::format(
        "the Hamiltonian has the eigenvalue {} on the imaginary axis (|Re| is {:.3g} times its rounding error bound "
        "eps ||H||_F / s = {:.3g}, within imaginary_axis_tolerance {:.3g}): no stabilizing solution exists (an "
        "uncontrollable or unobservable mode on the axis)",
        FormatComplex({schur.wr(closest), schur.wi(closest)}), closest_ratio,
        std::numeric_limits<double>::epsilon() * h_norm / std::max(s(closest), 1e-300),
        options.imaginary_axis_tolerance);
    return false;
  }
  if (schur.selected != n_int) {
    summary->status = RiccatiStatus::kNoStabilizingSolution;
    summary->message =
        fmt::format("the Hamiltonian has {} eigenvalues with Re < 0, expected n = {}", schur.selected, n_int);
    return false;
  }

  const MatrixXd U11 = schur.Z.topLeftCorner(n, n);
  const MatrixXd U21 = schur.Z.bottomLeftCorner(n, n);
  // P_b U11 = U21, i.e. U11^T P_b^T = U21^T: solve rather than invert U11.
  const Eigen::PartialPivLU<MatrixXd> lu(U11.transpose());
  summary->u11_reciprocal_condition = lu.rcond();
  if (!(summary->u11_reciprocal_condition >= options.min_reciprocal_condition)) {
    summary->status = RiccatiStatus::kIllConditioned;
    summary->message = fmt::format(
        "U11 of the stable invariant subspace is nearly singular (reciprocal condition {:.3g} < {:.3g}): the "
        "stabilizing solution is ill-conditioned or does not exist",
        summary->u11_reciprocal_condition, options.min_reciprocal_condition);
    return false;
  }
  MatrixXd solution = d_inverse.asDiagonal() * lu.solve(U21.transpose()).transpose() * d_inverse.asDiagonal();
  solution = 0.5 * (solution + solution.transpose()).eval();

  // Newton-Kleinman on the correction: linearising the residual at P gives
  // (A - G P)^T X + X (A - G P) = -Res(P).
  MatrixXd residual = CareResidual(A, g, Q, solution);
  double residual_norm = residual.norm();
  summary->refinement_steps = 0;
  for (int step = 0; step < options.max_refinement_steps; ++step) {
    const double p_norm = solution.norm();
    if (residual_norm <= options.refinement_tolerance * (p_norm > 0.0 ? p_norm : 1.0)) break;
    MatrixXd correction;
    try {
      correction = SolveContinuousLyapunov(A - g.Times(solution), -residual);
    } catch (const NumericalError&) {
      break;  // closed loop not stable at this iterate: keep the Schur solution and let the checks speak
    }
    MatrixXd candidate = solution + correction;
    candidate = 0.5 * (candidate + candidate.transpose()).eval();
    MatrixXd candidate_residual = CareResidual(A, g, Q, candidate);
    const double candidate_norm = candidate_residual.norm();
    if (!(candidate_norm < residual_norm)) break;
    solution = std::move(candidate);
    residual = std::move(candidate_residual);
    residual_norm = candidate_norm;
    ++summary->refinement_steps;
  }

  *P = std::move(solution);
  FillResidualAndClosedLoop(A, g, Q, *P, summary);
  Eigen::Index worst = 0;
  const double largest_real = summary->closed_loop_eigenvalues.real().maxCoeff(&worst);
  if (!(largest_real < 0.0)) {
    summary->status = RiccatiStatus::kNoStabilizingSolution;
    summary->message = fmt::format("A - G P has the eigenvalue {} with Re >= 0: P is not stabilizing",
                                   FormatComplex(summary->closed_loop_eigenvalues(worst)));
    return false;
  }
  if (!(summary->relative_residual <= options.max_relative_residual)) {
    summary->status = RiccatiStatus::kIllConditioned;
    summary->message = fmt::format("relative residual {:.3g} exceeds max_relative_residual {:.3g}",
                                   summary->relative_residual, options.max_relative_residual);
    return false;
  }
  summary->status = RiccatiStatus::kSolved;
  summary->message.clear();
  return true;
}

void CheckOptions(const char* function, const RiccatiOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(fmt::format("{}: {}", function, error));
}

}  // namespace

bool RiccatiOptions::IsValid(std::string* error) const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(imaginary_axis_tolerance)) {
    return Refuse(error, 
        fmt::format("RiccatiOptions::imaginary_axis_tolerance = {}: expected a finite number > 0", imaginary_axis_tolerance));
  }
  if (!positive(min_reciprocal_condition) || min_reciprocal_condition >= 1.0) {
    return Refuse(error, 
        fmt::format("RiccatiOptions::min_reciprocal_condition = {}: expected a number in (0, 1)", min_reciprocal_condition));
  }
  if (max_refinement_steps < 0) {
    return Refuse(error, fmt::format("RiccatiOptions::max_refinement_steps = {}: expected >= 0", max_refinement_steps));
  }
  if (!(std::isfinite(refinement_tolerance) && refinement_tolerance >= 0.0)) {
    return Refuse(error, 
        fmt::format("RiccatiOptions::refinement_tolerance = {}: expected a finite number >= 0", refinement_tolerance));
  }
  if (!positive(max_relative_residual)) {
    return Refuse(error, fmt::format("RiccatiOptions::max_relative_residual = {}: expected > 0", max_relative_residual));
  }
  if (!positive(rank_tolerance) || rank_tolerance >= 1.0) {
    return Refuse(error, fmt::format("RiccatiOptions::rank_tolerance = {}: expected a number in (0, 1)", rank_tolerance));
  }
  if (!(std::isfinite(symmetry_tolerance) && symmetry_tolerance >= 0.0)) {
    return Refuse(error, fmt::format("RiccatiOptions::symmetry_tolerance = {}: expected a finite number >= 0", symmetry_tolerance));
  }
  return true;
}

bool SolveContinuousRiccati(const RiccatiOptions& options, const ConstMatrixRef& A, const ConstMatrixRef& B,
                            const ConstMatrixRef& Q, const ConstMatrixRef& R, MatrixXd* P, RiccatiSummary* summary) {
  assert(P != nullptr && summary != nullptr);
  constexpr const char* kFunction = "SolveContinuousRiccati";
  CheckOptions(kFunction, options);
  const Eigen::Index n = A.rows();
  if (n == 0 || A.cols() != n) {
    throw InputError(fmt::format("{}: A must be square and non-empty, got {}x{}", kFunction, A.rows(), A.cols()));
  }
  if (B.rows() != n || B.cols() == 0) {
    throw InputError(
        fmt::format("{}: B must be {}xk with k >= 1 (A is {}x{}), got {}x{}", kFunction, n, n, n, B.rows(), B.cols()));
  }
  const Eigen::Index k = B.cols();
  CheckShape(kFunction, "Q", Q, n, n, "the size of A");
  CheckShape(kFunction, "R", R, k, k, "k x k for the k columns of B");
  CheckFinite(kFunction, "A", A);
  CheckFinite(kFunction, "B", B);
  CheckFinite(kFunction, "Q", Q);
  CheckFinite(kFunction, "R", R);
  const MatrixXd Qs = CheckedSymmetricPart(kFunction, "Q", Q, options.symmetry_tolerance);
  const MatrixXd Rs = CheckedSymmetricPart(kFunction, "R", R, options.symmetry_tolerance);
  CheckPositiveDefinite(kFunction, "R", Rs);

  *summary = RiccatiSummary{};
  const MatrixXd Ad = A;
  if (options.check_detectability) summary->detectable = IsDetectable(Ad, Qs, options);
  // G = B R^-1 B^T = W^T W with W = L^-1 B^T, R = L L^T: symmetric and PSD by construction. It is formed
  // for the Hamiltonian only; residuals and refinement apply R^-1 by the factor (QuadraticTerm).
  const Eigen::LLT<MatrixXd> llt(Rs);
  const MatrixXd Bd = B;
  const MatrixXd W = llt.matrixL().solve(Bd.transpose());
  const MatrixXd G = W.transpose() * W;
  QuadraticTerm g;
  g.B = &Bd;
  const Eigen::PartialPivLU<MatrixXd> r_lu(Rs);
  g.r_factor = &r_lu;
  if (SolveWithG(options, Ad, G, g, Qs, P, summary)) return true;
  // Success already proves stabilizability (A - B K is Hurwitz), so PBH only has to explain a failure.
  if (options.check_stabilizability && !IsStabilizable(Ad, B, options, &summary->message)) {
    summary->status = RiccatiStatus::kNotStabilizable;
    P->resize(0, 0);
  }
  return false;
}

bool SolveContinuousRiccati(const RiccatiOptions& options, const ConstMatrixRef& A, const ConstMatrixRef& G,
                            const ConstMatrixRef& Q, MatrixXd* P, RiccatiSummary* summary) {
  assert(P != nullptr && summary != nullptr);
  constexpr const char* kFunction = "SolveContinuousRiccati (G form)";
  CheckOptions(kFunction, options);
  const Eigen::Index n = A.rows();
  if (n == 0 || A.cols() != n) {
    throw InputError(fmt::format("{}: A must be square and non-empty, got {}x{}", kFunction, A.rows(), A.cols()));
  }
  CheckShape(kFunction, "G", G, n, n, "the size of A");
  CheckShape(kFunction, "Q", Q, n, n, "the size of A");
  CheckFinite(kFunction, "A", A);
  CheckFinite(kFunction, "G", G);
  CheckFinite(kFunction, "Q", Q);
  const MatrixXd Gs = CheckedSymmetricPart(kFunction, "G", G, options.symmetry_tolerance);
  const MatrixXd Qs = CheckedSymmetricPart(kFunction, "Q", Q, options.symmetry_tolerance);

  *summary = RiccatiSummary{};
  const MatrixXd Ad = A;
  if (options.check_detectability) summary->detectable = IsDetectable(Ad, Qs, options);
  QuadraticTerm g;
  g.G = &Gs;
  if (SolveWithG(options, Ad, Gs, g, Qs, P, summary)) return true;
  if (options.check_stabilizability) {
    const Eigen::SelfAdjointEigenSolver<MatrixXd> g_eig(Gs, Eigen::EigenvaluesOnly);
    const double g_scale = std::max(g_eig.eigenvalues().cwiseAbs().maxCoeff(), 1.0);
    const bool g_is_psd = g_eig.eigenvalues()(0) >= -options.rank_tolerance * g_scale;
    // range(G) = range(G^1/2) for G >= 0, so [A - lambda I, G] has the rank of the PBH matrix of (A, G^1/2).
    if (g_is_psd && !IsStabilizable(Ad, Gs, options, &summary->message)) {
      summary->status = RiccatiStatus::kNotStabilizable;
      P->resize(0, 0);
    }
  }
  return false;
}

MatrixXd LqrGain(const ConstMatrixRef& B, const ConstMatrixRef& R, const ConstMatrixRef& P) {
  constexpr const char* kFunction = "LqrGain";
  const Eigen::Index n = B.rows();
  const Eigen::Index k = B.cols();
  if (n == 0 || k == 0) throw InputError(fmt::format("{}: B must be non-empty, got {}x{}", kFunction, n, k));
  CheckShape(kFunction, "R", R, k, k, "k x k for the k columns of B");
  CheckShape(kFunction, "P", P, n, n, "n x n for the n rows of B");
  CheckFinite(kFunction, "B", B);
  CheckFinite(kFunction, "R", R);
  CheckFinite(kFunction, "P", P);
  const MatrixXd Rs = CheckedSymmetricPart(kFunction, "R", R, RiccatiOptions{}.symmetry_tolerance);
  CheckPositiveDefinite(kFunction, "R", Rs);
  return Rs.llt().solve(B.transpose() * P);
}

MatrixXd SolveContinuousLyapunov(const ConstMatrixRef& F, const ConstMatrixRef& C) {
  constexpr const char* kFunction = "SolveContinuousLyapunov";
  const Eigen::Index n = F.rows();
  if (n == 0 || F.cols() != n) {
    throw InputError(fmt::format("{}: F must be square and non-empty, got {}x{}", kFunction, F.rows(), F.cols()));
  }
  CheckShape(kFunction, "C", C, n, n, "the size of F");
  CheckFinite(kFunction, "F", F);
  CheckFinite(kFunction, "C", C);
  // Balanced: with F_b = D^-1 F D (D from dgebal), F_b^T X_b + X_b F_b = D C D and X = D^-1 X_b D^-1.
  // A badly scaled F (CAREX example 20: ||A||_F = 6.1e11 against |lambda| <= 5.8e5) otherwise
  // inflates the quasi-triangular T and dtrsyl's perturbation threshold eps ||T|| with it.
  const VectorXd d = BalancingScale(F);
  const RealSchur schur = ComputeRealSchur(d.cwiseInverse().asDiagonal() * F * d.asDiagonal(), /*sort_stable=*/false);
  if (schur.info != 0) {
    throw NumericalError(fmt::format("{}: dgees failed on F (info = {})", kFunction, schur.info));
  }
  // F_b = Z T Z^T turns the balanced equation into T^T Y + Y T = Z^T D C D Z with Y = Z^T X_b Z.
  MatrixXd Y = schur.Z.transpose() * (d.asDiagonal() * C * d.asDiagonal()) * schur.Z;
  const int n_int = static_cast<int>(n);
  const int isgn = 1;
  double scale = 1.0;
  int info = 0;
  dtrsyl_("T", "N", &isgn, &n_int, &n_int, schur.T.data(), &n_int, schur.T.data(), &n_int, Y.data(), &n_int, &scale,
          &info, 1, 1);
  if (info < 0) throw NumericalError(fmt::format("{}: dtrsyl rejected argument {}", kFunction, -info));
  if (info == 1) {
    throw NumericalError(fmt::format(
        "{}: F has eigenvalues lambda_i, lambda_j with lambda_i + lambda_j (nearly) zero; the equation is singular",
        kFunction));
  }
  if (!(scale > 0.0)) throw NumericalError(fmt::format("{}: dtrsyl returned scale {}", kFunction, scale));
  const VectorXd d_inverse = d.cwiseInverse();
  MatrixXd X = d_inverse.asDiagonal() * (schur.Z * (Y / scale) * schur.Z.transpose()) * d_inverse.asDiagonal();
  return X;
}

}  // namespace mfdc
