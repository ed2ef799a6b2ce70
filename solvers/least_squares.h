#pragma once
// Least-squares building blocks shared by the sparse-regression solvers: a streaming QR that
// reduces a tall matrix to its triangular factor one block of rows at a time, dense and
// SuiteSparseQR solves, and the rank check that refuses a library whose columns are dependent.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <cstdint>
#include <string>
#include <vector>

namespace mfdc {

/// Upper-triangular factor R (c x c) of a tall matrix A (m x c, m >= c) fed a block of rows at a
/// time: A = Q R with R^T R = A^T A. Each block is folded in by Householder reflections of
/// [R; block] that exploit R's triangle (the structured update of tiled/communication-avoiding QR),
/// so accuracy is that of Householder QR on A, not of the normal equations, and memory is O(c^2)
/// whatever m is. Least squares on any subset S of A's columns against any column y of A is then
/// exact on the small R: ||A_S g - y|| = ||R_S g - R_y||.
class StreamingQr {
 public:
  explicit StreamingQr(int cols);
  /// Folds rows (block.rows() x cols) into R.
  void AddRows(const Eigen::Ref<const Eigen::MatrixXd>& block);
  /// The same without a copy; the block is overwritten.
  void AddRowsInPlace(Eigen::Ref<Eigen::MatrixXd> block);
  /// Folds another factor (of other rows of the same columns) into this one.
  void Merge(const StreamingQr& other);
  /// c x c upper-triangular factor (rows beyond the number of rows seen are zero).
  const Eigen::MatrixXd& R() const { return r_; }
  std::int64_t rows() const { return rows_; }
  int cols() const { return static_cast<int>(r_.cols()); }

 private:
  Eigen::MatrixXd r_;
  Eigen::MatrixXd work_;
  std::int64_t rows_ = 0;
};

/// Result of checking a library for linearly dependent columns.
struct RankCheck {
  bool full_rank = true;
  int rank = 0;
  double condition_number = 0;  // of the column-normalized matrix (2-norm)
  std::vector<int> dependent;   // columns with a large share in the most nearly dependent combination
  std::string message;          // empty when full rank; names the columns otherwise
};

/// Rank of the columns of A from its triangular factor R (p x p): columns are scaled to unit norm
/// (so units do not matter), then singular values below tolerance * the largest count as zero.
/// `names` (optional, size p) are used in the message.
RankCheck CheckRank(const Eigen::Ref<const Eigen::MatrixXd>& R, double tolerance,
                    const std::vector<std::string>& names = {});

/// Minimizes ||A x - b||^2 + ridge ||x||^2 with a column-pivoted Householder QR (A dense, m x p).
Eigen::VectorXd SolveLeastSquaresDense(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                       const Eigen::Ref<const Eigen::VectorXd>& b, double ridge = 0);

/// The same with SuiteSparseQR on a sparse A (ridge rows appended as a sparse diagonal).
Eigen::VectorXd SolveLeastSquaresSparse(const Eigen::SparseMatrix<double>& A,
                                        const Eigen::Ref<const Eigen::VectorXd>& b, double ridge = 0);

/// Triangular factor (p x p, columns in A's order) of a sparse A by SuiteSparseQR.
Eigen::MatrixXd SparseQrFactorR(const Eigen::SparseMatrix<double>& A);

}  // namespace mfdc

namespace mfdc {

/// Nominal standard errors of a least-squares refit on a fixed support, from the triangular factor
/// R ((p + n) x (p + n)) of [Theta | Y] over `rows` rows (StreamingQr): for target k with active
/// terms S (the non-zeros of gamma.col(k)), the ordinary least-squares fit g_S of y_k on Theta_S has
///   Cov(g_S) = sigma_k^2 (Theta_S^T Theta_S)^-1,  sigma_k^2 = ||Theta_S g_S - y_k||^2 / (rows - |S|),
/// both computed on R exactly. Returns p x n (zero for inactive terms). "Nominal": it assumes
/// independent residuals of equal variance; residuals of a smoothed, differentiated log are
/// correlated over the filter's window, so these understate the spread (a block bootstrap does
/// not). The refit's coefficients are written to *refit when given (p x n). Targets with
/// rows <= |S| or a singular Theta_S get infinite errors.
Eigen::MatrixXd LeastSquaresStandardErrors(const Eigen::Ref<const Eigen::MatrixXd>& R, int p, std::int64_t rows,
                                           const Eigen::Ref<const Eigen::MatrixXd>& gamma,
                                           Eigen::MatrixXd* refit = nullptr);

/// Per target k, sqrt(||Theta g_k - y_k||^2 / rows) computed on the factor R ((p + n) square) of
/// [Theta | Y]: ||R.leftCols(p) g_k - R.col(p + k)||.
Eigen::VectorXd ResidualRms(const Eigen::Ref<const Eigen::MatrixXd>& R, int p, std::int64_t rows,
                            const Eigen::Ref<const Eigen::MatrixXd>& gamma);

}  // namespace mfdc

namespace mfdc {

/// Rank-revealing least squares by SuiteSparseQR: A E = Q R with SPQR's fill-reducing and
/// rank-revealing column order E, columns whose remaining norm falls below `tolerance` declared
/// dead (moved to the end of E; SPQR's default tolerance 20 (m + n) eps max_j ||A_j|| when
/// tolerance < 0). x is the basic solution: R(1:r, 1:r) \ (Q^T b)(1:r) on the r live columns,
/// zero on the dead ones.
struct SparseQrSolution {
  Eigen::VectorXd x;                 // A.cols()
  Eigen::Index rank = 0;             // SPQR's estimate
  std::vector<Eigen::Index> dead;    // columns of A declared dependent (empty at full rank)
};
SparseQrSolution SolveSparseQrRankRevealing(const Eigen::SparseMatrix<double>& A,
                                            const Eigen::Ref<const Eigen::VectorXd>& b, double tolerance = -1);

}  // namespace mfdc
