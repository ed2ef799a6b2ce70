#pragma once
// Sequentially thresholded least squares, Algorithm 1 of the paper: solve Xdot = Theta Gamma
// (eq. 10) by least squares, zero every coefficient below the threshold, refit each state's
// equation on its remaining terms, and repeat until the active sets stop changing.
// Reference (docs/methods.md [1, 7]): Brunton, Proctor and Kutz 2016, SINDy by sequentially
// thresholded least squares; Zhang and Schaeffer 2019, its convergence.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "core/termination.h"

namespace mfdc {

/// How each least-squares fit of Algorithm 1 is solved. All give the same model on the same data.
enum class LeastSquaresBackend {
  /// Reduce [Theta | Xdot] once to its triangular factor (StreamingQr), then every refit is a
  /// tiny problem on that factor; exact, O(p^2) memory, the fast path.
  kReduced,
  /// Eigen's column-pivoted Householder QR on the full dense Theta for every refit.
  kDense,
  /// SuiteSparseQR on the full sparse Theta for every refit.
  kSparseQr,
};

template <>
struct EnumNames<LeastSquaresBackend> {
  static constexpr EnumName<LeastSquaresBackend> kTable[] = {{LeastSquaresBackend::kReduced, "reduced"},
                                                             {LeastSquaresBackend::kDense, "dense"},
                                                             {LeastSquaresBackend::kSparseQr, "spqr"}};
};

struct StlsqOptions {
  /// lambda of Algorithm 1: coefficients with |gamma| < threshold are set to zero. Default 0.05,
  /// below the smallest coefficient of the paper's oscillators (0.1) and far above the noise-free
  /// estimation error.
  double threshold = 0.05;
  /// Threshold |gamma_j| * rms(theta_j) / rms(xdot) instead of |gamma_j|, so the knob does not
  /// depend on the units of the columns. Default false (the paper thresholds raw coefficients).
  bool normalize_columns = false;
  /// >= 2: choose the threshold from the data, per target, instead of using `threshold`:
  /// Algorithm 1 at `threshold_path` thresholds spaced geometrically from the smallest to just
  /// above the largest |gamma_j| of the least-squares fit (scaled as normalize_columns says), and
  /// the sparsest model whose residual ResidualAccepted accepts is kept (ties: the smaller
  /// residual). 0: the fixed `threshold`. Default 0 (the paper's Algorithm 1).
  int threshold_path = 0;
  /// The residual rule (ResidualAccepted): a model of target k is accepted when its residual rms
  /// is at most (1 + residual_tolerance) rms_full_k + residual_floor rms(y_k), rms_full_k being the
  /// residual of the least-squares fit on the whole library. Defaults 0.1 and 1e-3.
  double residual_tolerance = 0.1;
  double residual_floor = 1e-3;
  /// With threshold_path: every model on the path gets back, refitted, the terms its threshold
  /// dropped that the whole library's least-squares fit holds significant: |g_j| above this many
  /// of its standard errors (StlsqReduced's full_standard_errors, block-jackknife ones in the
  /// pipeline), and
  /// carrying more than residual_floor of the target (|g_j| rms(theta_j) > residual_floor rms(y)).
  /// The residual rule alone drops a small true term once the derivative is noisy (a damping of
  /// 0.1 beside a frequency of 2, at noise std 0.05): its residual moves less than the tolerance, yet
  /// it stands 5 or more standard errors out of the full fit, where spurious terms mostly stay
  /// below 2.
  /// 0: off. Default 0 (Identify's pipeline under the command line: kSignificantT, 5).
  /// Only StlsqReduced takes the standard errors; the dense and sparse Stlsq ignore it.
  double keep_significant_t = 0;
  /// Maximum number of threshold-and-refit sweeps (the paper uses 10).
  int max_sweeps = 10;
  /// Ridge weight r of every fit: minimize ||Theta g - y||^2 + r ||g||^2. Default 0.
  double ridge = 0;
  /// Singular values of the column-normalized library below rank_tolerance * the largest count
  /// as zero: the library is then reported rank deficient. Default 1e-10.
  double rank_tolerance = 1e-10;
  LeastSquaresBackend backend = LeastSquaresBackend::kReduced;

