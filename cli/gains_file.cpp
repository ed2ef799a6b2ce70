#include "cli/gains_file.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <iterator>
#include <nlohmann/json.hpp>
#include <map>
#include <unordered_map>
#include <utility>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/json_input.h"
#include "core/json_matrix.h"

namespace mfdc::cli {

namespace {

constexpr const char* kFormat = "mfdc-gains/1";
constexpr std::size_t kMaxNames = 1000;  // states, inputs, controlled states of one agent
constexpr const char* kLaw =
    "u_i = u_ff_i + K_i (sum_j a_ij ((x_j - x_ref_j) - (x_i - x_ref_i)) + a_0i (x_ref_i - x_i)) + K_I_i z_i, "
    "dz_i/dt = sum_j a_ij C (x_j - x_i) + a_0i (r - C x_i); a_ij = neighbours[j].weight, a_0i = pinning, "
    "r = reference, C selects the controlled states; a null u_ff, x_ref or K_I is zero";

std::string Quoted(const std::string& s) { return nlohmann::json(s).dump(); }

void AppendMatrix(fmt::memory_buffer* buf, const Eigen::MatrixXd& M) {
  buf->push_back('[');
  for (Eigen::Index r = 0; r < M.rows(); ++r) {
    if (r) buf->push_back(',');
    buf->push_back('[');
    for (Eigen::Index c = 0; c < M.cols(); ++c) fmt::format_to(std::back_inserter(*buf), "{}{:.17g}", c ? "," : "", M(r, c) == 0 ? 0.0 : M(r, c));
    buf->push_back(']');
  }
  buf->push_back(']');
}

void AppendVector(fmt::memory_buffer* buf, const Eigen::VectorXd& v) {
  buf->push_back('[');
  for (Eigen::Index c = 0; c < v.size(); ++c) fmt::format_to(std::back_inserter(*buf), "{}{:.17g}", c ? "," : "", v[c] == 0 ? 0.0 : v[c]);
  buf->push_back(']');
}

const nlohmann::json& Field(const nlohmann::json& j, const char* key, const std::string& where) {
  RequireObject(j, where);
  if (!j.contains(key)) throw InputError(fmt::format("{}: expected a key '{}'", where, key));
  return j.at(key);
}

Eigen::VectorXd VectorOf(const nlohmann::json& j, Eigen::Index size, const std::string& where) {
  if (!j.is_array() || static_cast<Eigen::Index>(j.size()) != size) {
    throw InputError(fmt::format("{}: expected a list of {} numbers", where, size));
  }
  Eigen::VectorXd v(size);
  for (Eigen::Index i = 0; i < size; ++i) v[i] = FiniteNumber(j[static_cast<size_t>(i)], fmt::format("{}[{}]", where, i));
  return v;
}

Eigen::MatrixXd MatrixOf(const nlohmann::json& j, Eigen::Index rows, Eigen::Index cols, const std::string& where) {
  const Eigen::MatrixXd M = MatrixFromJson(j, where);
  if (M.rows() != rows || M.cols() != cols) {
    throw InputError(fmt::format("{}: expected a {} x {} matrix, found {} x {}", where, rows, cols, M.rows(), M.cols()));
  }
  return M;
}

// Agent i's entry of "agents": its gains, feedforward, reference, neighbours and pinning.
void AppendAgentEntry(const DeployedController& c, Eigen::Index i, fmt::memory_buffer* out) {
  auto& buf = *out;
  const bool tracking = c.protocol == Protocol::kTracking;
  const size_t a = static_cast<size_t>(i);
  fmt::format_to(std::back_inserter(buf), "{}\n  {{\"name\": {}, \"index\": {}, \"K\": ", i ? "," : "", Quoted(c.names[a]), i);
  AppendMatrix(&buf, c.design.K[c.design.K.size() == 1 ? 0 : a]);
  fmt::format_to(std::back_inserter(buf), ", \"K_I\": ");
  if (c.design.integral_gain.size()) {
    AppendMatrix(&buf, Eigen::MatrixXd::Constant(1, static_cast<Eigen::Index>(c.controlled.size()), c.design.integral_gain[i]));
  } else {
    fmt::format_to(std::back_inserter(buf), "null");
  }
  fmt::format_to(std::back_inserter(buf), ", \"u_ff\": ");
  if (c.u_ff.empty()) fmt::format_to(std::back_inserter(buf), "null"); else AppendVector(&buf, c.u_ff[a]);
  fmt::format_to(std::back_inserter(buf), ", \"x_ref\": ");
  if (!c.x_ref.empty()) {
    AppendVector(&buf, c.x_ref[a]);
  } else if (tracking) {
    Eigen::VectorXd r = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(c.states.size()));
    for (int s : c.controlled) r[s] = c.reference;
    AppendVector(&buf, r);
  } else {
    fmt::format_to(std::back_inserter(buf), "null");
  }
  fmt::format_to(std::back_inserter(buf), ", \"neighbours\": [");
  bool first_neighbour = true;
  for (Graph::Adjacency::InnerIterator it(c.graph.adjacency(), i); it; ++it) {
    fmt::format_to(std::back_inserter(buf), "{}{{\"name\": {}, \"weight\": {:.17g}}}", first_neighbour ? "" : ", ",
                   Quoted(c.names[static_cast<size_t>(it.col())]), it.value());
    first_neighbour = false;
  }
  fmt::format_to(std::back_inserter(buf), "], \"pinning\": {:.17g}}}", tracking ? c.pinning[i] : 0.0);
}

}  // namespace

