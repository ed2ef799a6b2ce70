#include "graphs/laplacian_operator.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <utility>

#include "core/parallel_for.h"
#include "core/simd.h"

namespace mfdc {

namespace {
// Eight agents' values: one 512-bit vector (or narrower ones on machines without it; core/simd.h).
using EightValues = simd::Double8;
using EightLanes = simd::Int64x8;
// Rows per parallel task: large enough that the per-task call is noise next to the row work.
constexpr Eigen::Index kRowsPerTask = 16384;
// Rows per block of the near/far layout (its far values are summed in a table of this size).
constexpr std::int64_t kRowsPerBlock = 4096;
}  // namespace

LaplacianOperator::LaplacianOperator(const Graph& graph, const Eigen::VectorXd& pinning)
    : size_(graph.num_nodes()),
      borrowed_(&graph.adjacency()),
      diagonal_(graph.InDegrees()),
      off_diagonal_scale_(-1.0) {
  assert(pinning.size() == 0 || pinning.size() == size_);
  if (pinning.size() == size_) diagonal_ += pinning;
  if (size_ >= kNearFarMinAgents && NearFarAdjacency::Applicable(graph.adjacency())) {
    layout_ = std::make_shared<NearFarAdjacency>(graph.adjacency(), kRowsPerBlock);
    // What the layout's degrees leave of the diagonal: the pinning.
    pinning_ = pinning.size() == size_ ? pinning : Eigen::VectorXd::Zero(size_);
  }
}

LaplacianOperator::LaplacianOperator(Eigen::SparseMatrix<double, Eigen::RowMajor> matrix)
    : size_(matrix.rows()), stored_(std::move(matrix)) {
  assert(stored_.rows() == stored_.cols());
  stored_.makeCompressed();
}

void LaplacianOperator::NearFarProduct(const double* x, double* y) const {
  const NearFarAdjacency& g = *layout_;
  std::lock_guard<std::mutex> lock(*far_mutex_);
  far_.resize(static_cast<size_t>(g.far_entries()));
  g.Gather([&](std::int64_t j) { return x[j]; }, x, 1, far_.data());
  const std::int64_t blocks = (size_ + kRowsPerBlock - 1) / kRowsPerBlock;
  WithOffsetCount(g.num_offsets(), [&](auto count) {
    constexpr int kS = decltype(count)::value;
    parallel_for_balanced(0, blocks, [&](std::int64_t b) {
      const std::int64_t begin = b * kRowsPerBlock, end = std::min<std::int64_t>(size_, begin + kRowsPerBlock);
      double far_sum[kRowsPerBlock];
      g.SumFarOfBlock(b, far_.data(), far_sum);
      std::int64_t offset[kS > 0 ? kS : 1];
      for (int s = 0; s < kS; ++s) offset[s] = g.offsets()[s];
      const std::uint8_t* mask = g.row_mask();
      const std::uint8_t* degree = g.degree();
      const double* pin = pinning_.data();
      const EightLanes agent_byte = {0, 8, 16, 24, 32, 40, 48, 56};  // lane -> its agent's byte of a word
      auto one_agent = [&](std::int64_t i) {
        const double near = NearSum<kS>(x, i, g.offsets(), mask[i]);
        y[i] = (static_cast<double>(degree[i]) + pin[i]) * x[i] - (near + far_sum[i - begin]);
      };
      const auto [lo, hi] = g.GroupSpan(begin, end, 8);
      for (std::int64_t i = begin; i < lo; ++i) one_agent(i);
      for (std::int64_t i = lo; i < hi; i += 8) {
        // Eight agents at a time, each offset one load, its lanes selected by the mask bits; the
        // same sums, in the same order, as one_agent.
        EightLanes m, d;
        StencilLanes<8>(mask, degree, i, agent_byte, m, d);
        EightValues near{}, xs, xi, pi, fi;
        for (int s = 0; s < kS; ++s) {
          std::memcpy(&xs, x + i + offset[s], sizeof xs);
          near += simd::Select((m & (std::int64_t{1} << s)) != 0, xs, EightValues{});
        }
        std::memcpy(&xi, x + i, sizeof xi);
        std::memcpy(&pi, pin + i, sizeof pi);
        std::memcpy(&fi, far_sum + (i - begin), sizeof fi);
        const EightValues out = (simd::Convert<EightValues>(d) + pi) * xi - (near + fi);
        std::memcpy(y + i, &out, sizeof out);
      }
      for (std::int64_t i = hi; i < end; ++i) one_agent(i);
    }, 4);
  });
}

void LaplacianOperator::perform_op(const double* x_in, double* y_out) const {
  if (layout_ != nullptr) {
    NearFarProduct(x_in, y_out);
    return;
  }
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
