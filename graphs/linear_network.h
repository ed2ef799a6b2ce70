#pragma once
// The networked closed loop of linear agents under the protocols of consensus_design.h, stored
// compactly and applied matrix-free, with the integrators that advance it. This is the path for
// large networks: one agent costs its own A_i (n x n), the graph's pattern and nothing else when B
// and K are common to all agents.
//
// For agent i (states x_i in R^n, input u_i in R^k):
//   dx_i/dt = A_i x_i + B_i u_i,   u_i = K_i e_i + u0_i,   e_i = sum_j a_ij x_j - d_i x_i
// with d_i = sum_j a_ij + g_i (in-degree plus leader pinning, eqs. 14 and 19) and u0_i the affine
// part of the protocol: the tracking reference K_i g_i C^T x_0, and with feedforward the steady
// input u*_i plus K_i (d_i x*_i - sum_j a_ij x*_j). The state vector is agent-major,
// [x_1; x_2; ...; x_N] (N n), the layout of SimulateNetwork.
//
// Integrators (one pass over the graph per stage, the stage arithmetic fused into it):
//   rk4   classical fixed step, without an excitation in the Horner form of core/integrators.h
//         (f is affine): per step 4 x (the pattern, A_i, the gathered stage vector, y read, one
//         stage vector written), no stage derivative and no accumulator stored.
//   dp45  Dormand-Prince 5(4) (Dormand & Prince 1980) with FSAL, the error of the embedded 4th
//         order solution in the RMS norm sqrt(mean((err / (atol + rtol max(|y_n|, |y_n+1|)))^2)),
//         step factor 0.9 err^-1/5 clamped to [0.2, 10] (no growth right after a rejection) and
//         Hairer's initial step: the same controller as scipy's solve_ivp(method="RK45").
//   taylor  the Taylor series of the exact solution, term by term, with h = 12 / InfinityNormBound()
//         (core/taylor_integrator.h): per term the pattern, A_i, one term read, one written and
//         the partial sum updated.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "core/integrators.h"
#include "core/large_buffer.h"
#include "graphs/consensus_design.h"
#include "graphs/graph.h"
#include "graphs/near_far_adjacency.h"

namespace mfdc {

/// Agents per parallel block of the closed loop's evaluation and of the integrators fused behind
/// it, for a network of N agents: 2048, doubled up to kMaxNetworkBlockAgents while the network
/// keeps at least 64 blocks (so that a static split over the threads stays even). A block is
/// large enough that its start costs nothing and small enough that its values stay in L2 between
/// the evaluation and the pass's gather. Larger blocks help the near/far layout's gather: a block
/// writes its far values into the slot runs of N / block destination blocks, so fewer and longer
/// runs (docs/performance.md, Choices behind the kernels, compares 2048, 8192 and 16384).
inline constexpr std::int64_t kMinNetworkBlockAgents = 2048, kMaxNetworkBlockAgents = 8192;
constexpr std::int64_t NetworkBlockAgents(std::int64_t num_agents) {
  std::int64_t block = kMinNetworkBlockAgents;
  while (block < kMaxNetworkBlockAgents && num_agents >= 64 * 2 * block) block *= 2;
  return block;
}

/// How the kernels read the graph: by compressed rows, or in the near/far layout of
/// graphs/near_far_adjacency.h (the two-state, one-input agents with a common B and K on a
/// unit-weight graph; kAuto takes it from kNearFarMinAgents agents on).
enum class NeighbourLayout { kAuto, kRows, kNearFar };

class LinearNetwork {
 public:
  /// A network of `num_agents` agents with n states and k inputs on `graph` (kept by reference:
  /// it must outlive the network). `degree_plus_pinning` is d_i + g_i (length N). `block_agents`:
  /// the agents of an evaluation block (1..kMaxNetworkBlockAgents; 0: NetworkBlockAgents(N)).
  LinearNetwork(const Graph& graph, int n, int k, const Eigen::Ref<const Eigen::VectorXd>& degree_plus_pinning,
                NeighbourLayout layout = NeighbourLayout::kAuto, std::int64_t block_agents = 0);

  /// A_i, row-major, agent after agent (N n^2 values; zero until set). A LargeBuffer: the
  /// kernels' 64-byte loads of it (two agents' A_i) then stay within a cache line, where a large
  /// std::vector's block from malloc starts 16 bytes past one and split every such load.
  LargeBuffer& A() { return A_; }
  /// B common to all agents (n x k) or per agent (N n k), row-major.
  void SetInputMatrix(const Eigen::Ref<const Eigen::MatrixXd>& B);
  void SetInputMatrices(std::vector<double> B_per_agent);
  /// K common to all agents (k x n) or per agent (N k n), row-major.
  void SetGain(const Eigen::Ref<const Eigen::MatrixXd>& K);
  void SetGains(std::vector<double> K_per_agent);
  /// u0_i (N k values); empty: zero.
  void SetInputOffsets(std::vector<double> u0) { u0_ = std::move(u0); }

