#pragma once
// Joint identification of coupled agents and of the graph that couples them, from one log per
// agent (each holding only the agent's time, states and external input).
//
// Model. Agent i (n states, k inputs) of a diffusively coupled network obeys
//   dx_i/dt = Gamma_own_i theta(x_i, e_i) + sum_{j in C_i} a_ij G_i (x_j - x_i),
// with theta the candidate library of identify (eq. 23 by default), C_i the candidate neighbours
// of agent i, a_ij the unknown weight with which i hears j (graphs/graph.h's convention; zero for
// a non-edge) and G_i (n x n) the inner coupling: the states the coupling enters through and with
// what gains. Under the consensus protocol of eq. (14) with input u_i = K_i sum_j a_ij (x_j - x_i)
// + e_i, G_i = B_i K_i, known to whoever ran the protocol (`mfdc control --logs` writes it to
// network.json); the agents' own dynamics and the graph are the unknowns.
//
// Regression. Rows are (agent i, state equation r, sample t): the smoothed derivative of x_ir
// (Savitzky-Golay, eq. 7, per agent as in identify) against the agent's own library terms in
// equation r and, for each candidate j, the column (G_i (xs_j - xs_i))_r of the smoothed states.
// The unknowns are the own coefficients (one per agent, term and equation), the weights (one per
// directed candidate edge; with `symmetric` one per undirected candidate edge, shared by the
// equations of both ends, a_ij = a_ji) and, for `shared` terms, one coefficient per term and
// equation for all agents. Agent i's rows touch only its own unknowns, its weights and the shared
// ones, so each agent's block is reduced to its triangular factor first (exact for least squares)
// and the joint system (solvers/joint_regression.h) has about agents x columns rows, whatever the
// logs' length; Algorithm 1's sweeps solve it with SuiteSparseQR.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <string>
#include <vector>

#include "core/savitzky_golay_selection.h"
#include "core/sparse_model.h"
#include "graphs/graph.h"
#include "solvers/identification_data.h"
#include "solvers/joint_regression.h"

namespace mfdc {

/// One log per agent of a network, on one time base.
struct NetworkLogs {
  std::vector<IdentificationData> agents;  // agent i: X (m x n), U (m x k), names, h
  Eigen::VectorXd t;                       // the common sample times (m)
};

/// Reads DIR/agent_<i>.csv for i = 0 .. N-1 (each index present once, no gaps). States are every
/// column but the time and the inputs; inputs are `inputs` when given, else the columns named e,
/// e<digits> or starting with u. Throws InputError naming the file: a missing index, columns that
/// differ from agent_0's, a different number of samples or other sample times (beyond 1e-9
/// relative) than agent_0.csv, no agent_<i>.csv at all.
NetworkLogs ReadNetworkLogs(const std::string& dir, const std::vector<std::string>& inputs = {});

/// The candidate neighbours of each of N agents (sorted, without the agent itself):
///   "all"      every other agent
///   "knn:K"    the K agents nearest in cyclic index distance (i-1, i+1, i-2, i+2, ...)
///   FILE.csv   an edge list (graphs/edge_list.h, read directed): j is a candidate of i when the
///              file has an edge j -> i
/// Throws InputError naming the option, file and line (an agent outside 0..N-1, a self loop).
std::vector<std::vector<Eigen::Index>> NetworkCandidates(const std::string& spec, Eigen::Index num_agents);

struct NetworkIdentifyOptions {
  /// The agents' own library (CandidateLibrary::FromSpec over the logs' states and inputs).
  std::string library = "paper";
  /// Savitzky-Golay window (0: chosen per agent by GCV, core/savitzky_golay_selection.h) and order.
  int sg_window = 0;
  int sg_order = 3;
  SavitzkyGolaySelectionOptions sg_selection;
  /// Candidate neighbours, NetworkCandidates' spec. Default "all".
  std::string candidates = "all";
  /// One weight per undirected candidate edge, a_ij = a_ji (the candidate sets are symmetrized).
  bool symmetric = false;
  /// Terms (canonical names, e.g. "e" or "x1") whose coefficient in each equation is one unknown
  /// shared by all agents.
  std::vector<std::string> shared;
  /// Inner coupling G_i (n x n): one matrix for every agent, or one per agent.
  std::vector<Eigen::MatrixXd> inner_coupling;
  /// Where the inner coupling came from, the start of a message refusing it (the command line
  /// names network.json when it was read from there).
  std::string inner_coupling_source = "NetworkIdentifyOptions::inner_coupling";
  /// Algorithm 1's thresholds on own (and shared) coefficients and on weights. Defaults 0.05, as
  /// identify's.
  double threshold = 0.05;
  double coupling_threshold = 0.05;
  int max_sweeps = 10;
  JointSolver solver = JointSolver::kSparseQr;
  bool IsValid(std::string* error) const;
};

/// The joint regression problem of a network's logs, prepared: per agent the smoothed states and
/// derivatives, the unknowns' layout, each agent's block (compressed or in full).
class NetworkRegression {
 public:
  /// Smooths and differentiates every agent's log (in parallel) and lays out the unknowns.
  /// Throws InputError for bad options, a shared term not in the library, inner couplings of the
  /// wrong size or number, logs too short for the window.
  NetworkRegression(const NetworkIdentifyOptions& options, const NetworkLogs& logs);

