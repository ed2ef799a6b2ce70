#include "graphs/laplacian_operator.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <utility>

#include "core/parallel_for.h"

namespace mfdc {

namespace {
// Rows per parallel task: large enough that the per-task call is noise next to the row work.
constexpr Eigen::Index kRowsPerTask = 16384;
}  // namespace

LaplacianOperator::LaplacianOperator(const Graph& graph, const Eigen::VectorXd& pinning)
    : size_(graph.num_nodes()),
      borrowed_(&graph.adjacency()),
      diagonal_(graph.InDegrees()),
      off_diagonal_scale_(-1.0) {
  assert(pinning.size() == 0 || pinning.size() == size_);
  if (pinning.size() == size_) diagonal_ += pinning;
}

LaplacianOperator::LaplacianOperator(Eigen::SparseMatrix<double, Eigen::RowMajor> matrix)
    : size_(matrix.rows()), stored_(std::move(matrix)) {
  assert(stored_.rows() == stored_.cols());
  stored_.makeCompressed();
}

void LaplacianOperator::perform_op(const double* x_in, double* y_out) const {
  const Graph::Adjacency& r = Rows();
  const int* outer = r.outerIndexPtr();
  const int* inner = r.innerIndexPtr();
  const double* value = r.valuePtr();
  const double* diagonal = diagonal_.size() ? diagonal_.data() : nullptr;
  const double scale = off_diagonal_scale_;
  const Eigen::Index n = size_;
  const std::int64_t tasks = (n + kRowsPerTask - 1) / kRowsPerTask;
  parallel_for(0, tasks, [&](std::int64_t task) {
    const Eigen::Index end = std::min<Eigen::Index>(n, (task + 1) * kRowsPerTask);
    for (Eigen::Index i = task * kRowsPerTask; i < end; ++i) {
      double sum = 0;
      for (int p = outer[i]; p < outer[i + 1]; ++p) sum += value[p] * x_in[inner[p]];
      y_out[i] = scale * sum + (diagonal ? diagonal[i] * x_in[i] : 0.0);
    }
  });
}

double LaplacianOperator::GershgorinBound() const {
  const Graph::Adjacency& r = Rows();
  double bound = 0;
  for (Eigen::Index i = 0; i < size_; ++i) {
    double row = diagonal_.size() ? std::abs(diagonal_[i]) : 0.0;
    for (Graph::Adjacency::InnerIterator it(r, i); it; ++it) row += std::abs(it.value());
    bound = std::max(bound, row);
  }
  return bound;
}

}  // namespace mfdc