  bool IsValid(std::string* error) const;
};

struct StlsqSummary {
  enum class Status {
    kConverged,     // active sets stable
    kMaxSweeps,     // still changing after max_sweeps (the model is the last refit)
    kRankDeficient, // the library's columns are dependent on this data; no model
  };
  Status status = Status::kConverged;
  std::string message;
  Termination termination() const;
  bool ok() const { return termination() != Termination::kFailure; }
  int sweeps = 0;
  int rank = 0;
  double condition_number = 0;       // of the column-normalized library
  std::vector<int> dependent_terms;  // kRankDeficient: the columns involved
  Eigen::VectorXd residual_rms;      // per target, sqrt(||Theta g - y||^2 / m)
  /// Per target: the residual rms of the least-squares fit on the whole library (what any sparse
  /// model is measured against) and the rms of the target y_k itself.
  Eigen::VectorXd full_residual_rms, target_rms;
  /// Per target, the threshold used: `threshold`, or the one chosen on the path.
  Eigen::VectorXd threshold;
  int path_length = 0;  // thresholds tried per target (threshold_path); 0 with a fixed threshold
  Eigen::Index rows = 0;
};
template <>
struct EnumNames<StlsqSummary::Status> {
  static constexpr EnumName<StlsqSummary::Status> kTable[] = {{StlsqSummary::Status::kConverged, "converged"},
                                                              {StlsqSummary::Status::kMaxSweeps, "max-sweeps"},
                                                              {StlsqSummary::Status::kRankDeficient, "rank-deficient"}};
};
inline Termination StlsqSummary::termination() const {
  return status == Status::kConverged ? Termination::kSuccess : status == Status::kMaxSweeps ? Termination::kNoConvergence : Termination::kFailure;
}

/// The residual rule of the threshold path: whether a sparse model of a target, residual rms
/// `rms`, explains the data about as well as the whole library's least-squares fit (`full_rms`):
/// rms <= (1 + residual_tolerance) full_rms + residual_floor target_rms. The tolerance is the
/// knee of the Pareto front of residual against terms (Brunton, Proctor & Kutz 2016, PNAS 113,
/// 3932): dropping a spurious term moves along its flat part, dropping a true term climbs off it;
/// the floor stops rounding-level residuals of clean data from counting as structure. A model the
/// rule rejects is missing a term (IdentifyWarnings says so for a fixed threshold).
bool ResidualAccepted(const StlsqOptions& options, double rms, double full_rms, double target_rms);

/// Algorithm 1 on the triangular factor R ((p + n) x (p + n), upper) of [Theta | Y], Theta m x p,
/// Y m x n (from StreamingQr over m rows). Writes Gamma (p x n). Returns false (status
/// kRankDeficient, Gamma untouched) when Theta's columns are dependent. `names` are the p term
/// names used in messages (optional). `full_standard_errors` (p x n) are the whole library fit's
/// (JackknifeStandardErrors), for keep_significant_t; empty: no term is kept for its significance.
bool StlsqReduced(const StlsqOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& R, int p,
                  Eigen::Index rows, Eigen::MatrixXd* gamma, StlsqSummary* summary,
                  const std::vector<std::string>& names = {},
                  const Eigen::MatrixXd& full_standard_errors = Eigen::MatrixXd());

/// Algorithm 1 on a dense Theta (m x p) and Y (m x n), every fit by Eigen QR on the full columns
/// (backend kDense), or by reduction to R first (backend kReduced).
bool Stlsq(const StlsqOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& theta,
           const Eigen::Ref<const Eigen::MatrixXd>& Y, Eigen::MatrixXd* gamma, StlsqSummary* summary,
           const std::vector<std::string>& names = {});

/// Algorithm 1 on a sparse Theta (m x p), every fit by SuiteSparseQR (backend kSparseQr).
bool Stlsq(const StlsqOptions& options, const Eigen::SparseMatrix<double>& theta,
           const Eigen::Ref<const Eigen::MatrixXd>& Y, Eigen::MatrixXd* gamma, StlsqSummary* summary,
           const std::vector<std::string>& names = {});

}  // namespace mfdc
