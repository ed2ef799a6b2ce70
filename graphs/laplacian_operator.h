#pragma once
// The product y = M x with M = L + diag(a_0), the Laplacian of a graph plus an optional leader
// pinning (paper eqs. (14), (19)), as the operator that iterative eigensolvers apply. It is either
// matrix-free (from the graph's adjacency: y_i = (d_i + a_0i) x_i - sum_j a_ij x_j, L is never
// formed) or a stored sparse matrix; the eigensolver code path does not depend on which one it is
// given. Both run a compressed-row loop, except a large matrix-free one (see its constructor).
// The interface (Scalar, rows(), cols(), perform_op) is the one Spectra's solvers take.

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <memory>
#include <mutex>
#include <vector>

#include "graphs/graph.h"
#include "graphs/near_far_adjacency.h"

namespace mfdc {

class LaplacianOperator {
 public:
  using Scalar = double;

  /// Matrix-free M = D - A + diag(pinning) of `graph`, which must outlive the operator. From
  /// kNearFarMinAgents agents on, a unit-weight graph is read in the near/far layout of
  /// graphs/near_far_adjacency.h (y_i = (w_i + a_0i) x_i - sum_slots x_{i+o} - sum_far x_j with w_i
  /// the self weight), by rows otherwise.
  /// `pinning` is empty (no leader) or has graph.num_nodes() entries (asserted).
  explicit LaplacianOperator(const Graph& graph,
                             const Eigen::VectorXd& pinning = Eigen::VectorXd());

  /// Stored square matrix M (asserted square), e.g. graph.Laplacian().
  explicit LaplacianOperator(Eigen::SparseMatrix<double, Eigen::RowMajor> matrix);

  Eigen::Index rows() const { return size_; }
  Eigen::Index cols() const { return size_; }

  /// y_out = M x_in; both arrays of rows() entries, not aliased. Threads via parallel_for.
  void perform_op(const double* x_in, double* y_out) const;

  /// Whether products read the near/far layout.
  bool near_far() const { return layout_ != nullptr; }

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
  std::shared_ptr<const NearFarAdjacency> layout_;  // null: by rows
  Eigen::VectorXd pinning_;                         // a_0 (zero without a leader), with the layout
  mutable std::vector<double> far_;                 // perform_op's far values, one call at a time
  mutable std::unique_ptr<std::mutex> far_mutex_ = std::make_unique<std::mutex>();
  void NearFarProduct(const double* x_in, double* y_out) const;
};

}  // namespace mfdc
