#include "graphs/edge_list.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <map>
#include <unordered_map>
#include <utility>

#include "core/atomic_file.h"
#include "core/echo.h"
#include "core/error.h"

namespace mfdc {

namespace {

using Index = Eigen::Index;

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> SplitFields(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(
        Trim(line.substr(start, comma == std::string_view::npos ? comma : comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return fields;
}

bool EqualsIgnoringCase(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

bool IsHeader(const std::vector<std::string_view>& fields) {
  return (fields.size() == 2 || fields.size() == 3) && EqualsIgnoringCase(fields[0], "from") &&
         EqualsIgnoringCase(fields[1], "to") &&
         (fields.size() == 2 || EqualsIgnoringCase(fields[2], "weight"));
}

class NodeResolver {
 public:
  NodeResolver(Index num_nodes, const std::vector<std::string>& names)
      : num_nodes_(num_nodes), names_(names) {
    by_name_.reserve(names.size());
    for (std::size_t i = 0; i < names.size(); ++i)
      by_name_.emplace(names[i], static_cast<Index>(i));
  }

  /// The node a token denotes, or -1.
  Index Resolve(std::string_view token) const {
    if (!by_name_.empty()) {
      const auto it = by_name_.find(std::string(token));
      if (it != by_name_.end()) return it->second;
    }
    if (token.empty() ||
        !std::all_of(token.begin(), token.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      return -1;
    }
    std::int64_t id = -1;
    const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), id);
    if (ec != std::errc() || end != token.data() + token.size() || id >= num_nodes_) return -1;
    return static_cast<Index>(id);
  }

  std::string Expected() const {
    std::string text = fmt::format("expected an id in 0..{}", num_nodes_ - 1);
    if (names_.empty()) return text;
    constexpr std::size_t kShown = 8;
    text += " or a name (";
    for (std::size_t i = 0; i < std::min(kShown, names_.size()); ++i) {
      text += (i ? ", " : "") + names_[i];
    }
    if (names_.size() > kShown) text += fmt::format(", ... {} more", names_.size() - kShown);
    return text + ")";
  }

 private:
  Index num_nodes_;
  const std::vector<std::string>& names_;
  std::unordered_map<std::string, Index> by_name_;
};

}  // namespace

Graph ParseEdgeList(std::string_view text, const std::string& path, Index num_nodes,
                    const std::vector<std::string>& names, bool directed) {
  if (num_nodes < 1) {
    throw InputError(
        fmt::format("{}: a graph needs at least one node (num_nodes = {})", path, num_nodes));
  }
  if (!names.empty() && static_cast<Index>(names.size()) != num_nodes) {
    throw InputError(
        fmt::format("{}: {} agent names given for {} agents", path, names.size(), num_nodes));
  }
  const NodeResolver resolver(num_nodes, names);
  std::vector<Edge> edges;
  std::vector<std::size_t> lines;  // line of each edge, for messages
  std::size_t line_number = 0;
  bool seen_content = false;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t eol = text.find('\n', pos);
    if (eol == std::string_view::npos) eol = text.size();
    const std::string_view line = Trim(text.substr(pos, eol - pos));
    pos = eol + 1;
    ++line_number;
    // A comment line "# directed" before the first edge makes the file a directed graph.
    if (edges.empty() && line.size() > 1 && line.front() == '#' && Trim(line.substr(1)) == "directed") directed = true;
    if (line.empty() || line.front() == '#') continue;
    const std::vector<std::string_view> fields = SplitFields(line);
    const bool first_content = !seen_content;
    seen_content = true;
    if (first_content && IsHeader(fields)) continue;
    const std::string where = fmt::format("{}:{}", path, line_number);
    if (fields.size() != 2 && fields.size() != 3) {
      throw InputError(
          fmt::format("{}: malformed line '{}': expected from,to[,weight] ({} fields found)", where,
                      Echo(line), fields.size()));
    }
    for (std::string_view f : fields) {
      if (f.empty()) {
        throw InputError(fmt::format(
            "{}: malformed line '{}': empty field, expected from,to[,weight]", where, Echo(line)));
      }
    }
    Edge edge;
    const std::string_view ends[2] = {fields[0], fields[1]};
    Index ids[2];
    for (int k = 0; k < 2; ++k) {
      ids[k] = resolver.Resolve(ends[k]);
      if (ids[k] < 0) {
        throw InputError(
            fmt::format("{}: unknown node '{}': {}", where, Echo(ends[k]), resolver.Expected()));
      }
    }
    edge.from = ids[0];
    edge.to = ids[1];
    if (fields.size() == 3) {
      const std::string_view w = fields[2];
      const auto [end, ec] = std::from_chars(w.data(), w.data() + w.size(), edge.weight);
      if (ec != std::errc() || end != w.data() + w.size()) {
        throw InputError(
            fmt::format("{}: malformed line '{}': weight '{}' is not a number", where, Echo(line), Echo(w)));
      }
      if (!std::isfinite(edge.weight) || !(edge.weight > 0)) {
        throw InputError(fmt::format("{}: weight {} must be finite and > 0", where, Echo(w)));
      }
    }
    edges.push_back(edge);
    lines.push_back(line_number);
  }
  if (!directed) {
    // An undirected edge may be listed both ways, with one weight (as writers of adjacencies do):
    // the second listing is the same edge.
    std::map<std::pair<Index, Index>, std::size_t> first;  // {min, max} -> index into edges
    std::vector<Edge> once;
    std::vector<std::size_t> once_lines;
    for (std::size_t k = 0; k < edges.size(); ++k) {
      const auto key = std::minmax(edges[k].from, edges[k].to);
      const auto [it, inserted] = first.emplace(key, k);
      if (!inserted && edges[it->second].from == edges[k].to && edges[it->second].to == edges[k].from) {
        if (edges[it->second].weight != edges[k].weight) {
          throw InputError(fmt::format("{}:{}: edge {} - {} listed both ways with the weights {} and {} (line {}); an undirected "
                                       "graph has one weight: start the file with the line '# directed' to read it as directed",
                                       path, lines[k], edges[k].from, edges[k].to, edges[it->second].weight, edges[k].weight,
                                       lines[it->second]));
        }
        continue;
      }
      once.push_back(edges[k]);
      once_lines.push_back(lines[k]);
    }
    edges = std::move(once);
    lines = std::move(once_lines);
  }
  return Graph::FromEdges(num_nodes, edges, directed, names,
                          [&](std::size_t k) { return fmt::format("{}:{}", path, lines[k]); });
}

Graph ReadEdgeList(const std::string& path, Index num_nodes, const std::vector<std::string>& names,
                   bool directed) {
  const std::string text = ReadWholeFile(path);
  return ParseEdgeList(text, path, num_nodes, names, directed);
}

}  // namespace mfdc
