#include "graphs/linear_network.h"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <complex>

#include "core/error.h"
#include "core/parallel_for.h"
#include "core/simd.h"
#include "graphs/internal/linear_network_kernels.h"

namespace mfdc {

namespace {
// Agents between a neighbour-state prefetch and its use (about a memory latency of work).
constexpr std::int64_t kPrefetch = 16;
constexpr int kPrefetchEntries = 96;
}  // namespace

namespace {
// M's entries row after row: the layout the kernels read.
std::vector<double> RowMajorValues(const Eigen::Ref<const Eigen::MatrixXd>& M) {
  std::vector<double> v(static_cast<size_t>(M.size()));
  Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(v.data(), M.rows(), M.cols()) = M;
  return v;
}
}  // namespace

LinearNetwork::LinearNetwork(const Graph& graph, int n, int k, const Eigen::Ref<const Eigen::VectorXd>& degree_plus_pinning,
                             NeighbourLayout layout, std::int64_t block_agents)
    : graph_(&graph), N_(graph.num_nodes()), block_(block_agents == 0 ? NetworkBlockAgents(N_) : block_agents), n_(n), k_(k) {
  if (n < 1 || k < 1 || n > 64 || k > 16) {
    throw InputError(fmt::format("a network agent with {} states and {} inputs: expected 1..64 states and 1..16 inputs", n, k));
  }
  if (block_ < 1 || block_ > kMaxNetworkBlockAgents) {
    throw InputError(fmt::format("network block of {} agents: expected 1..{} (0: by the network's size)", block_agents,
                                 kMaxNetworkBlockAgents));
  }
  if (degree_plus_pinning.size() != N_) {
    throw InputError(fmt::format("{} degrees for a graph of {} nodes", degree_plus_pinning.size(), N_));
  }
  const auto& adj = graph.adjacency();
  assert(adj.isCompressed());
  outer_ = adj.outerIndexPtr();
  inner_ = adj.innerIndexPtr();
  weight_ = adj.valuePtr();
  bool unit = true;
  for (Eigen::Index p = 0; p < adj.nonZeros() && unit; ++p) unit = weight_[p] == 1.0;
  if (unit) weight_ = nullptr;  // the pattern alone then describes the graph: half the bytes
  degree_.assign(degree_plus_pinning.data(), degree_plus_pinning.data() + N_);
  bool from_pattern = unit;
  for (Eigen::Index i = 0; i < N_ && from_pattern; ++i) from_pattern = degree_[static_cast<size_t>(i)] == outer_[i + 1] - outer_[i];
  if (from_pattern) degree_.clear();
  const bool servable = n == 2 && k == 1 && unit && from_pattern;
  if (layout == NeighbourLayout::kNearFar || (layout == NeighbourLayout::kAuto && N_ >= kNearFarMinAgents)) {
    if (servable && NearFarAdjacency::Applicable(adj)) layout_ = std::make_shared<NearFarAdjacency>(adj, block_);
  }
  A_ = LargeBuffer::Filled(static_cast<size_t>(N_ * n * n), 0.0);
  B_.assign(static_cast<size_t>(n * k), 0.0);
  K_.assign(static_cast<size_t>(k * n), 0.0);
}

void LinearNetwork::SetInputMatrix(const Eigen::Ref<const Eigen::MatrixXd>& B) {
  if (B.rows() != n_ || B.cols() != k_) throw InputError(fmt::format("B is {} x {}, expected {} x {}", B.rows(), B.cols(), n_, k_));
  B_ = RowMajorValues(B);
  common_B_ = true;
}

void LinearNetwork::SetInputMatrices(std::vector<double> B) {
  assert(static_cast<Eigen::Index>(B.size()) == N_ * n_ * k_);
  B_ = std::move(B);
  common_B_ = false;
}

void LinearNetwork::SetGain(const Eigen::Ref<const Eigen::MatrixXd>& K) {
  if (K.rows() != k_ || K.cols() != n_) throw InputError(fmt::format("K is {} x {}, expected {} x {}", K.rows(), K.cols(), k_, n_));
  K_ = RowMajorValues(K);
  common_K_ = true;
}

void LinearNetwork::SetGains(std::vector<double> K) {
  assert(static_cast<Eigen::Index>(K.size()) == N_ * k_ * n_);
  K_ = std::move(K);
  common_K_ = false;
}

// kN, kK > 0: sizes fixed at compile time (the two-state, one-input oscillators of the paper);
// 0: read at run time.
template <int kN, int kK>
double LinearNetwork::EvaluateBlockN(const double* x, std::int64_t begin, std::int64_t end, double* dx, bool affine) const {
  const int n = kN > 0 ? kN : n_;
  const int k = kK > 0 ? kK : k_;
  const bool offsets = affine && !u0_.empty();
  double effort = 0;
  double e[64], u[16];
  for (std::int64_t i = begin; i < end; ++i) {
    // The neighbours of an agent kPrefetch ahead are requested now: the rewired edges of a small
    // world point anywhere, and without this each such load waits out a full memory latency.
    if (i + kPrefetch < N_) {
      for (int p = outer_[i + kPrefetch]; p < outer_[i + kPrefetch + 1]; ++p) {
        simd::Prefetch(x + static_cast<std::int64_t>(inner_[p]) * n);
      }
    }
    const double* xi = x + i * n;
    for (int c = 0; c < n; ++c) e[c] = 0;
    const int p_end = outer_[i + 1];
    if (weight_ == nullptr) {
      for (int p = outer_[i]; p < p_end; ++p) {
        const double* xj = x + static_cast<std::int64_t>(inner_[p]) * n;
        for (int c = 0; c < n; ++c) e[c] += xj[c];
      }
    } else {
      for (int p = outer_[i]; p < p_end; ++p) {
        const double* xj = x + static_cast<std::int64_t>(inner_[p]) * n;
        const double w = weight_[p];
        for (int c = 0; c < n; ++c) e[c] += w * xj[c];
      }
    }
    const double d = degree_.empty() ? static_cast<double>(p_end - outer_[i]) : degree_[static_cast<size_t>(i)];
    for (int c = 0; c < n; ++c) e[c] -= d * xi[c];
    const double* K = common_K_ ? K_.data() : K_.data() + i * k * n;
    for (int r = 0; r < k; ++r) {
      double v = offsets ? u0_[static_cast<size_t>(i * k + r)] : 0.0;
      for (int c = 0; c < n; ++c) v += K[r * n + c] * e[c];
      u[r] = v;
      effort += v * v;
    }
    const double* A = A_.data() + i * n * n;
    const double* B = common_B_ ? B_.data() : B_.data() + i * n * k;
    double* out = dx + (i - begin) * n;
    for (int r = 0; r < n; ++r) {
      double v = 0;
      for (int c = 0; c < n; ++c) v += A[r * n + c] * xi[c];
      for (int q = 0; q < k; ++q) v += B[r * k + q] * u[q];
      out[r] = v;
    }
  }
  return effort;
}

// The paper's case with nothing per agent but A_i: two states, one input, unit weights, degrees
// from the pattern, B and K common, no offsets. Each agent's pair of states is one 16-byte
// vector, so the gather is one load and one add per neighbour and no branch depends on options.
double LinearNetwork::EvaluatePlainPairs(const double* x, std::int64_t begin, std::int64_t end, double* dx) const {
  using Pair = simd::Double2;
  const Pair* X = reinterpret_cast<const Pair*>(x);
  const double k0 = K_[0], k1 = K_[1], b0 = B_[0], b1 = B_[1];
  const int* inner = inner_;
  const double* A = A_.data();
  double effort = 0;
  int p = outer_[begin];
  // Neighbour states kPrefetchEntries adjacency entries ahead are requested early: the rewired
  // edges of a small world point anywhere, and each such load would otherwise wait out a full
  // memory latency (the ring lattice alone runs at the bandwidth; its rewired edges do not).
  const int nnz = outer_[N_];
  for (std::int64_t i = begin; i < end; ++i) {
    const int p_end = outer_[i + 1];
    const double d = static_cast<double>(p_end - p);
    Pair sum = {0, 0};
    for (; p < p_end; ++p) {
      if (p + kPrefetchEntries < nnz) simd::Prefetch(X + inner[p + kPrefetchEntries]);
      sum += X[inner[p]];
    }
    const Pair xi = X[i];
    const Pair e = sum - d * xi;
    const double u = k0 * e[0] + k1 * e[1];
    effort += u * u;
    const double* Ai = A + 4 * i;
    dx[2 * (i - begin)] = Ai[0] * xi[0] + Ai[1] * xi[1] + b0 * u;
    dx[2 * (i - begin) + 1] = Ai[2] * xi[0] + Ai[3] * xi[1] + b1 * u;
  }
  return effort;
}

double LinearNetwork::EvaluateBlock(const double* x, std::int64_t begin, std::int64_t end, double* dx) const {
  if (n_ == 2 && k_ == 1 && weight_ == nullptr && degree_.empty() && common_B_ && common_K_ && u0_.empty()) {
    return EvaluatePlainPairs(x, begin, end, dx);
  }
  if (n_ == 2 && k_ == 1) return EvaluateBlockN<2, 1>(x, begin, end, dx, true);
  return EvaluateBlockN<0, 0>(x, begin, end, dx, true);
}

bool LinearNetwork::near_far() const {
  return layout_ != nullptr && common_B_ && common_K_ && u0_.empty();
}

void LinearNetwork::PrepareEvaluation(const double* x, double* far) const {
  assert(near_far());
  const double k0 = K_[0], k1 = K_[1];
  layout_->Gather([&](std::int64_t j) { return k0 * x[2 * j] + k1 * x[2 * j + 1]; }, x, 2, far);
}

void LinearNetwork::PrepareEvaluationOfBlock(const double* x, std::int64_t begin, double* far) const {
  assert(near_far() && begin % block_ == 0);
  const double k0 = K_[0], k1 = K_[1];
  layout_->GatherSourcesOfBlock(begin / block_, [&](std::int64_t j) { return k0 * x[2 * j] + k1 * x[2 * j + 1]; }, far);
}

double LinearNetwork::EvaluateBlock(const double* x, const double* far, std::int64_t begin, std::int64_t end, double* dx) const {
  if (far == nullptr) return EvaluateBlock(x, begin, end, dx);
  double* out = dx - begin * n_;  // op's index is the network's
  return EvaluateNearFarBlockWith(x, far, begin, end, [out](std::int64_t p, double f) { out[p] = f; }).effort;
}

void LinearNetwork::Apply(const double* x, double* dx, std::vector<double>* far_scratch) const {
  const std::int64_t blocks = (N_ + block_ - 1) / block_;
  const double* far = nullptr;
  std::vector<double> own;
  if (near_far()) {
    std::vector<double>& values = far_scratch != nullptr ? *far_scratch : own;
    values.resize(static_cast<size_t>(far_values()));
    PrepareEvaluation(x, values.data());
    far = values.data();
  }
  parallel_for_balanced(0, blocks, [&](std::int64_t b) {
    const std::int64_t begin = b * block_, end = std::min<std::int64_t>(N_, begin + block_);
    EvaluateBlock(x, far, begin, end, dx + begin * n_);
  }, 4);
}

double LinearNetwork::EvaluateLinearBlock(const double* x, const double* far, std::int64_t begin, std::int64_t end,
                                          double* dx) const {
  if (u0_.empty()) return EvaluateBlock(x, far, begin, end, dx);
  assert(far == nullptr);  // offsets keep the network on the rows (near_far())
  if (n_ == 2 && k_ == 1) return EvaluateBlockN<2, 1>(x, begin, end, dx, false);
  return EvaluateBlockN<0, 0>(x, begin, end, dx, false);
}

void LinearNetwork::ApplyLinear(const double* x_in, double* y_out, std::vector<double>* far) const {
  if (u0_.empty()) {  // f is linear already: its fastest kernel serves
    Apply(x_in, y_out, far);
    return;
  }
  const std::int64_t blocks = (N_ + block_ - 1) / block_;
  parallel_for_balanced(0, blocks, [&](std::int64_t b) {
    const std::int64_t begin = b * block_, end = std::min<std::int64_t>(N_, begin + block_);
    EvaluateLinearBlock(x_in, nullptr, begin, end, y_out + begin * n_);
  }, 4);
}

void LinearNetworkOperator::perform_op(const double* x_in, double* y_out) const {
  const std::lock_guard<std::mutex> lock(far_mutex_);
  network_->ApplyLinear(x_in, y_out, &far_);
}

double LinearNetwork::InfinityNormBound() const {
  const std::int64_t blocks = (N_ + block_ - 1) / block_;
  std::vector<double> block_max(static_cast<size_t>(blocks), 0.0);
  parallel_for(0, blocks, [&](std::int64_t b) {
    std::vector<double> BK(static_cast<size_t>(n_ * n_));
    double m = 0;
    for (std::int64_t i = b * block_; i < std::min<std::int64_t>(N_, (b + 1) * block_); ++i) {
      if (i == b * block_ || !common_B_ || !common_K_) {
        const double* B = InputMatrix(i);
        const double* K = GainMatrix(i);
        for (int r = 0; r < n_; ++r)
          for (int c = 0; c < n_; ++c) {
            double v = 0;
            for (int q = 0; q < k_; ++q) v += B[r * k_ + q] * K[q * n_ + c];
            BK[static_cast<size_t>(r * n_ + c)] = v;
          }
      }
      double neighbours = 0;  // sum_j |a_ij|
      for (int p = outer_[i]; p < outer_[i + 1]; ++p) neighbours += weight_ ? std::abs(weight_[p]) : 1.0;
      const double d = degree_.empty() ? static_cast<double>(outer_[i + 1] - outer_[i]) : degree_[static_cast<size_t>(i)];
      const double* A = A_.data() + i * n_ * n_;
      for (int r = 0; r < n_; ++r) {
        double row = 0;
        for (int c = 0; c < n_; ++c) {
          const double bk = BK[static_cast<size_t>(r * n_ + c)];
          row += std::abs(A[r * n_ + c] - d * bk) + neighbours * std::abs(bk);
        }
        m = std::max(m, row);
      }
    }
    block_max[static_cast<size_t>(b)] = m;
  }, false, 4);
  return *std::max_element(block_max.begin(), block_max.end());
}

void LinearNetwork::Inputs(const double* x, double* u) const {
  // u_i = K_i e_i + u0_i, recomputed here rather than kept by the kernel (only records need it).
  parallel_for(0, N_, [&](std::int64_t i) {
    double e[64];
    for (int c = 0; c < n_; ++c) e[c] = 0;
    for (int p = outer_[i]; p < outer_[i + 1]; ++p) {
      const double w = weight_ ? weight_[p] : 1.0;
      for (int c = 0; c < n_; ++c) e[c] += w * x[static_cast<std::int64_t>(inner_[p]) * n_ + c];
    }
    const double d = degree_.empty() ? static_cast<double>(outer_[i + 1] - outer_[i]) : degree_[static_cast<size_t>(i)];
    for (int c = 0; c < n_; ++c) e[c] -= d * x[i * n_ + c];
    const double* K = common_K_ ? K_.data() : K_.data() + i * k_ * n_;
    for (int r = 0; r < k_; ++r) {
      double v = u0_.empty() ? 0.0 : u0_[static_cast<size_t>(i * k_ + r)];
      for (int c = 0; c < n_; ++c) v += K[r * n_ + c] * e[c];
      u[i * k_ + r] = v;
    }
  }, false, 4096);
}

Eigen::MatrixXd LinearNetwork::AgentA(Eigen::Index i) const {
  return Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(A_.data() + i * n_ * n_, n_, n_);
}
Eigen::MatrixXd LinearNetwork::AgentB(Eigen::Index i) const {
  return Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      B_.data() + (common_B_ ? 0 : i * n_ * k_), n_, k_);
}
Eigen::MatrixXd LinearNetwork::AgentK(Eigen::Index i) const {
  return Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      K_.data() + (common_K_ ? 0 : i * n_ * k_), k_, n_);
}

