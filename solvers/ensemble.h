#pragma once
// Ensembles around a sparse-regression optimizer (bagging and library-term dropout, in the spirit
// of ensemble SINDy): the regression Xdot = Theta Gamma (eq. 10) is solved on many resampled
// versions of the data, and each term's inclusion probability and coefficient spread are reported.
// The final model keeps the terms selected in at least a stated fraction of the replicates.
//
// Everything works on triangular factors, never on the m rows. The rows of [Theta | Y]
// (m x (p + n)) are cut into B contiguous row blocks, each reduced to its own factor R_b
// (StreamingQr). A bootstrap replicate draws B blocks with replacement; block b drawn c_b times
// contributes c_b R_b^T R_b to the Gram matrix, i.e. the replicate's factor is that of the stack
// [sqrt(c_1) R_1; ...; sqrt(c_B) R_B], so a replicate costs O(B (p + n)^3), whatever m is.
// Contiguous blocks (rather than single rows) keep the serial correlation of a sampled signal
// inside each resampled unit (a non-overlapping block bootstrap).
//
// Library-term dropout removes a random subset D of the p terms from a replicate. Least squares on
// the remaining columns S is exact on the factor: ||Theta_S g - y|| = ||R_S g - R_y||; the columns
// [R_S | R_Y] are re-triangularized to an ((|S| + n) x (|S| + n)) factor, so every optimizer sees a
// plain reduced problem with |S| terms.
//
// References (docs/methods.md [18, 19, 45]): bagging, Breiman 1996; ensemble SINDy with bagging
// and library dropout, Fasel, Kutz, Brunton and Brunton 2022; the block jackknife of the
// standard errors (JackknifeStandardErrors), Künsch 1989.
// Reference (keeping the terms selected in a stated fraction of the resamples): N. Meinshausen,
// P. Buhlmann, "Stability selection", J. R. Statist. Soc. B 72 (2010) 417-473.

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "solvers/least_squares.h"
#include "solvers/stlsq.h"
#include "core/termination.h"

namespace mfdc {

/// A sparse-regression optimizer on the factor R ((p + n) x (p + n), upper triangular) of
/// [Theta | Y] over `rows` rows: writes Gamma (p x n) and returns true, or returns false with a
/// message (e.g. a rank-deficient library). StlsqReduced and the Lasso variants fit this shape.
using ReducedOptimizer = std::function<bool(const Eigen::Ref<const Eigen::MatrixXd>& R, int p, Eigen::Index rows,
                                            Eigen::MatrixXd* gamma, std::string* message)>;

/// Algorithm 1 (StlsqReduced) with the given options as a ReducedOptimizer. Throws InputError at
/// once when the options are invalid.
ReducedOptimizer MakeStlsqOptimizer(const StlsqOptions& options);

/// How the final model's coefficients are computed from its kept support.
enum class EnsembleCoefficients {
  /// Least squares of each target on its kept terms over all the data (the full factor): the
  /// ensemble chooses the support, the full data estimate the coefficients. Default.
  kRefit,
  /// The median over the replicates in which the term was selected (the bagged estimate).
  kMedian,
};
template <>
struct EnumNames<EnsembleCoefficients> {
  static constexpr EnumName<EnsembleCoefficients> kTable[] = {{EnsembleCoefficients::kRefit, "refit"},
                                                              {EnsembleCoefficients::kMedian, "median"}};
};

struct EnsembleOptions {
  /// Number of replicates (ensemble-replicates). Default 100.
  int replicates = 100;
  /// Row blocks the data is cut into for bagging (ensemble-blocks); 0 or 1: no bagging, every
  /// replicate sees all rows (only dropout varies). Default 20. The caller cuts the rows with it
  /// (RowBlockFactors(cols, blocks, m) or MakeRowBlockFactors(A, blocks)); FitEnsemble bags, when
  /// blocks >= 2, over all the blocks it is given (drawing as many as there are).
  int blocks = 20;
  /// Probability that a term is left out of a replicate, independently per term
  /// (ensemble-dropout), in [0, 1). Default 0: no dropout.
  double dropout = 0;
  /// Alternatively, exactly this many terms, drawn uniformly without replacement, are left out of
  /// every replicate (ensemble-dropout-terms); must be < p. Default 0. Cannot be combined with
  /// dropout > 0.
  int dropout_terms = 0;
  /// The final model keeps, per target, the terms whose inclusion probability is >= this
  /// (ensemble-inclusion), in (0, 1]. Default 0.9.
  double inclusion_threshold = 0.9;
  /// The final coefficients (ensemble-coefficients). Default kRefit.
  EnsembleCoefficients coefficients = EnsembleCoefficients::kRefit;
  /// Fewer successful replicates than this fraction of `replicates` gives no model
  /// (ensemble-min-success), in (0, 1]. Default 0.5.
  double min_success_fraction = 0.5;
  /// Rank tolerance of the final refit's check (as StlsqOptions::rank_tolerance). Default 1e-10.
  double rank_tolerance = 1e-10;
  /// Seed of the replicates' random streams (ensemble-seed). Replicate r draws from a
  /// counter-based stream of (seed, r), so results do not depend on the thread count.
  std::uint64_t seed = 1;

