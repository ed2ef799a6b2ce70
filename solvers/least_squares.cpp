#include "solvers/least_squares.h"

#include <SuiteSparseQR.hpp>
#include <fmt/format.h>

#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

#include "core/error.h"
#include "solvers/internal/cholmod_views.h"

namespace mfdc {

StreamingQr::StreamingQr(int cols) : r_(Eigen::MatrixXd::Zero(cols, cols)) {}

namespace {

// Folds the rows of B (b x c, column-major, overwritten) into the upper triangle R (c x c).
// Column j's reflector has non-zeros only at R(j, j) and B(:, j), so each application costs
// O(b) per column instead of O(b + c).
void FoldRows(Eigen::MatrixXd& R, Eigen::Ref<Eigen::MatrixXd> B) {
  const Eigen::Index c = R.cols();
  for (Eigen::Index j = 0; j < c; ++j) {
    auto bj = B.col(j);
    const double sigma = bj.squaredNorm();
    if (sigma == 0.0) continue;  // nothing to annihilate
    const double alpha = R(j, j);
    const double norm = std::sqrt(alpha * alpha + sigma);
    const double beta = alpha <= 0 ? norm : -norm;  // sign chosen to avoid cancellation
    const double v0 = alpha - beta;                 // reflector v = [1; bj / v0]
    const double tau = (beta - alpha) / beta;
    bj /= v0;
    if (j + 1 < c) {
      auto rest = B.rightCols(c - j - 1);
      // w = R(j, j+1:) + v_B^T B(:, j+1:)
      Eigen::RowVectorXd w = R.row(j).tail(c - j - 1) + bj.transpose() * rest;
      w *= tau;
      R.row(j).tail(c - j - 1) -= w;
      rest.noalias() -= bj * w;
    }
    R(j, j) = beta;
    bj.setZero();
  }
}

}  // namespace

void StreamingQr::AddRows(const Eigen::Ref<const Eigen::MatrixXd>& block) {
  if (block.cols() != r_.cols()) {
    throw InputError(fmt::format("StreamingQr::AddRows: block has {} columns, expected {}", block.cols(), r_.cols()));
  }
  work_ = block;
  FoldRows(r_, work_);
  rows_ += block.rows();
}

void StreamingQr::AddRowsInPlace(Eigen::Ref<Eigen::MatrixXd> block) {
  assert(block.cols() == r_.cols());
  FoldRows(r_, block);
  rows_ += block.rows();
}

void StreamingQr::Merge(const StreamingQr& other) {
  Eigen::MatrixXd rows = other.r_;
  FoldRows(r_, rows);
  rows_ += other.rows_;
}

RankCheck CheckRank(const Eigen::Ref<const Eigen::MatrixXd>& R, double tolerance,
                    const std::vector<std::string>& names) {
  RankCheck check;
  const Eigen::Index p = R.cols();
  Eigen::VectorXd norms = R.colwise().norm().transpose();
  Eigen::MatrixXd scaled = R;
  for (Eigen::Index j = 0; j < p; ++j) {
    if (norms[j] > 0) scaled.col(j) /= norms[j];
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(scaled, Eigen::ComputeFullV);
  const Eigen::VectorXd& s = svd.singularValues();
  const double smax = s.size() ? s[0] : 0.0;
  check.rank = 0;
  for (Eigen::Index i = 0; i < s.size(); ++i)
    if (s[i] > tolerance * smax) ++check.rank;
  const double smin = s.size() ? s[s.size() - 1] : 0.0;
  check.condition_number = smin > 0 ? smax / smin : std::numeric_limits<double>::infinity();
  check.full_rank = check.rank == p && std::all_of(norms.begin(), norms.end(), [](double v) { return v > 0; });
  if (check.full_rank) return check;

  // The right singular vectors of the (numerically) zero singular values span the dependent
  // combinations of columns; any basis of that space may come out, so a column is named when it
  // has weight in the space, i.e. when its projection onto it is not small.
  const Eigen::Index null_dim = std::max<Eigen::Index>(1, p - check.rank);
  const Eigen::VectorXd weight = svd.matrixV().rightCols(null_dim).rowwise().norm();
  std::string list;
  for (Eigen::Index j = 0; j < p; ++j) {
    if (norms[j] == 0 || weight[j] > 0.1) {
      check.dependent.push_back(static_cast<int>(j));
      if (!list.empty()) list += ", ";
      list += names.size() == static_cast<size_t>(p) ? fmt::format("'{}'", names[static_cast<size_t>(j)])
                                                      : fmt::format("column {}", j);
      if (norms[j] == 0) list += " (all zero)";
    }
  }
  check.message = fmt::format(
      "library is rank deficient on this data (rank {} of {}, condition number {:.3g}): {} are linearly "
      "dependent (e.g. a constant input is collinear with '1'); remove terms or use a more exciting input",
      check.rank, p, check.condition_number, list);
  return check;
}

Eigen::VectorXd SolveLeastSquaresDense(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                       const Eigen::Ref<const Eigen::VectorXd>& b, double ridge) {
  if (ridge > 0) {
    Eigen::MatrixXd Aa(A.rows() + A.cols(), A.cols());
    Aa << A, std::sqrt(ridge) * Eigen::MatrixXd::Identity(A.cols(), A.cols());
    Eigen::VectorXd ba(A.rows() + A.cols());
    ba << b, Eigen::VectorXd::Zero(A.cols());
    return Aa.colPivHouseholderQr().solve(ba);
  }
  return A.colPivHouseholderQr().solve(b);
}

namespace {

using internal::Cholmod;
using internal::CholmodDenseView;
using internal::CholmodSparseView;

Eigen::SparseMatrix<double> WithRidgeRows(const Eigen::SparseMatrix<double>& A, double ridge) {
  if (ridge <= 0) return A;
  Eigen::SparseMatrix<double> Aa(A.rows() + A.cols(), A.cols());
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(static_cast<size_t>(A.nonZeros() + A.cols()));
  for (int j = 0; j < A.outerSize(); ++j)
    for (Eigen::SparseMatrix<double>::InnerIterator it(A, j); it; ++it) t.emplace_back(it.row(), j, it.value());
  for (Eigen::Index j = 0; j < A.cols(); ++j) t.emplace_back(A.rows() + j, j, std::sqrt(ridge));
  Aa.setFromTriplets(t.begin(), t.end());
  return Aa;
}

}  // namespace

Eigen::VectorXd SolveLeastSquaresSparse(const Eigen::SparseMatrix<double>& A,
                                        const Eigen::Ref<const Eigen::VectorXd>& b, double ridge) {
  const Eigen::SparseMatrix<double> Aa = WithRidgeRows(A, ridge);
  Eigen::VectorXd ba = Eigen::VectorXd::Zero(Aa.rows());
  ba.head(b.size()) = b;
  Cholmod chol;
  CholmodSparseView a(Aa);
  cholmod_dense bd = CholmodDenseView(ba);
  cholmod_dense* x = SuiteSparseQR<double>(SPQR_ORDERING_DEFAULT, SPQR_DEFAULT_TOL, &a.view, &bd, &chol.cc);
  if (x == nullptr) throw NumericalError(fmt::format("SuiteSparseQR failed (status {})", chol.cc.status));
  Eigen::VectorXd result = Eigen::Map<Eigen::VectorXd>(static_cast<double*>(x->x), A.cols());
  cholmod_l_free_dense(&x, &chol.cc);
  return result;
}

Eigen::MatrixXd SparseQrFactorR(const Eigen::SparseMatrix<double>& A) {
  Cholmod chol;
  CholmodSparseView a(A);
  cholmod_sparse* R = nullptr;
  SuiteSparse_long* E = nullptr;
  // Fixed ordering and no rank-revealing tolerance: the columns of R stay in A's order, and the
  // rank is judged by CheckRank's singular values, not by SPQR's heuristic.
  const SuiteSparse_long rank =
      SuiteSparseQR<double>(SPQR_ORDERING_FIXED, -1.0, static_cast<SuiteSparse_long>(A.cols()), &a.view, &R, &E, &chol.cc);
  if (rank < 0 || R == nullptr) throw NumericalError(fmt::format("SuiteSparseQR failed (status {})", chol.cc.status));
  Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(A.cols(), A.cols());
  const auto* p = static_cast<const SuiteSparse_long*>(R->p);
  const auto* i = static_cast<const SuiteSparse_long*>(R->i);
  const auto* x = static_cast<const double*>(R->x);
  for (size_t j = 0; j < R->ncol; ++j)
    for (SuiteSparse_long k = p[j]; k < p[j + 1]; ++k)
      if (i[k] < dense.rows()) dense(i[k], static_cast<Eigen::Index>(j)) = x[k];
  cholmod_l_free_sparse(&R, &chol.cc);
  if (E) cholmod_l_free(static_cast<size_t>(A.cols()), sizeof(SuiteSparse_long), E, &chol.cc);
  return dense;
}

}  // namespace mfdc

namespace mfdc {

Eigen::MatrixXd LeastSquaresStandardErrors(const Eigen::Ref<const Eigen::MatrixXd>& R, int p, std::int64_t rows,
                                           const Eigen::Ref<const Eigen::MatrixXd>& gamma, Eigen::MatrixXd* refit) {
  assert(R.rows() == R.cols() && gamma.rows() == p && R.cols() == p + gamma.cols());
  const Eigen::Index n = gamma.cols();
  Eigen::MatrixXd se = Eigen::MatrixXd::Zero(p, n);
  if (refit) *refit = Eigen::MatrixXd::Zero(p, n);
  for (Eigen::Index k = 0; k < n; ++k) {
    std::vector<int> active;
    for (int j = 0; j < p; ++j)
      if (gamma(j, k) != 0) active.push_back(j);
    const auto s = static_cast<Eigen::Index>(active.size());
    if (s == 0) continue;
    // Rows of [R_S | R_y] below p + k are zero, so the first p + k + 1 rows carry the whole problem.
    const Eigen::Index r = p + k + 1;
    Eigen::MatrixXd A(r, s);
    for (Eigen::Index c = 0; c < s; ++c) A.col(c) = R.col(active[static_cast<size_t>(c)]).head(r);
    const Eigen::VectorXd y = R.col(p + k).head(r);
    const Eigen::HouseholderQR<Eigen::MatrixXd> qr(A);
    const Eigen::MatrixXd Rs = qr.matrixQR().topRows(s).triangularView<Eigen::Upper>();
    const double smallest = Rs.diagonal().cwiseAbs().minCoeff(), largest = Rs.diagonal().cwiseAbs().maxCoeff();
    if (rows <= s || !(smallest > 1e-14 * largest)) {
      for (int j : active) se(j, k) = std::numeric_limits<double>::infinity();
      continue;
    }
    const Eigen::VectorXd qty = qr.householderQ().transpose() * y;
    const Eigen::VectorXd g = Rs.triangularView<Eigen::Upper>().solve(qty.head(s));
    const double rss = qty.tail(r - s).squaredNorm();
    const double sigma2 = rss / static_cast<double>(rows - s);
    // diag((Rs^T Rs)^-1) = squared row norms of Rs^-1.
    const Eigen::MatrixXd inv = Rs.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(s, s));
    for (Eigen::Index c = 0; c < s; ++c) {
      const int j = active[static_cast<size_t>(c)];
      se(j, k) = std::sqrt(sigma2 * inv.row(c).squaredNorm());
      if (refit) (*refit)(j, k) = g[c];
    }
  }
  return se;
}

Eigen::VectorXd ResidualRms(const Eigen::Ref<const Eigen::MatrixXd>& R, int p, std::int64_t rows,
                            const Eigen::Ref<const Eigen::MatrixXd>& gamma) {
  assert(gamma.rows() == p && R.cols() == p + gamma.cols());
  Eigen::VectorXd rms(gamma.cols());
  for (Eigen::Index k = 0; k < gamma.cols(); ++k) {
    const Eigen::VectorXd r = R.leftCols(p) * gamma.col(k) - R.col(p + k);
    rms[k] = std::sqrt(r.squaredNorm() / static_cast<double>(std::max<std::int64_t>(rows, 1)));
  }
  return rms;
}

}  // namespace mfdc

