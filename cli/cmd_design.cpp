// mfdc design: a distributed controller from identified models alone (no true dynamics anywhere):
// the models of a folder, a graph and a protocol in; gains.json (the controller, cli/gains_file.h)
// and design.json (its certificate and predictions) out.
#include <fmt/format.h>

#include <Eigen/SparseLU>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>

#include "cli/commands.h"
#include "cli/control_run.h"
#include "cli/gains_file.h"
#include "cli/options.h"
#include "core/atomic_file.h"
#include "core/error.h"
#include "core/parallel_for.h"
#include "core/sparse_model.h"
#include "core/echo.h"
#include "graphs/graph_spec.h"
#include "graphs/laplacian_spectrum.h"
#include "graphs/robust_certificate.h"

namespace mfdc::cli {

namespace {

namespace fs = std::filesystem;

// Natural order: digit runs compare as numbers, so agent2 comes before agent10.
bool NaturalLess(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) && std::isdigit(static_cast<unsigned char>(b[j]))) {
      size_t ie = i, je = j;
      while (ie < a.size() && std::isdigit(static_cast<unsigned char>(a[ie]))) ++ie;
      while (je < b.size() && std::isdigit(static_cast<unsigned char>(b[je]))) ++je;
      const std::string da = a.substr(i, ie - i), db = b.substr(j, je - j);
      const size_t za = da.find_first_not_of('0'), zb = db.find_first_not_of('0');
      const std::string na = za == std::string::npos ? "" : da.substr(za), nb = zb == std::string::npos ? "" : db.substr(zb);
      if (na.size() != nb.size()) return na.size() < nb.size();
      if (na != nb) return na < nb;
      i = ie;
      j = je;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

// A model file and its stem, the agent's name.
struct ModelFile {
  std::string name;
  fs::path path;
};

// The model files of a folder (every *.json but the design's own outputs), in natural order of
// their names.
std::vector<ModelFile> ModelFiles(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError(fmt::format("--models {}: not a folder", dir));
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const fs::path p = entry.path();
    if (!entry.is_regular_file() || p.extension() != ".json") continue;
    if (p.filename() == "gains.json" || p.filename() == "design.json") continue;
    files.push_back(p);
  }
  if (ec) throw InputError(fmt::format("--models {}: cannot list the folder ({})", dir, ec.message()));
  if (files.empty()) throw InputError(fmt::format("--models {}: no model files (<agent>.json, as identify and batch write them)", dir));
  // Stems taken once: taken in the comparisons, they cost more than the sort at 10^6 files.
  std::vector<ModelFile> named;
  named.reserve(files.size());
  for (auto& f : files) named.push_back({f.stem().string(), std::move(f)});
  std::sort(named.begin(), named.end(), [](const ModelFile& a, const ModelFile& b) { return NaturalLess(a.name, b.name); });
  return named;
}

// The Jacobian of a model's right-hand side at (x, u), by central differences (exact up to
// rounding for the linear and quadratic terms a library holds; steps scaled to the point).
LinearAgent Linearization(const SparseModel& m, const Eigen::VectorXd& x, const Eigen::VectorXd& u) {
  const Eigen::Index n = x.size(), k = u.size();
  LinearAgent a{Eigen::MatrixXd(n, n), Eigen::MatrixXd(n, k)};
  Eigen::VectorXd xp = x, up = u, fp(n), fm(n);
  for (Eigen::Index c = 0; c < n + k; ++c) {
    double& v = c < n ? xp[c] : up[c - n];
    const double v0 = v, h = 1e-5 * std::max(1.0, std::abs(v0));
    v = v0 + h;
    m.Evaluate(xp.data(), up.data(), fp.data());
    v = v0 - h;
    m.Evaluate(xp.data(), up.data(), fm.data());
    v = v0;
    (c < n ? a.A.col(c) : a.B.col(c - n)) = (fp - fm) / (2 * h);
  }
  return a;
}

struct DesignArgs {
  std::string models, graph = "ring", protocol = "consensus", design = "riccati", leader = "0", out;
  double reference = 1.0, coupling_factor = 1.0, integral_weight = 0, confidence = 3;
  bool feedforward = false, integral = false, common_gain = false;
  std::uint64_t seed = 1;
};

// Tracking offsets are predicted (a sparse solve on the closed loop) up to this many agents.
constexpr Eigen::Index kMaxOffsetAgents = 20000;

struct LoadedModels {
  std::vector<std::string> names;
  std::vector<SparseModel> models;
};

LoadedModels LoadModels(const std::string& dir) {
  std::vector<ModelFile> files = ModelFiles(dir);
  LoadedModels l;
  l.models.resize(files.size());
  l.names.reserve(files.size());
  for (auto& f : files) l.names.push_back(std::move(f.name));  // the paths stay for the messages
  parallel_for_rethrowing(0, static_cast<std::int64_t>(files.size()), [&](std::int64_t i) {
    SparseModel m = SparseModel::Load(files[static_cast<size_t>(i)].path.string());
    if (m.kind() != SparseModel::Kind::kDynamics) {
      throw InputError(fmt::format("{}: a feedback law, not a dynamics model", files[static_cast<size_t>(i)].path.string()));
    }
    l.models[static_cast<size_t>(i)] = std::move(m);
  }, /*dynamic=*/true);
  const SparseModel& first = l.models[0];
  for (size_t i = 0; i < files.size(); ++i) {
    const SparseModel& m = l.models[i];
    if (m.inputs().empty()) {
      throw InputError(fmt::format("{}: the model has no input: a controller cannot act on agent '{}'", files[i].path.string(), l.names[i]));
    }
    if (m.states().size() != first.states().size() || m.inputs().size() != first.inputs().size()) {
      throw InputError(fmt::format("{}: {} states and {} inputs, but {} has {} and {}: the protocol needs agents of one shape",
                                   files[i].path.string(), m.states().size(), m.inputs().size(), files[0].path.string(),
                                   first.states().size(), first.inputs().size()));
    }
  }
  return l;
}

// The standard errors of a model's linear coefficients (fit.standard_errors, as identification
// writes them) as S_A, S_B; false when the model has none.
bool LinearStandardErrors(const SparseModel& m, AgentUncertainty* u) {
  const Eigen::Index n = static_cast<Eigen::Index>(m.states().size()), k = static_cast<Eigen::Index>(m.inputs().size());
  u->A = Eigen::MatrixXd::Zero(n, n);
  u->B = Eigen::MatrixXd::Zero(n, k);
  const auto it = m.fit.find("standard_errors");
  if (it == m.fit.end() || !it->is_object()) return false;
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto row = it->find(m.states()[static_cast<size_t>(i)]);
    if (row == it->end() || !row->is_object()) continue;
    for (const auto& [term, value] : row->items()) {
      if (!value.is_number() || !(value.get<double>() >= 0) || !std::isfinite(value.get<double>())) return false;
      const auto s = std::find(m.states().begin(), m.states().end(), term);
      const auto in = std::find(m.inputs().begin(), m.inputs().end(), term);
      if (s != m.states().end()) u->A(i, s - m.states().begin()) = value.get<double>();
      if (in != m.inputs().end()) u->B(i, in - m.inputs().begin()) = value.get<double>();
    }
  }
  return true;
}