  Eigen::Index num_agents() const { return N_; }
  /// Agents per evaluation block: the integrators' passes take blocks of this many agents, each
  /// starting at a multiple of it.
  std::int64_t block() const { return block_; }
  int n() const { return n_; }
  int k() const { return k_; }
  Eigen::Index rows() const { return N_ * n_; }
  Eigen::Index cols() const { return N_ * n_; }
  const Graph& graph() const { return *graph_; }

  /// dx = f(x) for the whole network (both length N n). `far`: scratch for the near/far path's
  /// far values (resized here; null: a vector of this call's own).
  void Apply(const double* x, double* dx, std::vector<double>* far = nullptr) const;
  /// y = M x, M the closed loop's linear part (f without u0), with Apply's `far`.
  void ApplyLinear(const double* x, double* y, std::vector<double>* far = nullptr) const;
  /// Inputs u (N k) at state x.
  void Inputs(const double* x, double* u) const;

  /// Agent i's blocks (for checks and the dense closed loop of small networks).
  Eigen::MatrixXd AgentA(Eigen::Index i) const;
  Eigen::MatrixXd AgentB(Eigen::Index i) const;
  Eigen::MatrixXd AgentK(Eigen::Index i) const;
  /// B_i, row-major n x k, without a copy (the common B when it is shared).
  const double* InputMatrix(Eigen::Index i) const { return B_.data() + (common_B_ ? 0 : i * n_ * k_); }
  /// K_i, row-major k x n, without a copy (the common K when it is shared).
  const double* GainMatrix(Eigen::Index i) const { return K_.data() + (common_K_ ? 0 : i * n_ * k_); }
  /// Whether every adjacency weight is 1 (the kernels then read the pattern alone).
  bool unit_weights() const { return weight_ == nullptr; }

  /// Bytes one right-hand-side evaluation must move at least: the adjacency pattern (and weights
  /// when not all 1; on the near/far path its index bytes, the far values written and read, and
  /// the state read once more by their gather), d_i, A_i (and B_i, K_i, u0_i when per agent),
  /// the state read once and the derivative written once.
  double BytesPerEvaluation() const;

  /// f of agents [begin, end) into dx (their (end - begin) n values, contiguous), reading the
  /// network state x (N n). Returns sum_i |u_i|^2 over those agents (for the control effort).
  /// The integrators call this block by block and fuse their stage arithmetic behind it. This
  /// one reads the graph by rows whatever the layout; the next two are the near/far path.
  double EvaluateBlock(const double* x, std::int64_t begin, std::int64_t end, double* dx) const;

  /// Whether evaluations take the near/far path (graphs/near_far_adjacency.h): the layout was
  /// built and the agents are the plain ones it serves (two states, one input, common B and K, no
  /// offsets). Then an evaluation of x is PrepareEvaluation(x, far) once, and EvaluateBlock(x,
  /// far, ...) on blocks of block() agents that start at multiples of it.
  bool near_far() const;
  /// Values PrepareEvaluation writes (far neighbour entries; 0 unless near_far()).
  std::int64_t far_values() const { return near_far() ? layout_->far_entries() : 0; }
  /// z_j = K x_j of every far neighbour entry, in the layout's slot order, into far (far_values()).
  void PrepareEvaluation(const double* x, double* far) const;
  /// PrepareEvaluation's values whose source is one of agents [begin, end) (a block of
  /// block() agents that starts at a multiple of it): a pass that writes x block by block
  /// gathers each block as it goes, and the next pass needs no PrepareEvaluation.
  void PrepareEvaluationOfBlock(const double* x, std::int64_t begin, double* far) const;
  /// EvaluateBlock on the near/far path when far is PrepareEvaluation's output for this x, by rows
  /// when far is null. With a common gain u_i = K (sum_near x_j - d_i x_i) + sum_far z_j: the
  /// same u as by rows, its sum in another order.
  double EvaluateBlock(const double* x, const double* far, std::int64_t begin, std::int64_t end, double* dx) const;
  /// EvaluateBlock(x, far, begin, end, dx) on the near/far path (near_far(), far not null) with
  /// the derivative handed to op(p, f_p) for each of the agents' state values p (the network's
  /// index, begin n .. end n - 1) while it is in registers, instead of stored: the integrators'
  /// stage arithmetic fused into the evaluation. Returns sum_i |u_i|^2 over the agents and the sum
  /// of op's values (0 when it returns nothing; core/integrators.h's ApplyStageOp).
  /// Defined in graphs/internal/linear_network_kernels.h, which the translation units that call it
  /// include.
  template <typename Op>
  StageSums EvaluateNearFarBlockWith(const double* x, const double* far, std::int64_t begin, std::int64_t end, Op&& op) const;
  /// EvaluateBlock(x, far, ...) of the linear part alone, M x without the offsets u0_i (equal to
  /// it when there are none; the Taylor integrator's terms after the first).
  double EvaluateLinearBlock(const double* x, const double* far, std::int64_t begin, std::int64_t end, double* dx) const;
  /// An upper bound R >= ||M||_inf of the closed loop's linear part M (the largest row sum of
  /// |M_pq|): for agent i and state r, sum_c |A_i - d_i B_i K_i|_rc + (sum_j |a_ij|) sum_c
  /// |B_i K_i|_rc. It sets the Taylor integrator's step (core/taylor_integrator.h).
  double InfinityNormBound() const;
  /// Values per agent in the state vector (n).
  int stride() const { return n_; }

