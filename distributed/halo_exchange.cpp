#include "distributed/halo_exchange.h"

#include <fmt/format.h>
#include <mpi.h>

#include <algorithm>

#include "core/error.h"
#include "distributed/mpi_context.h"

namespace mfdc {

struct HaloExchange::Requests {
  std::vector<MPI_Request> pending;
};

HaloExchange::HaloExchange(const Graph& graph, const Partition& partition, int values_per_agent,
                           const Eigen::Ref<const Eigen::MatrixXd>& projection)
    : n_(values_per_agent), m_(values_per_agent), requests_(std::make_unique<Requests>()) {
  const int P = MpiContext::Size(), rank = MpiContext::Rank();
  if (partition.num_ranks() != P || partition.num_agents() != graph.num_nodes()) {
    throw InputError(fmt::format("a partition of {} agents over {} ranks for a graph of {} agents on {} ranks",
                                 partition.num_agents(), partition.num_ranks(), graph.num_nodes(), P));
  }
  if (values_per_agent < 1) throw InputError(fmt::format("{} values per agent: expected at least 1", values_per_agent));
  if (projection.size() > 0) {
    if (projection.cols() != values_per_agent) {
      throw InputError(fmt::format("a halo projection of {} x {} for agents of {} values: expected {} columns",
                                   projection.rows(), projection.cols(), values_per_agent, values_per_agent));
    }
    m_ = static_cast<int>(projection.rows());
    projection_.resize(static_cast<size_t>(projection.size()));
    for (Eigen::Index r = 0; r < projection.rows(); ++r)
      for (Eigen::Index c = 0; c < projection.cols(); ++c) projection_[static_cast<size_t>(r * projection.cols() + c)] = projection(r, c);
  }
  const std::int64_t begin = partition.Begin(rank), end = partition.End(rank), owned = end - begin;
  const auto& adj = graph.adjacency();
  const int* outer = adj.outerIndexPtr();
  const int* inner = adj.innerIndexPtr();
  const double* weight = adj.valuePtr();
  auto is_owned = [&](std::int64_t j) { return j >= begin && j < end; };

  // Boundary agents and the halo (the outside agents the owned rows list), sorted by global
  // index: with contiguous blocks that also groups them by owner rank.
  std::vector<char> boundary(static_cast<size_t>(owned), 0);
  std::vector<std::int64_t> halo;
  for (std::int64_t i = begin; i < end; ++i)
    for (int p = outer[i]; p < outer[i + 1]; ++p) {
      if (is_owned(inner[p])) continue;
      boundary[static_cast<size_t>(i - begin)] = 1;
      halo.push_back(inner[p]);
    }
  std::sort(halo.begin(), halo.end());
  halo.erase(std::unique(halo.begin(), halo.end()), halo.end());

  // Local numbering: interior, boundary, halo.
  std::vector<std::int64_t> owned_local(static_cast<size_t>(owned));
  local_to_global_.reserve(static_cast<size_t>(owned) + halo.size());
  for (int pass = 0; pass < 2; ++pass) {
    for (std::int64_t i = begin; i < end; ++i) {
      if (boundary[static_cast<size_t>(i - begin)] != pass) continue;
      owned_local[static_cast<size_t>(i - begin)] = static_cast<std::int64_t>(local_to_global_.size());
      local_to_global_.push_back(i);
    }
    if (pass == 0) num_interior_ = static_cast<std::int64_t>(local_to_global_.size());
  }
  num_owned_ = owned;
  local_to_global_.insert(local_to_global_.end(), halo.begin(), halo.end());
  auto local_of = [&](std::int64_t j) -> std::int64_t {
    if (is_owned(j)) return owned_local[static_cast<size_t>(j - begin)];
    return owned + (std::lower_bound(halo.begin(), halo.end(), j) - halo.begin());
  };

  // Requests: rank q is asked for the halo agents it owns; it answers with its send list.
  std::vector<int> ask_count(static_cast<size_t>(P), 0), give_count(static_cast<size_t>(P), 0);
  std::vector<std::int64_t> recv_begin(static_cast<size_t>(P), 0);
  for (size_t h = 0; h < halo.size(); ++h) {
    const int q = partition.RankOf(halo[h]);
    if (ask_count[static_cast<size_t>(q)]++ == 0) recv_begin[static_cast<size_t>(q)] = owned + static_cast<std::int64_t>(h);
  }
  std::vector<int> ask_offset(static_cast<size_t>(P), 0), give_offset(static_cast<size_t>(P), 0);
  std::vector<std::int64_t> given;
  if (MpiContext::Active()) {
    MPI_Alltoall(ask_count.data(), 1, MPI_INT, give_count.data(), 1, MPI_INT, MPI_COMM_WORLD);
    int total = 0;
    for (int q = 0; q < P; ++q) {
      give_offset[static_cast<size_t>(q)] = total;
      total += give_count[static_cast<size_t>(q)];
    }
    for (int q = 1; q < P; ++q) ask_offset[static_cast<size_t>(q)] = ask_offset[static_cast<size_t>(q) - 1] + ask_count[static_cast<size_t>(q) - 1];
    given.resize(static_cast<size_t>(total));
    MPI_Alltoallv(halo.data(), ask_count.data(), ask_offset.data(), MPI_INT64_T, given.data(), give_count.data(),
                  give_offset.data(), MPI_INT64_T, MPI_COMM_WORLD);
  }
  for (int q = 0; q < P; ++q) {
    if (q == rank || (ask_count[static_cast<size_t>(q)] == 0 && give_count[static_cast<size_t>(q)] == 0)) continue;
    Neighbor nb;
    nb.rank = q;
    nb.recv_begin = recv_begin[static_cast<size_t>(q)];
    nb.recv_count = ask_count[static_cast<size_t>(q)];
    for (int g = 0; g < give_count[static_cast<size_t>(q)]; ++g) {
      const std::int64_t j = given[static_cast<size_t>(give_offset[static_cast<size_t>(q)] + g)];
      if (!is_owned(j)) throw InputError(fmt::format("rank {} was asked for agent {}, which it does not own", rank, j));
      nb.send.push_back(owned_local[static_cast<size_t>(j - begin)]);
    }
    neighbors_.push_back(std::move(nb));
  }
  send_buffers_.resize(neighbors_.size());
  for (size_t q = 0; q < neighbors_.size(); ++q) send_buffers_[q].resize(neighbors_[q].send.size() * static_cast<size_t>(m_));

  // The owned rows in local numbering (a_{to,from}: local agent `to` listens to `from`).
  std::vector<Edge> edges;
  edges.reserve(static_cast<size_t>(outer[end] - outer[begin]));
  for (std::int64_t i = begin; i < end; ++i) {
    const std::int64_t li = owned_local[static_cast<size_t>(i - begin)];
    for (int p = outer[i]; p < outer[i + 1]; ++p) edges.push_back({local_of(inner[p]), li, weight[p]});
  }
  local_graph_ = Graph::FromEdges(num_local(), edges, /*directed=*/true);
}

HaloExchange::~HaloExchange() = default;

void HaloExchange::Start(double* x) {
  auto& pending = requests_->pending;
  pending.clear();
  if (!MpiContext::Active()) return;
  for (size_t q = 0; q < neighbors_.size(); ++q) {
    const Neighbor& nb = neighbors_[q];
    if (nb.recv_count > 0) {
      pending.emplace_back();
      MPI_Irecv(x + halo_offset() + (nb.recv_begin - num_owned_) * m_, static_cast<int>(nb.recv_count * m_), MPI_DOUBLE, nb.rank, 0, MPI_COMM_WORLD,
                &pending.back());
    }
  }
  for (size_t q = 0; q < neighbors_.size(); ++q) {
    const Neighbor& nb = neighbors_[q];
    if (nb.send.empty()) continue;
    double* buf = send_buffers_[q].data();
    for (size_t s = 0; s < nb.send.size(); ++s) {
      const double* xs = x + nb.send[s] * n_;
      double* out = buf + s * static_cast<size_t>(m_);
      if (projection_.empty()) {
        for (int c = 0; c < n_; ++c) out[c] = xs[c];
      } else {
        for (int r = 0; r < m_; ++r) {
          double v = 0;
          for (int c = 0; c < n_; ++c) v += projection_[static_cast<size_t>(r * n_ + c)] * xs[c];
          out[r] = v;
        }
      }
    }
    pending.emplace_back();
    MPI_Isend(buf, static_cast<int>(send_buffers_[q].size()), MPI_DOUBLE, nb.rank, 0, MPI_COMM_WORLD, &pending.back());
  }
}

void HaloExchange::Progress() {
  auto& pending = requests_->pending;
  if (pending.empty()) return;
  int done = 0;
  MPI_Testall(static_cast<int>(pending.size()), pending.data(), &done, MPI_STATUSES_IGNORE);
}

void HaloExchange::Finish() {
  auto& pending = requests_->pending;
  if (pending.empty()) return;
  MPI_Waitall(static_cast<int>(pending.size()), pending.data(), MPI_STATUSES_IGNORE);
  pending.clear();
}

std::int64_t HaloExchange::BytesSentPerExchange() const {
  std::int64_t agents = 0;
  for (const auto& nb : neighbors_) agents += static_cast<std::int64_t>(nb.send.size());
  return agents * m_ * static_cast<std::int64_t>(sizeof(double));
}

std::int64_t HaloExchange::TotalBytesPerExchange() const { return MpiContext::AllreduceSum(BytesSentPerExchange()); }

}  // namespace mfdc