Eigen::Index LeaderIndex(const std::string& leader, const std::vector<std::string>& names) {
  const auto it = std::find(names.begin(), names.end(), leader);
  if (it != names.end()) return it - names.begin();
  char* end = nullptr;
  const long long i = std::strtoll(leader.c_str(), &end, 10);
  if (!leader.empty() && end != nullptr && *end == '\0' && i >= 0 && i < static_cast<long long>(names.size())) return i;
  throw InputError(fmt::format("--leader {}: not an agent (expected one of the model names, or an index in 0..{})",
                               leader.substr(0, 60), names.size() - 1));
}

// The tracking loop's steady state on the design models, dx/dt = A_cl x + b = 0, and each agent's
// offset max_c |C x_i - r| there (the proportional protocol's predicted steady error).
Eigen::VectorXd PredictedOffsets(const Eigen::SparseMatrix<double>& A_cl, const DeployedController& c,
                                 const std::vector<LinearAgent>& agents) {
  const Eigen::Index N = static_cast<Eigen::Index>(agents.size()), n = agents[0].A.rows();
  const Eigen::Index s = A_cl.rows() / N;  // n, or n + q with integral action
  const Eigen::VectorXd degree = c.graph.InDegrees() + c.pinning;
  // x_ref_i: the feedforward steady states, else C^T r for every agent.
  Eigen::VectorXd common_ref = Eigen::VectorXd::Zero(n);
  for (int v : c.controlled) common_ref[v] = c.reference;
  auto ref = [&](Eigen::Index j) -> const Eigen::VectorXd& { return c.x_ref.empty() ? common_ref : c.x_ref[static_cast<size_t>(j)]; };
  Eigen::VectorXd b = Eigen::VectorXd::Zero(A_cl.rows());
  const auto& adj = c.graph.adjacency();
  for (Eigen::Index i = 0; i < N; ++i) {
    const size_t a = static_cast<size_t>(i);
    // The law's constant part: K_i (d_i x_ref_i - sum_j a_ij x_ref_j) + u_ff_i.
    Eigen::VectorXd e = degree[i] * ref(i);
    for (Graph::Adjacency::InnerIterator it(adj, i); it; ++it) e -= it.value() * ref(it.col());
    Eigen::VectorXd u = c.design.K[a] * e;
    if (!c.u_ff.empty()) u += c.u_ff[a];
    b.segment(i * s, n) = agents[a].B * u;
    for (Eigen::Index q = n; q < s; ++q) b[i * s + q] = c.pinning[i] * c.reference;
  }
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu;
  lu.compute(A_cl);
  if (lu.info() != Eigen::Success) return Eigen::VectorXd::Constant(N, std::numeric_limits<double>::quiet_NaN());
  const Eigen::VectorXd x = lu.solve(-b);
  Eigen::VectorXd offsets(N);
  for (Eigen::Index i = 0; i < N; ++i) {
    double e = 0;
    for (int v : c.controlled) e = std::max(e, std::abs(x[i * s + v] - c.reference));
    offsets[i] = e;
  }
  return offsets;
}