  bool IsValid(std::string* error) const;
};

/// Triangular factors of the contiguous row blocks of a tall matrix A (m x cols), fed rows in data
/// order. Rows are assigned either to `blocks` blocks of about equal size given the total m (block
/// b holds rows [floor(b m / B), floor((b + 1) m / B))) or to blocks of a fixed number of rows (the
/// last one may be shorter).
class RowBlockFactors {
 public:
  /// `blocks` blocks (>= 1; capped at total_rows) over exactly `total_rows` rows.
  RowBlockFactors(int cols, int blocks, std::int64_t total_rows);
  /// Blocks of `block_rows` rows (>= 1) each, as many as the rows need.
  static RowBlockFactors WithBlockRows(int cols, std::int64_t block_rows);

  /// Folds the next rows (in data order) into their blocks; a block of rows may span blocks.
  /// Throws InputError when more rows arrive than the total given at construction.
  void AddRows(const Eigen::Ref<const Eigen::MatrixXd>& rows);

  int cols() const { return cols_; }
  /// Rows added so far.
  std::int64_t rows() const { return rows_; }
  /// Blocks holding at least one row.
  int blocks() const;
  /// Factor of block b (0 <= b < blocks()), in data order.
  const StreamingQr& block(int b) const { return factors_[static_cast<size_t>(b)]; }
  /// The factor of all rows: the merge of every block (R^T R = A^T A).
  StreamingQr Full() const;