ProtocolOptions DeployedController::ProtocolFor() const {
  ProtocolOptions p;
  p.protocol = protocol;
  p.reference = reference;
  p.feedforward = !x_ref.empty();
  p.integral = design.integral_gain.size() > 0;
  p.leaders.clear();
  for (Eigen::Index i = 0; i < pinning.size(); ++i)
    if (pinning[i] > 0) p.leaders.push_back(i);
  return p;
}

void WriteGainsFile(const std::string& path, const DeployedController& c) {
  const Eigen::Index N = static_cast<Eigen::Index>(c.names.size());
  const bool tracking = c.protocol == Protocol::kTracking;
  std::vector<std::string> controlled;
  for (int s : c.controlled) controlled.push_back(c.states[static_cast<size_t>(s)]);
  WriteFileAtomically(path, [&](std::ostream& out) {
    fmt::memory_buffer buf;
    auto flush = [&] {
      out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
      buf.clear();
    };
    nlohmann::ordered_json head = {{"format", kFormat},
                           {"protocol", tracking ? "tracking" : "consensus"},
                           {"law", kLaw},
                           {"coupling", c.design.coupling},
                           {"design", c.design_message},
                           {"states", c.states},
                           {"inputs", c.inputs},
                           {"controlled", controlled},
                           {"reference", tracking ? nlohmann::json(c.reference) : nlohmann::json(nullptr)}};
    std::string h = head.dump(1);
    h.pop_back();  // the closing brace: the graph and the agents follow
    while (!h.empty() && (h.back() == '\n' || h.back() == ' ')) h.pop_back();
    fmt::format_to(std::back_inserter(buf), "{},\n \"graph\": {{\"nodes\": {}, \"directed\": {}, \"edges\": [", h, N,
                   c.graph.directed() ? "true" : "false");
    bool first = true;
    for (const Edge& e : c.graph.Edges()) {
      fmt::format_to(std::back_inserter(buf), "{}\n  {{\"from\": {}, \"to\": {}, \"weight\": {:.17g}}}", first ? "" : ",",
                     Quoted(c.names[static_cast<size_t>(e.from)]), Quoted(c.names[static_cast<size_t>(e.to)]), e.weight);
      first = false;
      if (buf.size() > (1 << 20)) flush();
    }
    fmt::format_to(std::back_inserter(buf), "]}},\n \"agents\": [");
    for (Eigen::Index i = 0; i < N; ++i) {
      AppendAgentEntry(c, i, &buf);
      if (buf.size() > (1 << 20)) flush();
    }
    fmt::format_to(std::back_inserter(buf), "\n ]\n}}\n");
    flush();
  });
}

DeployedController ReadGainsFile(const std::string& path, const std::vector<std::string>& names, Eigen::Index n,
                                 Eigen::Index k) {
  return GainsFromJson(ReadJsonFile(path), path, names, n, k);
}