// The design's settings from the command line, checked before any model is read.
struct DesignSettings {
  ProtocolOptions protocol;
  GainDesignOptions options;
  RobustCertificateOptions certificate;
  bool robust = false;  // --design robust: Riccati designs kept only when the certificate holds
  bool tracking() const { return protocol.protocol == Protocol::kTracking; }
};

DesignSettings ResolveDesign(const DesignArgs& a) {
  DesignSettings d;
  ProtocolOptions& protocol = d.protocol;
  protocol.protocol = ParseEnum<Protocol>(a.protocol, "--protocol");
  if (protocol.protocol == Protocol::kNone) throw InputError("--protocol none: a design needs consensus or tracking");
  protocol.reference = a.reference;
  protocol.feedforward = a.feedforward;
  protocol.integral = a.integral;
  protocol.integral_weight = a.integral_weight;
  if (!d.tracking() && (a.feedforward || a.integral)) throw InputError("--feedforward and --integral act on tracking: add --protocol tracking");
  if (!(std::isfinite(a.reference))) throw InputError(fmt::format("--reference {}: expected a finite number", a.reference));
  if (!(a.integral_weight >= 0 && std::isfinite(a.integral_weight))) {
    throw InputError(fmt::format("--integral-weight {}: expected a finite number > 0 (or 0: chosen)", a.integral_weight));
  }
  d.robust = a.design == "robust";
  if (d.robust) {
    d.options.method = GainDesignMethod::kRiccati;
  } else if (const auto method = FindEnum<GainDesignMethod>(a.design)) {
    d.options.method = *method;
  } else {
    throw InputError(fmt::format("--design {}: expected robust, {}", Echo(a.design, 40), EnumChoices<GainDesignMethod>()));
  }
  d.certificate.confidence = a.confidence;
  if (!d.certificate.IsValid(nullptr)) {
    throw InputError(fmt::format("--confidence {}: expected a finite number of standard errors > 0", a.confidence));
  }
  d.options.coupling_factor = a.coupling_factor;
  d.options.common_gain = a.common_gain;
  std::string error;
  if (!d.options.IsValid(&error)) throw InputError(error);
  return d;
}

