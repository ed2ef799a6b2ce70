#include "graphs/graph_spec.h"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <map>
#include <string_view>

#include "core/error.h"
#include "graphs/edge_list.h"
#include "graphs/graph_generators.h"

namespace mfdc {

namespace {

using Index = Eigen::Index;

constexpr const char* kExpected =
    "expected path, ring, star, complete, grid:RxC, er:p=P, ws:k=K,p=P, ba:m=M, hubchain:m=M,l=L or the path of an "
    "existing edge-list CSV file";

[[noreturn]] void Refuse(const std::string& spec, const std::string& what) {
  throw InputError(fmt::format("graph spec '{}': {}", spec, what));
}

Index ParseCount(const std::string& spec, std::string_view name, std::string_view text) {
  long long value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || ec != std::errc() || end != text.data() + text.size()) {
    Refuse(spec, fmt::format("{} = '{}' is not an integer", name, text));
  }
  return static_cast<Index>(value);
}

double ParseReal(const std::string& spec, std::string_view name, std::string_view text) {
  double value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || ec != std::errc() || end != text.data() + text.size()) {
    Refuse(spec, fmt::format("{} = '{}' is not a number", name, text));
  }
  return value;
}

// "k=6,p=0.1" -> {k: "6", p: "0.1"}; exactly the keys in `keys`, each once.
std::map<std::string, std::string_view> ParseParameters(const std::string& spec,
                                                        std::string_view text,
                                                        const std::vector<std::string>& keys,
                                                        const char* form) {
  std::map<std::string, std::string_view> values;
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t comma = text.find(',', start);
    if (comma == std::string_view::npos) comma = text.size();
    const std::string_view item = text.substr(start, comma - start);
    const std::size_t eq = item.find('=');
    if (eq == std::string_view::npos)
      Refuse(spec, fmt::format("malformed parameter '{}', expected {}", item, form));
    const std::string key(item.substr(0, eq));
    if (std::find(keys.begin(), keys.end(), key) == keys.end()) {
      Refuse(spec, fmt::format("unknown parameter '{}', expected {}", key, form));
    }
    if (!values.emplace(key, item.substr(eq + 1)).second) {
      Refuse(spec, fmt::format("parameter '{}' given twice, expected {}", key, form));
    }
    start = comma + 1;
  }
  for (const std::string& key : keys) {
    if (!values.count(key))
      Refuse(spec, fmt::format("missing parameter '{}', expected {}", key, form));
  }
  return values;
}

Graph Generate(const std::string& spec, Index n, std::uint64_t seed) {
  const std::size_t colon = spec.find(':');
  const std::string kind = spec.substr(0, colon);
  const std::string_view args =
      colon == std::string::npos ? std::string_view() : std::string_view(spec).substr(colon + 1);
  const bool has_args = colon != std::string::npos;
  if (kind == "path" || kind == "ring" || kind == "star" || kind == "complete") {
    if (has_args) Refuse(spec, fmt::format("'{}' takes no parameters", kind));
    if (kind == "path") return PathGraph(n);
    if (kind == "ring") return RingGraph(n);
    if (kind == "star") return StarGraph(n);
    return CompleteGraph(n);
  }
  if (kind == "grid") {
    const std::size_t x = args.find('x');
    if (x == std::string_view::npos) Refuse(spec, "expected grid:RxC, e.g. grid:10x20");
    const Index rows = ParseCount(spec, "R", args.substr(0, x));
    const Index cols = ParseCount(spec, "C", args.substr(x + 1));
    if (rows < 1 || cols < 1 || rows * cols != n) {
      Refuse(spec, fmt::format("grid:RxC needs R, C >= 1 with R * C = n = {} (R * C = {})", n,
                               rows * cols));
    }
    return GridGraph(rows, cols);
  }
  if (kind == "er") {
    const auto v = ParseParameters(spec, args, {"p"}, "er:p=P");
    return ErdosRenyiGraph(n, ParseReal(spec, "p", v.at("p")), seed);
  }
  if (kind == "ws") {
    const auto v = ParseParameters(spec, args, {"k", "p"}, "ws:k=K,p=P");
    return WattsStrogatzGraph(n, ParseCount(spec, "k", v.at("k")), ParseReal(spec, "p", v.at("p")),
                              seed);
  }
  if (kind == "ba") {
    const auto v = ParseParameters(spec, args, {"m"}, "ba:m=M");
    return BarabasiAlbertGraph(n, ParseCount(spec, "m", v.at("m")), seed);
  }
  if (kind == "hubchain") {
    const auto v = ParseParameters(spec, args, {"m", "l"}, "hubchain:m=M,l=L");
    return HubChainGraph(n, ParseCount(spec, "m", v.at("m")), ParseCount(spec, "l", v.at("l")), seed);
  }
  Refuse(spec, kExpected);
}

bool IsGenerator(const std::string& spec) {
  const std::string kind = spec.substr(0, spec.find(':'));
  for (const char* g : {"path", "ring", "star", "complete", "grid", "er", "ws", "ba", "hubchain"}) {
    if (kind == g) return true;
  }
  return false;
}

}  // namespace

Graph MakeGraph(const std::string& spec, Index num_nodes, std::uint64_t seed,
                const std::vector<std::string>& names, bool directed) {
  if (IsGenerator(spec)) {
    if (directed) {
      Refuse(spec,
             "generators build undirected graphs; give a directed graph as an edge-list CSV file");
    }
    if (!names.empty() && static_cast<Index>(names.size()) != num_nodes) {
      Refuse(spec, fmt::format("{} agent names given for n = {} agents", names.size(), num_nodes));
    }
    Graph g;
    try {
      g = Generate(spec, num_nodes, seed);
    } catch (const InputError& e) {
      const std::string what = e.what();
      if (what.rfind("graph spec '", 0) == 0) throw;
      Refuse(spec, what);
    }
    if (names.empty()) return g;
    return Graph::FromEdges(num_nodes, g.Edges(), false, names);
  }
  std::error_code ec;
  if (spec.empty() || !std::filesystem::is_regular_file(spec, ec)) Refuse(spec, kExpected);
  return ReadEdgeList(spec, num_nodes, names, directed);
}

}  // namespace mfdc