namespace {

// The file's head: format, protocol, coupling, design, the agents' states and inputs (as the
// scenario's: n and k), the controlled states and, for tracking, the reference.
void ReadControllerHead(const nlohmann::json& j, const std::string& path, Eigen::Index n, Eigen::Index k, DeployedController* c) {
  if (!j.is_object() || !j.contains("format") || j["format"] != kFormat) {
    throw InputError(fmt::format("{}: format: expected \"{}\" (a gains file as `mfdc design` writes it)", path, kFormat));
  }
  const std::string protocol = String(Field(j, "protocol", path), path + ": protocol");
  if (protocol == "consensus") {
    c->protocol = Protocol::kConsensus;
  } else if (protocol == "tracking") {
    c->protocol = Protocol::kTracking;
  } else {
    throw InputError(fmt::format("{}: protocol: expected consensus or tracking, found '{}'", path, protocol.substr(0, 60)));
  }
  c->design.coupling = FiniteNumber(Field(j, "coupling", path), path + ": coupling");
  if (j.contains("design") && j["design"].is_string()) c->design_message = j["design"].get<std::string>();
  c->states = StringList(Field(j, "states", path), path + ": states", kMaxNames);
  c->inputs = StringList(Field(j, "inputs", path), path + ": inputs", kMaxNames);
  if (static_cast<Eigen::Index>(c->states.size()) != n || static_cast<Eigen::Index>(c->inputs.size()) != k) {
    throw InputError(fmt::format("{}: states and inputs: the controller is for agents of {} states and {} inputs, these have {} "
                                 "and {}",
                                 path, c->states.size(), c->inputs.size(), n, k));
  }
  for (const auto& s : StringList(Field(j, "controlled", path), path + ": controlled", kMaxNames)) {
    const auto it = std::find(c->states.begin(), c->states.end(), s);
    if (it == c->states.end()) throw InputError(fmt::format("{}: controlled: '{}' is not one of the states", path, s.substr(0, 60)));
    c->controlled.push_back(static_cast<int>(it - c->states.begin()));
  }
  if (c->protocol == Protocol::kTracking) c->reference = FiniteNumber(Field(j, "reference", path), path + ": reference");
}

// The entries of "agents", one at a time: each one's gains (K; K_I and u_ff, x_ref null for all
// agents or for none, as the first entry sets them), pinning and neighbours (edges into it).
struct AgentReader {
  const std::string& path;
  const std::unordered_map<std::string, Eigen::Index>& index;
  Eigen::Index n, k;
  bool integral = false, feedforward = false;
  std::vector<char> seen;

  // The agent that `entry`'s "name" names, which must be one of the scenario's.
  Eigen::Index AgentNamed(const nlohmann::json& entry, const std::string& where) const {
    const std::string name = String(Field(entry, "name", where), where + ".name");
    const auto it = index.find(name);
    if (it == index.end()) throw InputError(fmt::format("{}.name: '{}' is not an agent of the scenario", where, name.substr(0, 60)));
    return it->second;
  }