// The design models: each model's linear part, or its Jacobian at the operating point (the
// origin for consensus, its feedforward equilibrium for tracking) where it has other terms.
// `notes` says which were linearized (the first 100).
std::vector<LinearAgent> DesignModels(const LoadedModels& loaded, const ProtocolOptions& protocol, const std::string& source,
                                      std::vector<std::string>* notes) {
  const auto N = static_cast<Eigen::Index>(loaded.names.size());
  const Eigen::Index n = static_cast<Eigen::Index>(loaded.models[0].states().size());
  const Eigen::Index k = static_cast<Eigen::Index>(loaded.models[0].inputs().size());
  std::vector<LinearAgent> agents(static_cast<size_t>(N));
  for (size_t s = 0; s < agents.size(); ++s) {
    bool nonlinear = false;
    agents[s] = LinearPart(loaded.models[s], &nonlinear);
    if (!nonlinear) continue;
    Eigen::VectorXd x = Eigen::VectorXd::Zero(n), u = Eigen::VectorXd::Zero(k);
    std::string where = "the origin";
    if (protocol.protocol == Protocol::kTracking && protocol.feedforward) {
      try {
        SteadyState(agents[s], ControlledStates(agents[s].B), protocol.reference, &x, &u);
        where = "the feedforward equilibrium of its linear part";
      } catch (const NumericalError&) {
        x.setZero();
        u.setZero();
      }
    }
    agents[s] = Linearization(loaded.models[s], x, u);
    if (notes->size() < 100) notes->push_back(fmt::format("{}: nonlinear terms; designed on its linearization at {}", loaded.names[s], where));
  }
  for (size_t s = 0; s < agents.size(); ++s) {
    if (agents[s].B.isZero(0)) {
      throw InputError(fmt::format("{}: no term of the model holds an input: a controller cannot act on agent '{}'", source,
                                   loaded.names[s]));
    }
  }
  return agents;
}

// Each model's standard errors for the robust certificate; the first model without them named
// in the result ("" when all have them).
std::string ModelUncertainty(const LoadedModels& loaded, std::vector<AgentUncertainty>* uncertainty) {
  uncertainty->assign(loaded.models.size(), AgentUncertainty{});
  for (size_t i = 0; i < loaded.models.size(); ++i) {
    if (!LinearStandardErrors(loaded.models[i], &(*uncertainty)[i])) {
      return fmt::format("model '{}' has no standard errors (fit.standard_errors)", loaded.names[i]);
    }
  }
  return "";
}

// What gains.json holds: the design, the graph and, for tracking with feedforward, each agent's
// steady state and input.
DeployedController MakeController(const ProtocolOptions& protocol, const GainDesign& design, const Graph& graph,
                                  const Eigen::VectorXd& pinning, const std::vector<LinearAgent>& agents,
                                  const std::vector<std::string>& names, const std::vector<std::string>& state_names,
                                  const std::vector<std::string>& input_names) {
  DeployedController c;
  c.protocol = protocol.protocol;
  c.names = names;
  c.states = state_names;
  c.inputs = input_names;
  c.controlled = ControlledStates(agents[0].B);
  c.reference = protocol.reference;
  c.graph = graph;
  c.pinning = pinning;
  c.design = design;
  c.design_message = design.message;
  if (protocol.protocol == Protocol::kTracking && protocol.feedforward) {
    for (const auto& agent : agents) {
      Eigen::VectorXd xs, us;
      SteadyState(agent, c.controlled, protocol.reference, &xs, &us);
      c.x_ref.push_back(xs);
      c.u_ff.push_back(us);
    }
  }
  return c;
}

