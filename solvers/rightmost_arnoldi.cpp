#include "solvers/rightmost_arnoldi.h"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "core/counter_random.h"
#include "core/error.h"
#include "core/parallel_for.h"

extern "C" {
void dtrsen_(const char* job, const char* compq, const int* select, const int* n, double* t, const int* ldt, double* q,
             const int* ldq, double* wr, double* wi, int* m, double* s, double* sep, double* work, const int* lwork, int* iwork,
             const int* liwork, int* info, std::size_t job_len, std::size_t compq_len);
}

namespace mfdc {

bool RightmostArnoldiOptions::IsValid(std::string* error) const {
  if (krylov_dimension < 2) {
    return Refuse(error, fmt::format("RightmostArnoldiOptions::krylov_dimension = {}: expected at least 2", krylov_dimension));
  }
  if (max_restarts < 1) {
    return Refuse(error, fmt::format("RightmostArnoldiOptions::max_restarts = {}: expected at least 1", max_restarts));
  }
  if (!(tolerance > 0 && tolerance < 1)) {
    return Refuse(error, fmt::format("RightmostArnoldiOptions::tolerance = {}: expected a number in (0, 1)", tolerance));
  }
  if (pairs < 1) return Refuse(error, fmt::format("RightmostArnoldiOptions::pairs = {}: expected at least 1", pairs));
  return true;
}

namespace {

// Rows per block of the Gram-Schmidt passes: each block's share of V^T w is summed in block order,
// so that the result does not depend on the number of threads.
constexpr Eigen::Index kRowBlock = 1 << 15;

// h = V^T w, over row blocks (V: dim x k).
Eigen::VectorXd Projections(const Eigen::Ref<const Eigen::MatrixXd>& V, const Eigen::VectorXd& w) {
  Eigen::MatrixXd partial(V.cols(), (V.rows() + kRowBlock - 1) / kRowBlock);
  parallel_for_blocks(V.rows(), kRowBlock, [&](Eigen::Index start, Eigen::Index rows) {
    partial.col(start / kRowBlock).noalias() = V.middleRows(start, rows).transpose() * w.segment(start, rows);
  });
  return partial.rowwise().sum();
}

// w -= V h, over row blocks.
void SubtractCombination(const Eigen::Ref<const Eigen::MatrixXd>& V, const Eigen::VectorXd& h, Eigen::VectorXd* w) {
  parallel_for_blocks(V.rows(), kRowBlock, [&](Eigen::Index start, Eigen::Index rows) {
    w->segment(start, rows).noalias() -= V.middleRows(start, rows) * h;
  });
}

// V y, over row blocks: a Ritz vector's real or imaginary part.
Eigen::VectorXd Combination(const Eigen::Ref<const Eigen::MatrixXd>& V, const Eigen::VectorXd& y) {
  Eigen::VectorXd x(V.rows());
  parallel_for_blocks(V.rows(), kRowBlock, [&](Eigen::Index start, Eigen::Index rows) {
    x.segment(start, rows).noalias() = V.middleRows(start, rows) * y;
  });
  return x;
}

// ||A x - theta x|| / ||x|| for the Ritz vector x = V y = xr + i xi.
double Residual(const std::function<void(const double*, double*)>& apply, std::complex<double> theta,
                const Eigen::Ref<const Eigen::MatrixXd>& V, const Eigen::VectorXcd& y, Eigen::Index* products) {
  const Eigen::VectorXd xr = Combination(V, y.real()), xi = Combination(V, y.imag());
  Eigen::VectorXd a(xr.size());
  apply(xr.data(), a.data());
  ++*products;
  const double lr = theta.real(), li = theta.imag();
  double r2 = (a - lr * xr + li * xi).squaredNorm();
  if (li != 0) {
    apply(xi.data(), a.data());
    ++*products;
    r2 += (a - lr * xi - li * xr).squaredNorm();
  }
  return std::sqrt(r2 / (xr.squaredNorm() + xi.squaredNorm()));
}

// The Krylov-Schur restart (Stewart, "A Krylov-Schur algorithm for large eigenproblems", SIAM J.
// Matrix Anal. Appl. 23, 2001): with the real Schur form H_m = U T U^T reordered so that the
// `keep` rightmost Ritz values lead (LAPACK dtrsen), the factorization
//   A V_m U_k = V_m U_k T_k + v_{m+1} (beta e_m^T U_k)
// keeps the k Schur vectors of the wanted Ritz values; Arnoldi continues from v_{m+1}. Returns k
// (keep, or one more to keep a conjugate pair whole).
Eigen::Index KrylovSchurRestart(Eigen::Index keep, Eigen::MatrixXd* V, Eigen::MatrixXd* H) {
  const Eigen::Index m = H->cols();
  const Eigen::RealSchur<Eigen::MatrixXd> schur(H->topLeftCorner(m, m));
  Eigen::MatrixXd T = schur.matrixT(), U = schur.matrixU();
  // Each diagonal position's eigenvalue real part (a 2 x 2 block's two positions share theirs).
  Eigen::VectorXd real(m);
  for (Eigen::Index i = 0; i < m; ++i) {
    if (i + 1 < m && T(i + 1, i) != 0) {
      real[i] = real[i + 1] = 0.5 * (T(i, i) + T(i + 1, i + 1));
      ++i;
    } else {
      real[i] = T(i, i);
    }
  }
  std::vector<Eigen::Index> order(static_cast<size_t>(m));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) { return real[a] > real[b]; });
  std::vector<int> select(static_cast<size_t>(m), 0);
  for (Eigen::Index k = 0; k < keep; ++k) select[static_cast<size_t>(order[static_cast<size_t>(k)])] = 1;
  const int n = static_cast<int>(m), liwork = 1;
  int kept = 0, info = 0, iwork = 0;
  double s = 0, sep = 0;
  std::vector<double> wr(static_cast<size_t>(m)), wi(static_cast<size_t>(m)), work(static_cast<size_t>(m));
  dtrsen_("N", "V", select.data(), &n, T.data(), &n, U.data(), &n, wr.data(), wi.data(), &kept, &s, &sep, work.data(), &n,
          &iwork, &liwork, &info, 1, 1);
  if (info != 0) kept = 0;  // the reordering failed (blocks too close to swap): a plain restart
  if (kept >= m) kept = static_cast<int>(m) - 1;
  const double beta = (*H)(m, m - 1);
  // V_k = V_m U_k by blocks of rows, in place.
  parallel_for_blocks(V->rows(), kRowBlock, [&](Eigen::Index start, Eigen::Index rows) {
    const Eigen::MatrixXd rotated = V->block(start, 0, rows, m) * U.leftCols(std::max(kept, 1));
    V->block(start, 0, rows, rotated.cols()) = rotated;
  });
  if (kept == 0) {  // restart from the rightmost Schur vector alone, as a fresh Arnoldi run
    H->setZero();
    V->col(0).normalize();
    return 0;
  }
  V->col(kept) = V->col(m);
  H->setZero();
  H->topLeftCorner(kept, kept) = T.topLeftCorner(kept, kept);
  H->row(kept).head(kept) = beta * U.row(m - 1).head(kept);
  return kept;
}

}  // namespace