  void Read(const nlohmann::json& ja, size_t a, DeployedController* c, std::vector<Edge>* edges) {
    const std::string where = fmt::format("{}: agents[{}]", path, a);
    const Eigen::Index i = AgentNamed(ja, where);
    if (seen[static_cast<size_t>(i)]) {
      throw InputError(fmt::format("{}.name: agent '{}' appears twice", where, c->names[static_cast<size_t>(i)].substr(0, 60)));
    }
    seen[static_cast<size_t>(i)] = 1;
    c->design.K[static_cast<size_t>(i)] = MatrixOf(Field(ja, "K", where), k, n, where + ".K");
    const auto& kI = Field(ja, "K_I", where);
    const auto& uff = Field(ja, "u_ff", where);
    if (a == 0) {
      integral = !kI.is_null();
      feedforward = !uff.is_null();
      if (integral) c->design.integral_gain.resize(static_cast<Eigen::Index>(seen.size()));
      if (feedforward) {
        c->x_ref.resize(seen.size());
        c->u_ff.resize(seen.size());
      }
    }
    if (integral != !kI.is_null() || feedforward != !uff.is_null()) {
      throw InputError(fmt::format("{}: K_I and u_ff are null for every agent or for none", where));
    }
    if (integral) {
      if (k != 1 || c->controlled.empty()) throw InputError(fmt::format("{}.K_I: integral action takes one input", where));
      const Eigen::MatrixXd KI = MatrixOf(kI, 1, static_cast<Eigen::Index>(c->controlled.size()), where + ".K_I");
      if ((KI.array() != KI(0, 0)).any()) throw InputError(fmt::format("{}.K_I: expected one gain for every controlled state", where));
      c->design.integral_gain[i] = KI(0, 0);
    }
    if (feedforward) {
      c->u_ff[static_cast<size_t>(i)] = VectorOf(uff, k, where + ".u_ff");
      c->x_ref[static_cast<size_t>(i)] = VectorOf(Field(ja, "x_ref", where), n, where + ".x_ref");
    }
    if (c->protocol == Protocol::kTracking) {
      c->pinning[i] = FiniteNumber(Field(ja, "pinning", where), where + ".pinning");
      if (c->pinning[i] < 0) throw InputError(fmt::format("{}.pinning: expected a number >= 0", where));
    }
    const auto& neighbours = Field(ja, "neighbours", where);
    if (!neighbours.is_array()) throw InputError(fmt::format("{}.neighbours: expected a list", where));
    for (size_t p = 0; p < neighbours.size(); ++p) {
      const std::string nw = fmt::format("{}.neighbours[{}]", where, p);
      const Eigen::Index from = AgentNamed(neighbours[p], nw);
      edges->push_back(Edge{from, i, FiniteNumber(Field(neighbours[p], "weight", nw), nw + ".weight")});
    }
  }
};

// Each undirected edge is listed by both of its ends, with one weight: keep one, check both.
std::vector<Edge> UndirectedEdgesOnce(const std::vector<Edge>& edges, const std::vector<std::string>& names, const std::string& path) {
  std::map<std::pair<Eigen::Index, Eigen::Index>, double> half;
  std::vector<Edge> once;
  for (const Edge& e : edges) {
    const auto key = std::minmax(e.from, e.to);
    const auto it = half.find(key);
    if (it == half.end()) {
      half.emplace(key, e.weight);
      continue;
    }
    if (it->second != e.weight) {
      throw InputError(fmt::format("{}: agents '{}' and '{}' list each other with the weights {} and {}; an undirected graph "
                                   "has one",
                                   path, names[static_cast<size_t>(key.first)], names[static_cast<size_t>(key.second)],
                                   it->second, e.weight));
    }
    once.push_back(Edge{key.first, key.second, e.weight});
    half.erase(it);
  }
  if (!half.empty()) {
    const auto& [key, w] = *half.begin();
    throw InputError(fmt::format("{}: of agents '{}' and '{}' only one lists the other as a neighbour, in an undirected graph",
                                 path, names[static_cast<size_t>(key.first)], names[static_cast<size_t>(key.second)]));
  }
  return once;
}

}  // namespace

DeployedController GainsFromJson(const nlohmann::json& j, const std::string& path, const std::vector<std::string>& names,
                                 Eigen::Index n, Eigen::Index k) {
  DeployedController c;
  ReadControllerHead(j, path, n, k, &c);
  const Eigen::Index N = static_cast<Eigen::Index>(names.size());
  std::unordered_map<std::string, Eigen::Index> index;
  for (Eigen::Index i = 0; i < N; ++i) index[names[static_cast<size_t>(i)]] = i;
  const auto& agents = Field(j, "agents", path);
  if (!agents.is_array() || static_cast<Eigen::Index>(agents.size()) != N) {
    throw InputError(fmt::format("{}: agents: expected the {} agents of the scenario, found {}", path, N,
                                 agents.is_array() ? fmt::format("{}", agents.size()) : std::string("no list")));
  }
  c.names = names;
  c.design.K.assign(static_cast<size_t>(N), Eigen::MatrixXd());
  c.pinning = Eigen::VectorXd::Zero(N);
  std::vector<Edge> edges;
  AgentReader reader{path, index, n, k, false, false, std::vector<char>(static_cast<size_t>(N), 0)};
  for (size_t a = 0; a < agents.size(); ++a) reader.Read(agents[a], a, &c, &edges);
  const auto& directed_flag = Field(Field(j, "graph", path), "directed", path + ": graph");
  if (!directed_flag.is_boolean()) throw InputError(fmt::format("{}: graph.directed: expected true or false, found {}", path, Found(directed_flag)));
  const bool directed = directed_flag.get<bool>();
  if (!directed) edges = UndirectedEdgesOnce(edges, names, path);
  c.graph = Graph::FromEdges(N, edges, directed, names,
                             [&](std::size_t e) { return fmt::format("{}: the neighbours of agent '{}'", path, names[static_cast<size_t>(edges[e].to)]); });
  return c;
}

}  // namespace mfdc::cli