// design.json's certificate: the check of the loop on the models and the robust certificate.
nlohmann::json CertificateJson(const GainDesign& design, const RobustCertificate& robust, double confidence) {
  const ClosedLoopVerification& v = design.verification;
  return {{"verified_stable", design.condition_met},
          {"method", v.method},
          {"message", v.message},
          {"riccati_margin", FiniteOrNull(design.margin)},
          {"attempts", design.attempts},
          {"robust",
           {{"computed", robust.computed},
            {"holds", robust.holds},
            {"confidence", confidence},
            {"margin", FiniteOrNull(robust.margin)},
            {"largest_confidence", FiniteOrNull(robust.largest_confidence)},
            {"lyapunov_norm", FiniteOrNull(robust.lyapunov_norm)},
            {"perturbation_per_sigma", FiniteOrNull(robust.perturbation_per_sigma)},
            {"message", robust.message}}}};
}

// design.json without its timings and offsets: the design's predictions on the models.
nlohmann::json DesignJson(const DesignArgs& a, const GainDesign& design, const Graph& graph, const RobustCertificate& robust) {
  const ClosedLoopVerification& v = design.verification;
  nlohmann::json j;
  j["format"] = "mfdc-design/1";
  j["status"] = design.condition_met ? "verified" : "not verified";
  j["agents"] = graph.num_nodes();
  j["models"] = a.models;
  j["graph"] = {{"spec", a.graph}, {"nodes", graph.num_nodes()}, {"edges", graph.NumEdges()}, {"directed", graph.directed()}};
  j["protocol"] = a.protocol;
  j["design"] = a.design;
  j["design_message"] = design.message;
  j["lambda_2"] = FiniteOrNull(design.lambda_2);
  j["lambda_max"] = FiniteOrNull(design.lambda_max);
  j["coupling_eigenvalue"] = design.lambda;
  j["coupling"] = design.coupling;
  nlohmann::json rightmost = nlohmann::json::array();
  for (Eigen::Index e = 0; e < std::min<Eigen::Index>(v.eigenvalues.size(), 6); ++e) {
    rightmost.push_back({v.eigenvalues[e].real(), v.eigenvalues[e].imag()});
  }
  j["closed_loop_rightmost"] = rightmost;
  j["decay_rate"] = FiniteOrNull(v.decay_rate);
  // ||eta(t)|| ~ e^(-decay t): below 2 % of its start after ln(50) / decay.
  j["settling_time"] = v.decay_rate > 0 ? nlohmann::json(std::log(50.0) / v.decay_rate) : nlohmann::json(nullptr);
  j["certificate"] = CertificateJson(design, robust, a.confidence);
  double kmax = 0, ksum = 0;
  for (const auto& K : design.K) {
    const double norm = K.operatorNorm();
    kmax = std::max(kmax, norm);
    ksum += norm;
  }
  j["gain_norm"] = {{"max", kmax}, {"mean", ksum / static_cast<double>(design.K.size())}};
  if (design.integral_gain.size()) {
    j["integral_gain"] = {{"min", design.integral_gain.minCoeff()}, {"max", design.integral_gain.maxCoeff()}};
  }
  return j;
}

// The chosen design and what is certified of it.
struct CertifiedDesign {
  GainDesign design;
  Eigen::SparseMatrix<double> A_cl;  // its loop on the models (empty when nothing needs it)
  RobustCertificate robust;
  bool offsets_wanted = false;  // tracking offsets predicted (a stable loop, at most kMaxOffsetAgents)
};