void ComputeRightmostEigenvalues(const RightmostArnoldiOptions& options, Eigen::Index dim,
                                 const std::function<void(const double*, double*)>& apply, RightmostArnoldiSummary* s) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  if (dim < 3) throw InputError(fmt::format("ComputeRightmostEigenvalues: dim = {}: expected at least 3", dim));
  *s = RightmostArnoldiSummary{};
  const Eigen::Index m = std::max<Eigen::Index>(2, std::min(options.krylov_dimension, dim - 1));
  // Schur vectors kept at a restart: half the basis, at least those reported.
  const Eigen::Index keep = std::min(m - 1, std::max(m / 2, options.pairs));
  Eigen::MatrixXd V(dim, m + 1), H = Eigen::MatrixXd::Zero(m + 1, m);
  Eigen::VectorXd w(dim);
  for (Eigen::Index i = 0; i < dim; ++i) {
    V(i, 0) = static_cast<double>(SplitMix64(SplitMix64(0x5eed) ^ static_cast<std::uint64_t>(i)) >> 11) * 0x1.0p-53 - 0.5;
  }
  V.col(0).normalize();
  Eigen::Index kept = 0;  // columns of V (and of H) carried over from the last round
  for (s->restarts = 0; s->restarts < options.max_restarts; ++s->restarts) {
    Eigen::Index steps = m;  // fewer when the Krylov space is invariant
    for (Eigen::Index j = kept; j < m; ++j) {
      apply(V.col(j).data(), w.data());
      ++s->operator_products;
      const double before = w.norm();
      for (int pass = 0; pass < 2; ++pass) {
        const Eigen::VectorXd h = Projections(V.leftCols(j + 1), w);
        SubtractCombination(V.leftCols(j + 1), h, &w);
        H.col(j).head(j + 1) += h;
        if (w.norm() > 0.717 * before) break;  // no second pass needed (DGKS)
      }
      H(j + 1, j) = w.norm();
      if (H(j + 1, j) <= 1e-13 * H.topLeftCorner(j + 2, j + 1).norm()) {
        steps = j + 1;
        H(j + 1, j) = 0;
        break;
      }
      V.col(j + 1) = w / H(j + 1, j);
    }
    const Eigen::EigenSolver<Eigen::MatrixXd> ritz(H.topLeftCorner(steps, steps));
    if (ritz.info() != Eigen::Success) {
      s->status = RightmostArnoldiSummary::Status::kEigensolverFailed;
      s->message = "the Ritz values of the Arnoldi matrix could not be computed";
      return;
    }
    std::vector<Eigen::Index> order(static_cast<size_t>(steps));
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) {
      return ritz.eigenvalues()[a].real() > ritz.eigenvalues()[b].real();
    });
    const std::complex<double> theta = ritz.eigenvalues()[order[0]];
    const Eigen::VectorXcd y = ritz.eigenvectors().col(order[0]);
    const double estimate = H(steps, steps - 1) * std::abs(y[steps - 1]) / y.norm();
    const double wanted = options.tolerance * std::max(1.0, std::abs(theta));
    const bool last = s->restarts + 1 == options.max_restarts || steps < m;
    if (estimate <= wanted || last) {
      // The Arnoldi relation says converged (or this is the last round): the residual on the
      // operator decides, since rounding can make the relation's estimate optimistic.
      const double residual = Residual(apply, theta, V.leftCols(steps), y, &s->operator_products);
      if (residual <= wanted || last) {
        s->status = residual <= wanted ? RightmostArnoldiSummary::Status::kConverged : RightmostArnoldiSummary::Status::kMaxRestarts;
        const Eigen::Index count = std::min<Eigen::Index>(options.pairs, steps);
        s->ritz_values.resize(count);
        s->residuals.resize(count);
        s->ritz_values[0] = theta;
        s->residuals[0] = residual;
        for (Eigen::Index k = 1; k < count; ++k) {
          const Eigen::VectorXcd yk = ritz.eigenvectors().col(order[static_cast<size_t>(k)]);
          s->ritz_values[k] = ritz.eigenvalues()[order[static_cast<size_t>(k)]];
          s->residuals[k] = Residual(apply, s->ritz_values[k], V.leftCols(steps), yk, &s->operator_products);
        }
        ++s->restarts;
        s->message = fmt::format("rightmost Ritz value {:.6g}{:+.6g}i, relative residual {:.3g}, {} after {} rounds of {} "
                                 "({} operator products)",
                                 theta.real(), theta.imag(), residual, s->converged() ? "converged" : "not converged",
                                 s->restarts, m, s->operator_products);
        return;
      }
    }
    kept = KrylovSchurRestart(keep, &V, &H);
  }
}

}  // namespace mfdc