 private:
  RowBlockFactors(int cols, std::int64_t block_rows, int blocks, std::int64_t total_rows);
  friend RowBlockFactors MakeRowBlockFactors(const Eigen::Ref<const Eigen::MatrixXd>& A, int blocks);
  int cols_ = 0;
  std::int64_t total_rows_ = -1;   // -1: fixed block size
  std::int64_t block_rows_ = 0;    // fixed block size, or 0
  int planned_blocks_ = 0;         // equal-size mode
  std::int64_t rows_ = 0;
  std::vector<StreamingQr> factors_;
  std::int64_t BlockEnd(std::size_t b) const;  // one past the last row of block b
};

/// RowBlockFactors of A (m x cols) with `blocks` blocks (max(blocks, 1)), each block reduced in
/// parallel (core/parallel_for.h).
RowBlockFactors MakeRowBlockFactors(const Eigen::Ref<const Eigen::MatrixXd>& A, int blocks);

/// The factors of all rows but those of block b, for each of the factors of contiguous row blocks
/// `blocks` of [Theta | Y] (by prefix and suffix merges, 3B merges): what JackknifeStandardErrors
/// fits on, computed once for any number of supports.
std::vector<StreamingQr> LeaveOneOutFactors(const std::vector<StreamingQr>& blocks);

/// Block-jackknife standard errors of a least-squares fit, each target k on the terms where
/// support(:, k) is non-zero (all ones: the whole library; a model's Gamma: its refit), from
/// `without_each` = LeaveOneOutFactors of B row blocks ((p + n) columns each): with g_(b) the fit
/// without block b,
///   se_jk = sqrt((B - 1) / B sum_b (g_(b) - mean_b g_(b))^2),  per coefficient (p x n; zero off
/// the support). Unlike the nominal errors (LeastSquaresStandardErrors), these hold for residuals
/// correlated within a block, as those of a smoothed, differentiated log are over the filter's
/// window: on a paper oscillator at noise std 0.05 they are five to six times the nominal ones, and
/// match the actual error. Empty when there are fewer than 3 blocks, p > kMaxJackknifeTerms, a
/// fit without a block is singular (a block held all of a term's excitation), or support is not
/// p x n.
inline constexpr int kMaxJackknifeTerms = 300;
Eigen::MatrixXd JackknifeStandardErrors(const std::vector<StreamingQr>& without_each, int p,
                                        const Eigen::Ref<const Eigen::MatrixXd>& support);

/// One replicate of the ensemble.
struct EnsembleReplicate {
  bool fitted = false;            // the optimizer returned a model
  std::string message;            // the optimizer's message when !fitted
  Eigen::Index rows = 0;          // rows of the resampled data (a block drawn twice counts twice)
  std::vector<int> block_counts;  // times each block was drawn (empty without bagging)
  std::vector<bool> offered;      // p: term in this replicate's library (not dropped)
  Eigen::MatrixXd gamma;          // p x n, zero for dropped terms (empty when !fitted)
};

struct EnsembleSummary {
  enum class Status {
    kFitted,              // final model from the kept support
    kTooFewReplicates,    // fewer successful replicates than min_success_fraction asks; no model
    kRefitRankDeficient,  // the kept support is rank deficient on the full data; no model
  };
  Status status = Status::kFitted;
  std::string message;
  Termination termination() const { return status == Status::kFitted ? Termination::kSuccess : Termination::kFailure; }
  bool ok() const { return termination() != Termination::kFailure; }
  int replicates_ok = 0;
  int replicates_failed = 0;  // the optimizer returned false (e.g. rank deficient on the resample)
  std::string first_failure;  // message of the lowest-numbered failed replicate
  /// p: successful replicates in which each term was offered (not dropped).
  Eigen::VectorXi offered;
  /// p x n: among the successful replicates offering term j, the fraction selecting it for target
  /// k (gamma(j, k) != 0); 0 when never offered.
  Eigen::MatrixXd inclusion_probability;
  /// p x n: mean, sample standard deviation and median of gamma(j, k) over the successful
  /// replicates that selected it (0 when selected fewer than once, the std fewer than twice): the
  /// spread of the estimate given selection.
  Eigen::MatrixXd coefficient_mean, coefficient_std, coefficient_median;
  /// p x n: the final model (also written to FitEnsemble's gamma).
  Eigen::MatrixXd gamma;
  /// n: the final model's residual on all the data, sqrt(||Theta g_k - y_k||^2 / m).
  Eigen::VectorXd residual_rms;
  std::vector<EnsembleReplicate> replicates;
};

/// Runs options.replicates replicates of `optimizer` on resampled factors of `factors` (bagging
/// over its blocks when options.blocks >= 2, dropout as options say), in parallel and
/// deterministically for a given seed, with p library terms (factors.cols() = p + n). Writes the
/// final Gamma (p x n) and returns true on kFitted; returns false with gamma untouched otherwise.
/// Throws InputError on invalid options or shapes, and rethrows what the optimizer throws.
bool FitEnsemble(const EnsembleOptions& options, const RowBlockFactors& factors, int p,
                 const ReducedOptimizer& optimizer, Eigen::MatrixXd* gamma, EnsembleSummary* summary);

}  // namespace mfdc
