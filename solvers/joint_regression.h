#pragma once
// Sequentially thresholded least squares (Algorithm 1 of the paper) on one large problem made of
// many small dense blocks that share unknowns: the joint identification of coupled agents
// (graphs/network_identification.h), where block b is agent b's equations and the unknowns are
// every agent's own coefficients, the graph's weights and coefficients tied across agents.
//
//   minimize  sum_b || L_b x[c_b] - y_b ||^2      over x (q unknowns),
//
// with L_b (m_b x |c_b|) dense and c_b the block's global unknowns. Each block enters compressed:
// the triangular factor R_b of [L_b | y_b] (StreamingQr), since
//   || L_b x[c_b] - y_b ||^2 = || R_b(1:c, 1:c) x[c_b] - R_b(1:c, c+1) ||^2 + R_b(c+1, c+1)^2
// holds for every x and, dropping columns, for every subset of them. The stacked compressed system
// (sum_b |c_b| rows, q columns) is therefore exact, and each thresholding sweep solves it on the
// active columns by SuiteSparseQR (Davis 2011, docs/methods.md [9]; or, for comparison, a dense QR
// of the same matrix).

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "core/termination.h"

namespace mfdc {

/// One block of the joint problem, compressed.
struct JointBlock {
  /// Global unknown of each local column (size c, distinct, each < the problem's unknowns).
  std::vector<Eigen::Index> columns;
  /// (c + 1) x (c + 1) upper triangular factor of [L_b | y_b] (rows beyond the block's rows zero).
  Eigen::MatrixXd R;
  std::int64_t rows = 0;  // m_b
};

enum class JointSolver {
  kSparseQr,  // SuiteSparseQR on the stacked sparse system (the default)
  kDenseQr,   // Eigen's Householder QR of the same system stored dense (small problems only)
};
template <>
struct EnumNames<JointSolver> {
  static constexpr EnumName<JointSolver> kTable[] = {{JointSolver::kSparseQr, "spqr"}, {JointSolver::kDenseQr, "dense"}};
};

/// The stacked compressed system restricted to `active` unknowns (all when empty): rows in block
/// order (block b's |c_b| rows), columns in the order of `active`; b the matching right-hand side.
/// Built column by column straight into compressed sparse column form. `unknowns` is q.
void AssembleJointSystem(const std::vector<JointBlock>& blocks, Eigen::Index unknowns,
                         const std::vector<Eigen::Index>& active, Eigen::SparseMatrix<double>* A,
                         Eigen::VectorXd* b);

/// Least squares on the stacked system over the columns `active`: returns x on those columns.
/// kSparseQr is rank revealing (SolveSparseQrRankRevealing) after scaling each column to unit
/// norm, so the rank does not depend on units; *rank and *dead (indices into `active`) report it.
/// kDenseQr uses a column-pivoted Householder QR with the same relative tolerance.
Eigen::VectorXd SolveJointLeastSquares(JointSolver solver, const Eigen::SparseMatrix<double>& A,
                                       const Eigen::Ref<const Eigen::VectorXd>& b, Eigen::Index* rank = nullptr,
                                       std::vector<Eigen::Index>* dead = nullptr);

struct JointStlsqOptions {
  /// Per unknown threshold: |x_j| < threshold[j] is set to zero after each sweep (Algorithm 1,
  /// line 4). Size q; a value of 0 keeps the unknown always.
  std::vector<double> threshold;
  int max_sweeps = 10;  // threshold-and-refit sweeps, as in solvers/stlsq.h
  JointSolver solver = JointSolver::kSparseQr;
  bool IsValid(Eigen::Index unknowns, std::string* error) const;
};

struct JointStlsqSummary {
  enum class Status {
    kConverged,      // active set stable
    kMaxSweeps,      // still changing after max_sweeps (x is the last refit)
    kRankDeficient,  // the unknowns are not determined by the data; no solution
  };
  Status status = Status::kConverged;
  std::string message;
  Termination termination() const {
    return status == Status::kConverged ? Termination::kSuccess : status == Status::kMaxSweeps ? Termination::kNoConvergence : Termination::kFailure;
  }
  bool ok() const { return termination() != Termination::kFailure; }
  int sweeps = 0;
  Eigen::Index unknowns = 0, active = 0;  // q, and the non-zeros of the result
  Eigen::Index rows = 0;                  // rows of the compressed system
  Eigen::Index nonzeros = 0;              // of the compressed system on all unknowns
  std::int64_t data_rows = 0;             // sum of the blocks' rows (the uncompressed system)
  Eigen::Index rank = 0;                  // of the first (full) sweep
  std::vector<Eigen::Index> dependent;    // kRankDeficient: unknowns declared dependent
  double residual_sum_of_squares = 0;     // sum_b ||L_b x - y_b||^2 at the result
  double seconds_first_sweep = 0, seconds = 0;
};

/// Algorithm 1 on the joint problem: solve on every unknown, zero those below their threshold,
/// refit on the rest, until the active set stops changing. Writes x (q) and returns true; returns
/// false (status kRankDeficient, x untouched) when the first, full system is rank deficient, with
/// the dependent unknowns named by `name` (optional) in the message. Throws InputError when a
/// block is malformed.
bool JointStlsq(const JointStlsqOptions& options, const std::vector<JointBlock>& blocks, Eigen::Index unknowns,
                Eigen::VectorXd* x, JointStlsqSummary* summary,
                const std::function<std::string(Eigen::Index)>& name = {});

}  // namespace mfdc