  Eigen::Index num_agents() const { return static_cast<Eigen::Index>(agents_.size()); }
  int n() const { return n_; }
  Eigen::Index unknowns() const { return unknowns_; }
  const CandidateLibrary& library() const { return library_; }
  /// Human-readable name of an unknown: "agent 3: x1^2 in dx2/dt", "weight 5 -> 3",
  /// "weight 3 <-> 5", "shared e in dx1/dt".
  std::string UnknownName(Eigen::Index g) const;
  /// Algorithm 1's threshold of each unknown.
  std::vector<double> Thresholds() const;

  /// Agent i's smoothed states and derivatives (m x n) and the samples its rows use.
  const Eigen::MatrixXd& Smoothed(Eigen::Index i) const { return agents_[static_cast<size_t>(i)].xs; }
  const Eigen::MatrixXd& Derivatives(Eigen::Index i) const { return agents_[static_cast<size_t>(i)].dx; }
  const std::vector<Eigen::Index>& Samples(Eigen::Index i) const { return agents_[static_cast<size_t>(i)].samples; }
  /// Agent i's candidate neighbours (symmetrized when symmetric) and the unknown of each weight.
  const std::vector<Eigen::Index>& Candidates(Eigen::Index i) const { return agents_[static_cast<size_t>(i)].candidates; }
  Eigen::Index WeightUnknown(Eigen::Index i, size_t candidate) const {
    return agents_[static_cast<size_t>(i)].weight_unknowns[candidate];
  }
  /// Unknown of term `term`'s coefficient in agent i's equation r (own or shared).
  Eigen::Index CoefficientUnknown(Eigen::Index i, int term, int r) const;
  const Eigen::MatrixXd& InnerCoupling(Eigen::Index i) const;
  /// Savitzky-Golay window and order used for agent i.
  std::pair<int, int> SavitzkyGolay(Eigen::Index i) const { return agents_[static_cast<size_t>(i)].sg; }

  /// Agent i's block reduced to its triangular factor (StreamingQr over its rows a chunk at a time).
  JointBlock CompressedBlock(Eigen::Index i) const;
  /// Every agent's compressed block (in parallel).
  std::vector<JointBlock> CompressedBlocks() const;
  /// The uncompressed joint system (rows: agent, then equation, then sample; columns: unknowns),
  /// built column by column in compressed sparse form. For checks and small networks: its size is
  /// agents x equations x samples rows.
  void FullSystem(Eigen::SparseMatrix<double>* A, Eigen::VectorXd* b) const;

 private:
  // Agent i's local unknowns, in its block's column order: every term in equation 0, then in
  // equation 1, ..., then its weights.
  std::vector<Eigen::Index> LocalColumns(Eigen::Index i) const;
  struct Agent {
    Eigen::MatrixXd xs, dx, u;              // smoothed states, derivatives (m x n), inputs (m x k)
    std::vector<Eigen::Index> samples;      // rows used
    std::vector<Eigen::Index> candidates;   // sorted
    std::vector<Eigen::Index> weight_unknowns;
    std::pair<int, int> sg;
  };
  NetworkIdentifyOptions options_;
  CandidateLibrary library_;
  int n_ = 0, p_ = 0;
  std::vector<int> shared_terms_;   // library indices of shared terms
  std::vector<int> own_terms_;      // the others
  std::vector<Agent> agents_;
  std::vector<Eigen::MatrixXd> coupling_;
  Eigen::Index own_per_agent_ = 0, shared_begin_ = 0, weights_begin_ = 0, unknowns_ = 0;
  std::vector<std::pair<Eigen::Index, Eigen::Index>> weight_pairs_;  // (i, j): i hears j (symmetric: i < j)
};

struct NetworkIdentification {
  std::string message;
  bool ok() const { return regression.ok(); }
  std::vector<SparseModel> models;  // agent i's own dynamics (shared terms included)
  std::vector<Edge> edges;          // recovered: from j to i with weight a_ij, sorted by (to, from)
  JointStlsqSummary regression;
  double seconds_prepare = 0, seconds_compress = 0, seconds_solve = 0;
};

/// Prepares, compresses and solves; false with result->message (and no models) when the joint
/// system is rank deficient. Throws InputError for bad options or logs.
bool IdentifyNetwork(const NetworkIdentifyOptions& options, const NetworkLogs& logs, NetworkIdentification* result);

/// Precision and recall of recovered directed edges against the true ones, and weight errors
/// over their union (a missed edge counts its whole weight, a spurious one its recovered weight).
struct EdgeRecovery {
  Eigen::Index true_edges = 0, recovered_edges = 0, correct_edges = 0;
  double precision = 0, recall = 0;  // NaN-free: 1 when the denominator is 0
  double weight_max_error = 0, weight_rms_error = 0;
};
EdgeRecovery CompareEdges(const std::vector<Edge>& recovered, const std::vector<Edge>& truth);

}  // namespace mfdc