namespace mfdc {

SparseQrSolution SolveSparseQrRankRevealing(const Eigen::SparseMatrix<double>& A,
                                            const Eigen::Ref<const Eigen::VectorXd>& b, double tolerance) {
  if (b.size() != A.rows()) throw InputError(fmt::format("least squares: {} right-hand side values for {} rows", b.size(), A.rows()));
  const auto n = static_cast<SuiteSparse_long>(A.cols());
  Cholmod chol;
  CholmodSparseView a(A);
  Eigen::VectorXd bb = b;
  cholmod_dense bd = CholmodDenseView(bb);
  cholmod_dense* C = nullptr;
  cholmod_sparse* R = nullptr;
  SuiteSparse_long* E = nullptr;
  const SuiteSparse_long rank = SuiteSparseQR<double>(SPQR_ORDERING_DEFAULT, tolerance < 0 ? SPQR_DEFAULT_TOL : tolerance,
                                                      n, &a.view, &bd, &C, &R, &E, &chol.cc);
  if (rank < 0 || R == nullptr || C == nullptr) {
    throw NumericalError(fmt::format("SuiteSparseQR failed (status {})", chol.cc.status));
  }
  SparseQrSolution out;
  out.rank = rank;
  auto column = [&](SuiteSparse_long k) { return E ? E[k] : k; };
  for (SuiteSparse_long k = rank; k < n; ++k) out.dead.push_back(column(k));
  // Back substitution on the live columns: R(0:r, 0:r) is upper triangular (SPQR's squeezed R).
  const auto* p = static_cast<const SuiteSparse_long*>(R->p);
  const auto* ri = static_cast<const SuiteSparse_long*>(R->i);
  const auto* rx = static_cast<const double*>(R->x);
  Eigen::VectorXd y = Eigen::Map<const Eigen::VectorXd>(static_cast<const double*>(C->x), rank);
  for (SuiteSparse_long k = rank - 1; k >= 0; --k) {
    double diagonal = 0;
    for (SuiteSparse_long q = p[k]; q < p[k + 1]; ++q)
      if (ri[q] == k) diagonal = rx[q];
    y[k] /= diagonal;
    for (SuiteSparse_long q = p[k]; q < p[k + 1]; ++q)
      if (ri[q] < k) y[ri[q]] -= rx[q] * y[k];
  }
  out.x = Eigen::VectorXd::Zero(A.cols());
  for (SuiteSparse_long k = 0; k < rank; ++k) out.x[column(k)] = y[k];
  cholmod_l_free_dense(&C, &chol.cc);
  cholmod_l_free_sparse(&R, &chol.cc);
  if (E) cholmod_l_free(static_cast<size_t>(n), sizeof(SuiteSparse_long), E, &chol.cc);
  return out;
}

}  // namespace mfdc