// DesignVerifiedGains (under --design robust, a try counts only when its certificate holds), then
// the robust certificate of the design kept. The loop is assembled only when the certificate (up
// to its max_states) or the offsets will use it; an empty one of the right size says "too large"
// to the certificate.
CertifiedDesign DesignAndCertify(const DesignSettings& d, const ProtocolOptions& protocol, const Graph& graph,
                                 const Eigen::VectorXd& pinning, const std::vector<LinearAgent>& agents,
                                 const std::vector<std::string>& names, const std::vector<AgentUncertainty>& uncertainty,
                                 const std::string& missing_errors) {
  auto certify = [&](const Eigen::SparseMatrix<double>& A_cl, const GainDesign& g) {
    return CertifyRobustStability(d.certificate, A_cl, graph, pinning, g, protocol, uncertainty);
  };
  DesignCheck robust_check = nullptr;
  if (d.robust) {
    robust_check = [&](const GainDesign& g) {
      const RobustCertificate r = certify(ClosedLoopMatrix(graph, pinning, agents, g, protocol), g);
      return r.holds ? std::string() : r.message;
    };
  }
  CertifiedDesign c;
  c.design = DesignVerifiedGains(d.options, protocol, graph, pinning, agents, names, robust_check);
  const auto N = static_cast<Eigen::Index>(agents.size());
  const Eigen::Index states = N * (agents[0].A.rows() + (protocol.integral ? 1 : 0));
  c.offsets_wanted = d.tracking() && N <= kMaxOffsetAgents && c.design.verification.stable;
  c.A_cl = states <= d.certificate.max_states || c.offsets_wanted ? ClosedLoopMatrix(graph, pinning, agents, c.design, protocol)
                                                                  : Eigen::SparseMatrix<double>(states, states);
  if (missing_errors.empty()) {
    c.robust = certify(c.A_cl, c.design);
  } else {
    c.robust.message = "robust certificate not computed: " + missing_errors;
  }
  return c;
}

// The design's messages and decay rate on stdout; a warning when the loop was not verified.
void PrintDesignSummary(const GainDesign& design, const RobustCertificate& robust, const std::string& out) {
  const ClosedLoopVerification& v = design.verification;
  fmt::print("{}\n{}\n{}\n", design.message, v.message, robust.message);
  fmt::print("decay rate {} (settling time {} s); wrote {}/gains.json, {}/design.json\n",
             std::isfinite(v.decay_rate) ? fmt::format("{:.4g}", v.decay_rate) : "n/a",
             v.decay_rate > 0 ? fmt::format("{:.4g}", std::log(50.0) / v.decay_rate) : "n/a", out, out);
  if (!design.condition_met) {
    fmt::print(stderr, "mfdc: warning: the closed loop on the models could not be verified stable: {}\n", v.message);
  }
}

int RunDesign(const DesignArgs& a) {
  using Clock = std::chrono::steady_clock;
  const auto t_start = Clock::now();
  const DesignSettings d = ResolveDesign(a);
  const std::string out = a.out.empty() ? a.models : a.out;
  auto t0 = Clock::now();
  LoadedModels loaded = LoadModels(a.models);
  const double t_load = SecondsSince(t0);
  const std::vector<std::string>& names = loaded.names;
  const auto N = static_cast<Eigen::Index>(names.size());
  ProtocolOptions protocol = d.protocol;
  protocol.leaders = {LeaderIndex(a.leader, names)};
  const Graph graph = MakeGraphForAgents(a.graph, N, a.seed, names, a.models);
  // Refused here, where the graph's source is known, before any design work.
  if (const std::string why = DisconnectedReason(graph); !why.empty()) throw InputError(fmt::format("--graph {}: {}", Echo(a.graph), why));
  t0 = Clock::now();
  // Names kept by value: the parsed models are released once linearized.
  const std::vector<std::string> state_names = loaded.models[0].states(), input_names = loaded.models[0].inputs();
  std::vector<std::string> notes;
  const std::vector<LinearAgent> agents = DesignModels(loaded, protocol, a.models, &notes);
  for (const auto& note : notes) fmt::print(stderr, "mfdc: note: {}\n", note);
  const double t_linearize = SecondsSince(t0);
  std::vector<AgentUncertainty> uncertainty;
  const std::string missing_errors = ModelUncertainty(loaded, &uncertainty);
  loaded.models = {};  // parsed models are no longer needed: at 10^6 agents they hold most of the memory
  if (d.robust && !missing_errors.empty()) {
    throw InputError(fmt::format("--design robust: {}; identify it again with identify or batch", missing_errors));
  }

  t0 = Clock::now();
  const Eigen::VectorXd pinning = d.tracking() ? LeaderPinning(N, protocol.leaders) : Eigen::VectorXd(Eigen::VectorXd::Zero(N));
  const CertifiedDesign certified = DesignAndCertify(d, protocol, graph, pinning, agents, names, uncertainty, missing_errors);
  const GainDesign& design = certified.design;
  const double t_design = SecondsSince(t0);

  const DeployedController c = MakeController(protocol, design, graph, pinning, agents, names, state_names, input_names);
  nlohmann::json j = DesignJson(a, design, graph, certified.robust);
  if (certified.offsets_wanted) {
    const Eigen::VectorXd offsets = PredictedOffsets(certified.A_cl, c, agents);
    nlohmann::json per_agent = nlohmann::json::object();
    for (Eigen::Index i = 0; i < N; ++i) per_agent[names[static_cast<size_t>(i)]] = FiniteOrNull(offsets[i]);
    j["steady_offset"] = per_agent;
    j["steady_offset_max"] = FiniteOrNull(offsets.maxCoeff());
  }
  j["linearization"] = notes;
  j["seconds"] = {{"load", t_load}, {"linearize", t_linearize}, {"design", t_design}};
  t0 = Clock::now();
  std::error_code ec;
  fs::create_directories(out, ec);
  WriteGainsFile((fs::path(out) / "gains.json").string(), c);
  j["seconds"]["write"] = SecondsSince(t0);
  j["seconds"]["total"] = SecondsSince(t_start);
  WriteFileAtomically((fs::path(out) / "design.json").string(), j.dump(2) + "\n");
  PrintDesignSummary(design, certified.robust, out);
  return 0;
}

}  // namespace

