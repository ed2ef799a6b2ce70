#pragma once
// The product y = M x with M = L + diag(a_0), the Laplacian of a graph plus an optional leader
// pinning (paper eqs. (14), (19)), as the operator that iterative eigensolvers apply. It is either
// matrix-free (from the graph's adjacency: y_i = (d_i + a_0i) x_i - sum_j a_ij x_j, L is never
// formed) or a stored sparse matrix; both run the same compressed-row loop, so the eigensolver
// code path does not depend on which one it is given. The interface (Scalar, rows(), cols(),
// perform_op) is the one Spectra's solvers take.

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "graphs/graph.h"

namespace mfdc {

class LaplacianOperator {
 public:
  using Scalar = double;

  /// Matrix-free M = D - A + diag(pinning) of `graph`, which must outlive the operator.
  /// `pinning` is empty (no leader) or has graph.num_nodes() entries (asserted).
  explicit LaplacianOperator(const Graph& graph,
                             const Eigen::VectorXd& pinning = Eigen::VectorXd());

  /// Stored square matrix M (asserted square), e.g. graph.Laplacian().
  explicit LaplacianOperator(Eigen::SparseMatrix<double, Eigen::RowMajor> matrix);

  Eigen::Index rows() const { return size_; }
  Eigen::Index cols() const { return size_; }

  /// y_out = M x_in; both arrays of rows() entries, not aliased. Threads via parallel_for.
  void perform_op(const double* x_in, double* y_out) const;

  /// max_i sum_j |m_ij| >= the largest |eigenvalue| of M (Gershgorin), e.g. 2 max_i d_i for L.
  double GershgorinBound() const;

 private:
  Eigen::Index size_ = 0;
  // M = diag(diagonal_) + off_diagonal_scale_ * R: matrix-free has R = the graph's adjacency
  // (borrowed) with scale -1; stored has R = stored_, an empty diagonal and scale 1.
  const Graph::Adjacency& Rows() const { return borrowed_ != nullptr ? *borrowed_ : stored_; }

  const Graph::Adjacency* borrowed_ = nullptr;
  Graph::Adjacency stored_;
  Eigen::VectorXd diagonal_;
  double off_diagonal_scale_ = 1.0;
};

}  // namespace mfdc