double LinearNetwork::BytesPerEvaluation() const {
  const double N = static_cast<double>(N_), nnz = static_cast<double>(outer_[N_]);
  double bytes = 4.0 * (N + 1) + 4.0 * nnz + (weight_ ? 8.0 * nnz : 0.0);  // pattern (+ weights)
  if (near_far()) {
    // The layout's indices, each far value written and read, the state read by their gather.
    bytes = layout_->IndexBytes() + 16.0 * static_cast<double>(layout_->far_entries()) + 8.0 * N * n_;
  }
  if (!degree_.empty()) bytes += 8.0 * N;                                  // d_i
  bytes += 8.0 * N * n_ * n_;                                             // A_i
  if (!common_B_) bytes += 8.0 * N * n_ * k_;
  if (!common_K_) bytes += 8.0 * N * n_ * k_;
  if (!u0_.empty()) bytes += 8.0 * N * k_;
  bytes += 2 * 8.0 * N * n_;  // the state read, the derivative written
  return bytes;
}

LinearNetwork ClosedLoopNetwork(const Graph& graph, const Eigen::Ref<const Eigen::VectorXd>& pinning,
                                const std::vector<LinearAgent>& agents, const GainDesign& design,
                                const ProtocolOptions& protocol, const std::vector<Eigen::VectorXd>& x_star,
                                const std::vector<Eigen::VectorXd>& u_star) {
  const Eigen::Index N = graph.num_nodes();
  if (static_cast<Eigen::Index>(agents.size()) != N) throw InputError(fmt::format("{} agents for {} graph nodes", agents.size(), N));
  if (protocol.integral && protocol.protocol != Protocol::kNone) {
    throw InputError("integral action adds states: the compact linear network does not take it");
  }
  const int n = static_cast<int>(agents[0].A.rows()), k = static_cast<int>(agents[0].B.cols());
  const bool coupled = protocol.protocol != Protocol::kNone, tracking = protocol.protocol == Protocol::kTracking;
  const bool ff = !x_star.empty();
  const Eigen::VectorXd degree = graph.InDegrees() + (tracking ? Eigen::VectorXd(pinning) : Eigen::VectorXd::Zero(N));
  LinearNetwork net(graph, n, k, degree);
  bool same_B = true, same_K = true;
  for (Eigen::Index i = 0; i < N; ++i) {
    const auto& a = agents[static_cast<size_t>(i)];
    if (a.A.rows() != n || a.A.cols() != n || a.B.rows() != n || a.B.cols() != k) {
      throw InputError(fmt::format("agent {} has {} states and {} inputs, agent 0 has {} and {}", i, a.A.rows(), a.B.cols(), n, k));
    }
    const std::vector<double> Ai = RowMajorValues(a.A);
    std::copy(Ai.begin(), Ai.end(), net.A().data() + i * n * n);
    same_B &= a.B == agents[0].B;
    if (coupled) same_K &= design.K[static_cast<size_t>(i)] == design.K[0];
  }
  // Per-agent blocks, row-major, agent after agent.
  auto flat = [&](auto&& matrix_of) {
    std::vector<double> v;
    for (Eigen::Index i = 0; i < N; ++i) {
      const std::vector<double> block = RowMajorValues(matrix_of(i));
      v.insert(v.end(), block.begin(), block.end());
    }
    return v;
  };
  if (same_B) {
    net.SetInputMatrix(agents[0].B);
  } else {
    net.SetInputMatrices(flat([&](Eigen::Index i) { return agents[static_cast<size_t>(i)].B; }));
  }
  if (!coupled) {
    net.SetGain(Eigen::MatrixXd::Zero(k, n));
  } else if (same_K) {
    net.SetGain(design.K[0]);
  } else {
    net.SetGains(flat([&](Eigen::Index i) { return design.K[static_cast<size_t>(i)]; }));
  }
  if (coupled && (tracking || ff)) {
    // The protocol's affine part u0_i (see the header).
    const auto controlled = ControlledStates(agents[0].B);
    const auto& adj = graph.adjacency();
    std::vector<double> u0(static_cast<size_t>(N * k));
    for (Eigen::Index i = 0; i < N; ++i) {
      Eigen::VectorXd e = Eigen::VectorXd::Zero(n);
      Eigen::VectorXd u = Eigen::VectorXd::Zero(k);
      if (ff) {
        e = degree[i] * x_star[static_cast<size_t>(i)];
        for (Graph::Adjacency::InnerIterator it(adj, i); it; ++it) e -= it.value() * x_star[static_cast<size_t>(it.col())];
        u = u_star[static_cast<size_t>(i)];
      } else {
        for (int c : controlled) e[c] = pinning[i] * protocol.reference;
      }
      u += design.K[static_cast<size_t>(i)] * e;
      for (int r = 0; r < k; ++r) u0[static_cast<size_t>(i * k + r)] = u[r];
    }
    net.SetInputOffsets(std::move(u0));
  }
  return net;
}

ClosedLoopVerification VerifyClosedLoop(const LinearNetwork& net, const ArnoldiOptions& o) {
  const LinearNetworkOperator op(net);
  return VerifyClosedLoopOperator(net.rows(), [&](const double* x, double* y) { op.perform_op(x, y); }, o);
}

}  // namespace mfdc
