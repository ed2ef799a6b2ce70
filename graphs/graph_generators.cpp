#include "graphs/graph_generators.h"

#include <fmt/format.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <random>
#include <vector>

#include "core/error.h"

namespace mfdc {

namespace {

using Index = Eigen::Index;

// Uniform double in [0, 1) from the top 53 bits.
double UniformUnit(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Uniform integer in [0, bound), bound >= 1, without modulo bias (rejects the short last block).
Index UniformBelow(std::mt19937_64& rng, Index bound) {
  const std::uint64_t b = static_cast<std::uint64_t>(bound);
  const std::uint64_t threshold = (0 - b) % b;  // 2^64 mod b
  std::uint64_t x;
  do {
    x = rng();
  } while (x < threshold);
  return static_cast<Index>(x % b);
}

void RequireNodes(const char* generator, Index n, Index minimum) {
  if (n < minimum) {
    throw InputError(fmt::format("{} graph needs n >= {} agents (n = {})", generator, minimum, n));
  }
}

void RequireProbability(const char* generator, double p) {
  if (!(p >= 0 && p <= 1)) {
    throw InputError(fmt::format("{} graph: p = {} must be a probability in [0, 1]", generator, p));
  }
}

Graph Build(Index n, const std::vector<Edge>& edges) { return Graph::FromEdges(n, edges, false); }

// Set of undirected edges {u, v}, insert-only, by open addressing with linear probing (kept at
// most half full by doubling); the rewiring loop of Watts-Strogatz does millions of membership
// tests, which a node-based std::unordered_set makes several times slower.
class EdgeSet {
 public:
  explicit EdgeSet(std::size_t expected) {
    std::size_t capacity = 16;
    while (capacity < 2 * expected + 16) capacity *= 2;
    slots_.assign(capacity, kEmpty);
  }

  bool Contains(Index u, Index v) const { return slots_[Find(Key(u, v))] != kEmpty; }

  void Insert(Index u, Index v) {
    const std::uint64_t key = Key(u, v);
    std::size_t i = Find(key);
    if (slots_[i] == key) return;
    if (2 * (size_ + 1) > slots_.size()) {
      std::vector<std::uint64_t> old(2 * slots_.size(), kEmpty);
      old.swap(slots_);
      for (std::uint64_t k : old)
        if (k != kEmpty) slots_[Find(k)] = k;
      i = Find(key);
    }
    slots_[i] = key;
    ++size_;
  }

 private:
  static constexpr std::uint64_t kEmpty = ~std::uint64_t{0};

  static std::uint64_t Key(Index u, Index v) {
    if (u > v) std::swap(u, v);
    return (static_cast<std::uint64_t>(u) << 32) | static_cast<std::uint64_t>(v);
  }
  // splitmix64 finalizer: spreads the structured keys of a lattice over the table.
  static std::size_t Hash(std::uint64_t x) {
    x ^= x >> 30;
    x *= 0xbf58476d1ce4e5b9ULL;
    x ^= x >> 27;
    x *= 0x94d049bb133111ebULL;
    x ^= x >> 31;
    return static_cast<std::size_t>(x);
  }
  // The slot holding key, or the empty slot where it would go.
  std::size_t Find(std::uint64_t key) const {
    const std::size_t mask = slots_.size() - 1;
    std::size_t i = Hash(key) & mask;
    while (slots_[i] != key && slots_[i] != kEmpty) i = (i + 1) & mask;
    return i;
  }

  std::vector<std::uint64_t> slots_;
  std::size_t size_ = 0;
};

}  // namespace

Graph PathGraph(Index n) {
  RequireNodes("path", n, 1);
  std::vector<Edge> edges;
  edges.reserve(static_cast<std::size_t>(n - 1));
  for (Index i = 0; i + 1 < n; ++i) edges.push_back({i, i + 1, 1.0});
  return Build(n, edges);
}

Graph RingGraph(Index n) {
  RequireNodes("ring", n, 3);
  std::vector<Edge> edges;
  edges.reserve(static_cast<std::size_t>(n));
  for (Index i = 0; i < n; ++i) edges.push_back({i, (i + 1) % n, 1.0});
  return Build(n, edges);
}

Graph StarGraph(Index n) {
  RequireNodes("star", n, 2);
  std::vector<Edge> edges;
  edges.reserve(static_cast<std::size_t>(n - 1));
  for (Index i = 1; i < n; ++i) edges.push_back({0, i, 1.0});
  return Build(n, edges);
}

Graph CompleteGraph(Index n) {
  RequireNodes("complete", n, 2);
  constexpr Index kMaxNodes = 46341;  // n (n - 1) adjacency entries must fit in 2^31 - 1
  if (n > kMaxNodes) {
    throw InputError(
        fmt::format("complete graph on n = {} agents has too many edges (n <= {})", n, kMaxNodes));
  }
  std::vector<Edge> edges;
  edges.reserve(static_cast<std::size_t>(n * (n - 1) / 2));
  for (Index i = 0; i < n; ++i) {
    for (Index j = i + 1; j < n; ++j) edges.push_back({i, j, 1.0});
  }
  return Build(n, edges);
}

Graph GridGraph(Index rows, Index cols) {
  if (rows < 1 || cols < 1) {
    throw InputError(
        fmt::format("grid graph needs rows >= 1 and cols >= 1 (rows = {}, cols = {})", rows, cols));
  }
  std::vector<Edge> edges;
  edges.reserve(static_cast<std::size_t>(2 * rows * cols));
  for (Index r = 0; r < rows; ++r) {
    for (Index c = 0; c < cols; ++c) {
      const Index v = r * cols + c;
      if (c + 1 < cols) edges.push_back({v, v + 1, 1.0});
      if (r + 1 < rows) edges.push_back({v, v + cols, 1.0});
    }
  }
  return Build(rows * cols, edges);
}

Graph ErdosRenyiGraph(Index n, double p, std::uint64_t seed) {
  RequireNodes("Erdos-Renyi", n, 1);
  RequireProbability("Erdos-Renyi", p);
  const double pairs = 0.5 * static_cast<double>(n) * static_cast<double>(n - 1);
  if (p * pairs > 0.45 * INT_MAX) {
    throw InputError(
        fmt::format("Erdos-Renyi graph with n = {}, p = {} expects {:.3g} edges, more than the "
                    "{:.3g} supported",
                    n, p, p * pairs, 0.45 * INT_MAX));
  }
  std::vector<Edge> edges;
  edges.reserve(static_cast<std::size_t>(p * pairs + 4 * std::sqrt(p * pairs) + 16));
  if (p == 0 || n < 2) return Build(n, edges);
  std::mt19937_64 rng(seed);
  // Pairs (v, w), w < v, in row order; the gap to the next edge is geometric with parameter p.
  const double log_q = std::log1p(-p);  // -inf for p = 1: every gap is 0
  const double max_gap = pairs + 1;
  Index v = 1, w = -1;
  while (v < n) {
    const double gap = p == 1 ? 0.0 : std::floor(std::log1p(-UniformUnit(rng)) / log_q);
    w += 1 + static_cast<Index>(std::min(gap, max_gap));
    while (w >= v && v < n) {
      w -= v;
      ++v;
    }
    if (v < n) edges.push_back({w, v, 1.0});
  }
  return Build(n, edges);
}

Graph WattsStrogatzGraph(Index n, Index k, double p, std::uint64_t seed) {
  RequireNodes("Watts-Strogatz", n, 3);
  RequireProbability("Watts-Strogatz", p);
  if (k < 2 || k % 2 != 0 || k >= n) {
    throw InputError(
        fmt::format("Watts-Strogatz graph: k = {} must be even with 2 <= k < n = {}", k, n));
  }
  if (n > INT_MAX) {
    throw InputError(
        fmt::format("Watts-Strogatz graph: n = {} exceeds the supported {}", n, INT_MAX));
  }
  const Index half = k / 2;
  const std::size_t num_edges = static_cast<std::size_t>(n * half);
  // Slot (d, u) holds the current partner of u in lattice edge (u, u + d); rewiring changes only
  // that slot, so the edge count stays n k / 2.
  std::vector<Index> partner(num_edges);
  std::vector<Index> degree(static_cast<std::size_t>(n), k);
  for (Index d = 1; d <= half; ++d) {
    for (Index u = 0; u < n; ++u) partner[static_cast<std::size_t>((d - 1) * n + u)] = (u + d) % n;
  }
  if (p > 0) {
    // Each slot is visited once, so it loses its lattice partner at most once: an edge {a, b} is
    // present if it is a lattice edge whose slot still holds it, or one of the rewired edges. Only
    // those (about p n k / 2) need a set, not all n k / 2, whose insertions each miss the cache
    // (a large share of the generator's time: bench WattsStrogatzGenerate).
    EdgeSet rewired(static_cast<std::size_t>(p * static_cast<double>(num_edges)) + 16);
    auto lattice_slot_holds = [&](Index a, Index b) {  // slot (d, a) with b = a + d (mod n) holds b
      const Index d = (b - a + n) % n;
      return d >= 1 && d <= half && partner[static_cast<std::size_t>((d - 1) * n + a)] == b;
    };
    auto present = [&](Index a, Index b) {
      return lattice_slot_holds(a, b) || lattice_slot_holds(b, a) || rewired.Contains(a, b);
    };
    std::mt19937_64 rng(seed);
    for (Index d = 1; d <= half; ++d) {
      for (Index u = 0; u < n; ++u) {
        if (!(UniformUnit(rng) < p)) continue;
        if (degree[u] >= n - 1) continue;  // joined to everyone: nowhere to rewire to
        Index w;
        do {
          w = UniformBelow(rng, n);
        } while (w == u || present(u, w));
        Index& v = partner[static_cast<std::size_t>((d - 1) * n + u)];
        rewired.Insert(u, w);
        --degree[v];
        ++degree[w];
        v = w;
      }
    }
  }
  std::vector<Edge> edges;
  edges.reserve(num_edges);
  for (std::size_t s = 0; s < num_edges; ++s)
    edges.push_back({static_cast<Index>(s % n), partner[s], 1.0});
  return Build(n, edges);
}

Graph BarabasiAlbertGraph(Index n, Index m, std::uint64_t seed) {
  RequireNodes("Barabasi-Albert", n, 2);
  if (m < 1 || m >= n) {
    throw InputError(
        fmt::format("Barabasi-Albert graph: m = {} must satisfy 1 <= m < n = {}", m, n));
  }
  const double expected = 0.5 * static_cast<double>(m) * static_cast<double>(m + 1) +
                          static_cast<double>(n - m - 1) * static_cast<double>(m);
  if (expected > 0.45 * INT_MAX) {
    throw InputError(
        fmt::format("Barabasi-Albert graph with n = {}, m = {} has {:.3g} edges, more than the "
                    "{:.3g} supported",
                    n, m, expected, 0.45 * INT_MAX));
  }
  std::vector<Edge> edges;
  edges.reserve(static_cast<std::size_t>(expected));
  // Every edge end appears once in `ends`, so a uniform pick from it is a degree-weighted pick.
  std::vector<Index> ends;
  ends.reserve(static_cast<std::size_t>(2 * expected));
  for (Index i = 0; i <= m; ++i) {
    for (Index j = i + 1; j <= m; ++j) {
      edges.push_back({i, j, 1.0});
      ends.push_back(i);
      ends.push_back(j);
    }
  }
  std::mt19937_64 rng(seed);
  std::vector<Index> targets;
  targets.reserve(static_cast<std::size_t>(m));
  for (Index v = m + 1; v < n; ++v) {
    targets.clear();
    const Index pool = static_cast<Index>(ends.size());  // ends of earlier agents only
    while (static_cast<Index>(targets.size()) < m) {
      const Index t = ends[static_cast<std::size_t>(UniformBelow(rng, pool))];
      if (std::find(targets.begin(), targets.end(), t) == targets.end()) targets.push_back(t);
    }
    for (Index t : targets) {
      edges.push_back({t, v, 1.0});
      ends.push_back(t);
      ends.push_back(v);
    }
  }
  return Build(n, edges);
}

Graph HubChainGraph(Index n, Index m, Index chain_length, std::uint64_t seed) {
  if (chain_length < 1) {
    throw InputError(fmt::format("hub-and-chain graph: chain length L = {} must be at least 1", chain_length));
  }
  const Index chains = n / (2 * chain_length);
  const Index core = n - chains * chain_length;
  if (core < m + 1 || core < 2) {
    throw InputError(fmt::format("hub-and-chain graph: n = {} leaves a core of {} agents for m = {} (needs m + 1)", n, core, m));
  }
  std::vector<Edge> edges = BarabasiAlbertGraph(core, m, seed).Edges();
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ULL);
  for (Index k = 0; k < chains; ++k) {
    const Index first = core + k * chain_length, last = first + chain_length - 1;
    for (Index v = first; v < last; ++v) edges.push_back({v, v + 1, 1.0});
    const Index a = UniformBelow(rng, core);
    Index b = UniformBelow(rng, core - 1);
    if (b >= a) ++b;
    edges.push_back({a, first, 1.0});
    edges.push_back({b, last, 1.0});
  }
  return Graph::FromEdges(n, edges, false);
}

}  // namespace mfdc