Command AddDesignCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("design", "Design a distributed controller from identified models alone (gains.json, design.json)");
  sub->footer(
      "Examples:\n"
      "  mfdc design --models models --graph ring\n"
      "  mfdc design --models models --graph graph.csv --protocol tracking --leader agent0 --reference 1 --integral\n"
      "  mfdc design --models models --graph ws:k=6,p=0.1 --design robust --confidence 3");
  auto a = std::make_shared<DesignArgs>();
  sub->add_option("--models", a->models, "Folder of models <agent>.json (identify or batch); agents in natural order of their names")
      ->required();
  sub->add_option("--graph", a->graph,
                  "path, ring, star, complete, grid:RxC, er:p=P, ws:k=K,p=P, ba:m=M, hubchain:m=M,l=L or an edge-list CSV (agents by name or index)")
      ->capture_default_str();
  sub->add_option("--protocol", a->protocol, "consensus (14) or tracking (19)")->capture_default_str();
  sub->add_option("--leader", a->leader, "Agent that hears the reference (tracking): a model name or an index")->capture_default_str();
  sub->add_option("--reference", a->reference, "Reference x_0 of the controlled variable (tracking)")->capture_default_str();
  sub->add_flag("--feedforward", a->feedforward, "Steady input from each model (zero tracking offset)");
  sub->add_flag("--integral", a->integral, "Integral action on the tracking error, designed by LQI");
  sub->add_option("--integral-weight", a->integral_weight, "LQI: weight of the integral of the tracking error in Q (default: chosen among 1, 10, 100, 1000 by the decay rate)");
  sub->add_option("--design", a->design,
                  "riccati, paper16, or robust (riccati designs kept only when the robust certificate holds at --confidence)")
      ->capture_default_str();
  sub->add_option("--confidence", a->confidence,
                  "Robust certificate: stability for every model within this many standard errors of each coefficient")
      ->capture_default_str();
  sub->add_option("--coupling-factor", a->coupling_factor, "c = factor / (2 lambda)")->capture_default_str();
  sub->add_flag("--common-gain", a->common_gain, "Try one Riccati P from the mean model first");
  sub->add_option("--seed", a->seed, "Seed of random graphs")->capture_default_str();
  sub->add_option("--out", a->out, "Output folder (default: the models folder)");
  return [a] { return RunDesign(*a); };
}

}  // namespace mfdc::cli