 private:
  const Graph* graph_;
  Eigen::Index N_;
  std::int64_t block_;
  int n_, k_;
  const int* outer_;
  const int* inner_;
  const double* weight_;  // null when every weight is 1
  std::vector<double> degree_;  // empty when d_i is the pattern's row length (unit weights, no pinning)
  LargeBuffer A_;
  std::vector<double> B_, K_, u0_;
  bool common_B_ = true, common_K_ = true;
  std::shared_ptr<const NearFarAdjacency> layout_;  // null: by rows
  template <int kS, typename Op>
  StageSums NearFarPairs(const double* x, const double* far, std::int64_t begin, std::int64_t end, Op& op) const;
  double EvaluatePlainPairs(const double* x, std::int64_t begin, std::int64_t end, double* dx) const;
  template <int kN, int kK>
  double EvaluateBlockN(const double* x, std::int64_t begin, std::int64_t end, double* dx, bool affine) const;
};

/// The compact closed loop of a protocol (consensus_design.h) on linear agents without integral
/// action: B and K stored once when they are the same for every agent. x_star, u_star: the
/// feedforward steady states (empty when off). Throws InputError for integral action.
LinearNetwork ClosedLoopNetwork(const Graph& graph, const Eigen::Ref<const Eigen::VectorXd>& pinning,
                                const std::vector<LinearAgent>& agents, const GainDesign& design,
                                const ProtocolOptions& protocol, const std::vector<Eigen::VectorXd>& x_star = {},
                                const std::vector<Eigen::VectorXd>& u_star = {});

/// The closed loop's linear part M as the operator Spectra's solvers take (Scalar, rows(), cols(),
/// perform_op: y = M x, i.e. f without u0), so the closed-loop spectrum needs no stored matrix.
/// Holds the near/far path's far values between calls; perform_op is const and may be called
/// from several threads, one at a time. `network` is kept by reference: it must outlive this.
class LinearNetworkOperator {
 public:
  using Scalar = double;
  explicit LinearNetworkOperator(const LinearNetwork& network) : network_(&network) {}
  Eigen::Index rows() const { return network_->rows(); }
  Eigen::Index cols() const { return network_->cols(); }
  void perform_op(const double* x_in, double* y_out) const;

 private:
  const LinearNetwork* network_;
  mutable std::vector<double> far_;
  mutable std::mutex far_mutex_;
};

/// The rightmost eigenvalue of the closed loop's linear part, matrix-free (no stored A_cl):
/// VerifyClosedLoopOperator (graphs/consensus_design.h) on LinearNetworkOperator.
ClosedLoopVerification VerifyClosedLoop(const LinearNetwork& network, const ArnoldiOptions& options = {});

/// rk4 and dp45 take any agents; taylor (core/taylor_integrator.h) linear agents without an
/// external input, whose closed loop is the autonomous affine system it needs.
enum class Integrator { kRk4, kDormandPrince45, kTaylor };
template <>
struct EnumNames<Integrator> {
  static constexpr EnumName<Integrator> kTable[] = {
      {Integrator::kRk4, "rk4"}, {Integrator::kDormandPrince45, "dp45"}, {Integrator::kTaylor, "taylor"}};
};

}  // namespace mfdc
