#pragma once
// The halo of one rank's block of a partitioned network (distributed/partition.h) and the
// non-blocking exchange that fills it.
//
// Local numbering of rank r: its owned agents first, interior ones (every neighbour owned) then
// boundary ones (some neighbour on another rank), each group in global order; then the halo, the
// agents of other ranks that owned agents listen to, grouped by owner rank and in global order
// within a group.
//
// Per neighbour rank q: the send list (owned agents that q's agents listen to, in the order q
// keeps them in its halo) and the receive range (q's agents in this rank's halo, contiguous).
// Start() packs the send lists and posts MPI_Irecv / MPI_Isend of m doubles per agent; the
// interior agents need nothing from the halo and are evaluated before Finish() waits for it.
//
// What a halo agent's m doubles are: its n states (m = n), or with a projection P (m x n) the
// m values P x_j. The consensus protocol with one common gain needs of a neighbour only K x_j
// (u_i = sum_j a_ij K x_j - d_i K x_i), so P = K sends k values per agent instead of n (half the
// bytes for the paper's oscillators). A local state holds the owned agents' n values each, then
// the halo agents' m values each: [x_interior; x_boundary; z_halo], halo_offset() = owned n.
//
// The plan is built from the rank's own rows of the adjacency and one exchange of the lists
// (every rank asks its neighbours for the agents it needs), so it also holds for directed graphs.
// Construction is collective over all ranks.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <vector>

#include "distributed/partition.h"
#include "graphs/graph.h"

namespace mfdc {

class HaloExchange {
 public:
  /// The plan of this process's rank (MpiContext::Rank()) in `partition` of `graph`, for agents of
  /// `values_per_agent` (n) doubles each, sending P x_j (`projection`, m x n) of each halo agent j,
  /// or x_j itself when `projection` is empty. Collective. Throws InputError when the partition
  /// does not match the graph or the number of ranks, or the projection has not n columns.
  HaloExchange(const Graph& graph, const Partition& partition, int values_per_agent,
               const Eigen::Ref<const Eigen::MatrixXd>& projection = Eigen::MatrixXd());
  ~HaloExchange();
  HaloExchange(const HaloExchange&) = delete;
  HaloExchange& operator=(const HaloExchange&) = delete;

  struct Neighbor {
    int rank = 0;
    std::vector<std::int64_t> send;  // local indices of the owned agents rank `rank` needs
    std::int64_t recv_begin = 0;     // local index of its first agent in the halo
    std::int64_t recv_count = 0;     // its agents in the halo
  };

  std::int64_t num_interior() const { return num_interior_; }
  std::int64_t num_owned() const { return num_owned_; }
  std::int64_t num_halo() const { return static_cast<std::int64_t>(local_to_global_.size()) - num_owned_; }
  std::int64_t num_local() const { return static_cast<std::int64_t>(local_to_global_.size()); }
  int values_per_agent() const { return n_; }
  /// m: the values sent and kept per halo agent (n without a projection).
  int values_per_halo_agent() const { return m_; }
  /// Where the halo's values start in a local state (owned n), and the local state's size.
  std::int64_t halo_offset() const { return num_owned_ * n_; }
  std::int64_t local_size() const { return halo_offset() + num_halo() * m_; }
  /// Global agent index of local agent l (0 <= l < num_local()).
  const std::vector<std::int64_t>& local_to_global() const { return local_to_global_; }
  const std::vector<Neighbor>& neighbors() const { return neighbors_; }

  /// The rank's rows of the graph in local numbering: num_local() nodes, rows 0..num_owned()-1
  /// those of the owned agents (weights as in `graph`), halo rows empty; directed (a_{to,from}).
  const Graph& local_graph() const { return local_graph_; }

  /// Starts the exchange on the local state x (local_size() values): packs the send lists' values
  /// (projected), posts the receives into x's halo part. x must stay valid, and its halo part
  /// untouched, until Finish().
  void Start(double* x);
  /// Lets the transfers in flight progress (a test, never a wait); call between pieces of work.
  void Progress();
  /// Waits for the exchange started last: x's halo then holds the neighbours' values.
  void Finish();

  /// Bytes this rank sends per exchange (8 m per agent of its send lists).
  std::int64_t BytesSentPerExchange() const;
  /// Sum of BytesSentPerExchange over all ranks (collective).
  std::int64_t TotalBytesPerExchange() const;

 private:
  struct Requests;
  int n_, m_;
  std::vector<double> projection_;  // m x n, row-major; empty: the identity
  std::int64_t num_interior_ = 0, num_owned_ = 0;
  std::vector<std::int64_t> local_to_global_;
  std::vector<Neighbor> neighbors_;
  Graph local_graph_;
  std::vector<std::vector<double>> send_buffers_;
  std::unique_ptr<Requests> requests_;
};

}  // namespace mfdc
