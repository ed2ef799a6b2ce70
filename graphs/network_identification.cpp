#include "graphs/network_identification.h"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <exception>
#include <filesystem>
#include <map>
#include <regex>

#include "core/csv_log.h"
#include "core/echo.h"
#include "core/error.h"
#include "core/input_jumps.h"
#include "core/json_matrix.h"
#include "core/parallel_for.h"
#include "core/progress.h"
#include "core/savitzky_golay.h"
#include "graphs/edge_list.h"
#include "solvers/least_squares.h"
#include "solvers/sindy.h"

namespace mfdc {

namespace {

// The largest agent index a log's name may carry (agent_<i>.csv).
constexpr Eigen::Index kMaxNetworkAgents = 10000000;

bool IsExcitationName(const std::string& name) {
  if (name.empty()) return false;
  if (name[0] == 'u') return true;
  if (name[0] != 'e') return false;
  return std::all_of(name.begin() + 1, name.end(), [](char c) { return c >= '0' && c <= '9'; });
}

}  // namespace

NetworkLogs ReadNetworkLogs(const std::string& dir, const std::vector<std::string>& inputs) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError(fmt::format("{}: not a directory (expected a folder of agent_<i>.csv logs)", dir));
  const std::regex pattern("agent_([0-9]+)\\.csv");
  std::map<Eigen::Index, std::string> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    std::smatch m;
    const std::string name = entry.path().filename().string();
    if (!std::regex_match(name, m, pattern)) continue;
    Eigen::Index i = 0;
    const std::string digits = m[1].str();
    const auto [end, error] = std::from_chars(digits.data(), digits.data() + digits.size(), i);
    if (error != std::errc() || end != digits.data() + digits.size() || i > kMaxNetworkAgents) {
      throw InputError(fmt::format("{}: {}: expected agent_<i>.csv with i in 0..{}", dir, Echo(name), kMaxNetworkAgents));
    }
    if (!files.emplace(i, entry.path().string()).second) {
      throw InputError(fmt::format("{}: agent {} has two logs ({} and {})", dir, i, files[i], name));
    }
  }
  if (files.empty()) throw InputError(fmt::format("{}: no agent_<i>.csv logs", dir));
  const auto N = static_cast<Eigen::Index>(files.size());
  for (Eigen::Index i = 0; i < N; ++i) {
    if (!files.count(i)) {
      throw InputError(fmt::format("{}: no log agent_{}.csv, but logs up to agent_{}.csv (agents are numbered 0..N-1)", dir, i,
                                   files.rbegin()->first));
    }
  }
  NetworkLogs out;
  out.agents.resize(static_cast<size_t>(N));
  std::vector<Log> logs(static_cast<size_t>(N));
  parallel_for_rethrowing(0, N, [&](std::int64_t i) {
    CsvReadOptions read;
    read.min_bytes_per_thread = std::size_t{1} << 40;  // one thread per log: the logs are the parallel work
    logs[static_cast<size_t>(i)] = ReadCsvLog(files.at(i), read);
  }, /*dynamic=*/true);
  const Log& first = logs[0];
  std::vector<std::string> in = inputs;
  if (in.empty()) {
    for (const auto& name : first.names)
      if (name != first.names[static_cast<size_t>(first.time_index)] && IsExcitationName(name)) in.push_back(name);
  }
  const auto t0 = first.Time();
  for (Eigen::Index i = 0; i < N; ++i) {
    const Log& log = logs[static_cast<size_t>(i)];
    if (log.names != first.names) {
      throw InputError(fmt::format("{}: columns {} differ from {}'s {}", log.path, fmt::join(log.names, ","), first.path,
                                   fmt::join(first.names, ",")));
    }
    if (log.rows() != first.rows()) {
      throw InputError(fmt::format("{}: {} samples, but {} has {} (every agent's log needs the same time base)", log.path,
                                   log.rows(), first.path, first.rows()));
    }
    const auto t = log.Time();
    for (Eigen::Index r = 0; r < t.size(); ++r) {
      if (std::abs(t[r] - t0[r]) > 1e-9 * std::max(1.0, std::abs(t0[r]))) {
        throw InputError(fmt::format("{}: sample {} is at t = {:.17g}, but {} has it at t = {:.17g} (every agent's log needs "
                                     "the same time base)",
                                     log.path, r + 1, t[r], first.path, t0[r]));
      }
    }
    out.agents[static_cast<size_t>(i)] = SelectIdentificationData(log, {}, in, /*default_inputs=*/false);
  }
  out.t = t0;
  return out;
}

std::vector<std::vector<Eigen::Index>> NetworkCandidates(const std::string& spec, Eigen::Index N) {
  std::vector<std::vector<Eigen::Index>> c(static_cast<size_t>(N));
  if (spec == "all") {
    for (Eigen::Index i = 0; i < N; ++i)
      for (Eigen::Index j = 0; j < N; ++j)
        if (j != i) c[static_cast<size_t>(i)].push_back(j);
    return c;
  }
  if (spec.rfind("knn:", 0) == 0) {
    long K = 0;
    size_t used = 0;
    try {
      K = std::stol(spec.substr(4), &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != spec.size() - 4 || K < 1) {
      throw InputError(fmt::format("NetworkIdentifyOptions::candidates {}: expected all or knn:K with K a whole number >= 1", spec));
    }
    const Eigen::Index k = std::min<Eigen::Index>(K, N - 1);
    for (Eigen::Index i = 0; i < N; ++i) {
      auto& ci = c[static_cast<size_t>(i)];
      for (Eigen::Index d = 1; static_cast<Eigen::Index>(ci.size()) < k; ++d) {
        for (Eigen::Index j : {((i - d) % N + N) % N, (i + d) % N}) {
          if (static_cast<Eigen::Index>(ci.size()) < k && j != i && std::find(ci.begin(), ci.end(), j) == ci.end()) {
            ci.push_back(j);
          }
        }
      }
      std::sort(ci.begin(), ci.end());
    }
    return c;
  }
  // An edge list: ReadEdgeList refuses unknown agents, self loops and repeats with file and line.
  const Graph g = ReadEdgeList(spec, N, {}, /*directed=*/true);
  const auto& adj = g.adjacency();
  for (Eigen::Index i = 0; i < N; ++i)
    for (Graph::Adjacency::InnerIterator it(adj, i); it; ++it) c[static_cast<size_t>(i)].push_back(it.col());
  for (auto& ci : c) std::sort(ci.begin(), ci.end());
  return c;
}

bool NetworkIdentifyOptions::IsValid(std::string* error) const {
  if (sg_window != 0 && (sg_window < 1 || (sg_window > 1 && sg_window % 2 == 0))) {
    return Refuse(error, fmt::format("NetworkIdentifyOptions::sg_window = {}: expected auto, 1 or an odd number >= 3", sg_window));
  }
  if (sg_window > 1 && (sg_order < 0 || sg_order >= sg_window)) {
    return Refuse(error, fmt::format("NetworkIdentifyOptions::sg_order = {}: expected 0 <= order < window ({})", sg_order, sg_window));
  }
  if (!(std::isfinite(threshold) && threshold >= 0)) return Refuse(error, fmt::format("NetworkIdentifyOptions::threshold = {}: expected a finite number >= 0", threshold));
  if (!(std::isfinite(coupling_threshold) && coupling_threshold >= 0)) {
    return Refuse(error, fmt::format("NetworkIdentifyOptions::coupling_threshold = {}: expected a finite number >= 0", coupling_threshold));
  }
  if (max_sweeps < 1) return Refuse(error, fmt::format("NetworkIdentifyOptions::max_sweeps = {}: expected >= 1", max_sweeps));
  if (inner_coupling.empty()) return Refuse(error, inner_coupling_source + ": the inner coupling G (n x n) is needed");
  for (const auto& G : inner_coupling) {
    if (!G.allFinite()) return Refuse(error, inner_coupling_source + ": an inner coupling matrix has a value that is not finite");
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// NetworkRegression

NetworkRegression::NetworkRegression(const NetworkIdentifyOptions& options, const NetworkLogs& logs) : options_(options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  const auto N = static_cast<Eigen::Index>(logs.agents.size());
  if (N < 2) throw InputError(fmt::format("network identification needs at least 2 agents ({} given)", N));
  const IdentificationData& first = logs.agents[0];
  n_ = static_cast<int>(first.X.cols());
  library_ = CandidateLibrary::FromSpec(options.library, first.states, first.inputs);
  p_ = library_.size();
  for (const auto& name : options.shared) {
    const int k = library_.IndexOf(name);
    if (k < 0) {
      throw InputError(fmt::format("NetworkIdentifyOptions::shared {}: not a term of the library '{}' (terms: {})", name, options.library,
                                   fmt::join(library_.Names(), ", ")));
    }
    if (std::find(shared_terms_.begin(), shared_terms_.end(), k) == shared_terms_.end()) shared_terms_.push_back(k);
  }
  for (int k = 0; k < p_; ++k)
    if (std::find(shared_terms_.begin(), shared_terms_.end(), k) == shared_terms_.end()) own_terms_.push_back(k);
  if (options.inner_coupling.size() != 1 && static_cast<Eigen::Index>(options.inner_coupling.size()) != N) {
    throw InputError(fmt::format("{}: {} inner coupling matrices for {} agents (expected 1 or {})",
                                 options.inner_coupling_source, options.inner_coupling.size(), N, N));
  }
  for (size_t c = 0; c < options.inner_coupling.size(); ++c) {
    const auto& G = options.inner_coupling[c];
    if (G.rows() != n_ || G.cols() != n_) {
      throw InputError(fmt::format("{}: inner coupling {} is {} x {}, expected {} x {} (the logs' states {})",
                                   options.inner_coupling_source, c,
                                   G.rows(), G.cols(), n_, n_, fmt::join(first.states, ",")));
    }
  }
  coupling_ = options.inner_coupling;

  // Candidates and the weights' unknowns.
  auto candidates = NetworkCandidates(options.candidates, N);
  if (options.symmetric) {
    std::vector<std::vector<Eigen::Index>> sym(static_cast<size_t>(N));
    for (Eigen::Index i = 0; i < N; ++i)
      for (Eigen::Index j : candidates[static_cast<size_t>(i)]) {
        sym[static_cast<size_t>(i)].push_back(j);
        sym[static_cast<size_t>(j)].push_back(i);
      }
    for (auto& s : sym) {
      std::sort(s.begin(), s.end());
      s.erase(std::unique(s.begin(), s.end()), s.end());
    }
    candidates = std::move(sym);
  }
  agents_.resize(static_cast<size_t>(N));
  own_per_agent_ = static_cast<Eigen::Index>(own_terms_.size()) * n_;
  shared_begin_ = own_per_agent_ * N;
  weights_begin_ = shared_begin_ + static_cast<Eigen::Index>(shared_terms_.size()) * n_;
  std::map<std::pair<Eigen::Index, Eigen::Index>, Eigen::Index> undirected;
  for (Eigen::Index i = 0; i < N; ++i) {
    Agent& a = agents_[static_cast<size_t>(i)];
    a.candidates = candidates[static_cast<size_t>(i)];
    for (Eigen::Index j : a.candidates) {
      if (options.symmetric) {
        const auto key = std::minmax(i, j);
        auto [it, inserted] = undirected.emplace(key, weights_begin_ + static_cast<Eigen::Index>(weight_pairs_.size()));
        if (inserted) weight_pairs_.emplace_back(key.first, key.second);
        a.weight_unknowns.push_back(it->second);
      } else {
        a.weight_unknowns.push_back(weights_begin_ + static_cast<Eigen::Index>(weight_pairs_.size()));
        weight_pairs_.emplace_back(i, j);
      }
    }
  }
  unknowns_ = weights_begin_ + static_cast<Eigen::Index>(weight_pairs_.size());

  // Smoothing and derivatives per agent, on its own smooth segments (cut at input jumps), as in
  // identify; the library on the smoothed states.
  parallel_for_rethrowing(0, N, [&](std::int64_t i) {
    const IdentificationData& d = logs.agents[static_cast<size_t>(i)];
    if (d.X.cols() != n_ || d.U.cols() != static_cast<Eigen::Index>(first.inputs.size())) {
      throw InputError(fmt::format("{}: {} states and {} inputs, but {} has {} and {}", d.source, d.X.cols(), d.U.cols(),
                                   first.source, n_, first.inputs.size()));
    }
    IdentifyOptions io;
    io.sg_window = options.sg_window;
    io.sg_order = options.sg_order;
    io.sg_selection = options.sg_selection;
    SavitzkyGolaySelection selection;
    if (io.sg_window == 0) ResolveSavitzkyGolay(&io, d.X, d.U, &selection);
    Agent& a = agents_[static_cast<size_t>(i)];
    a.sg = {io.sg_window, io.sg_order};
    const Eigen::Index m = d.X.rows();
    std::vector<Eigen::Index> starts{0};
    if (d.U.cols() > 0) {
      for (Eigen::Index j : FindInputJumps(d.U)) starts.push_back(j);
    }
    starts.push_back(m);
    const Eigen::Index needed = std::max<Eigen::Index>(3, io.sg_window);
    a.xs = d.X;  // samples of segments too short to smooth keep their raw values (and no rows)
    a.dx = Eigen::MatrixXd::Zero(m, n_);
    std::optional<SavitzkyGolayFilter> sg;
    if (io.sg_window > 1) sg.emplace(io.sg_window, io.sg_order);
    Eigen::VectorXd smooth, derivative;
    for (size_t s = 0; s + 1 < starts.size(); ++s) {
      const Eigen::Index b = starts[s], len = starts[s + 1] - b;
      if (len < needed) continue;
      smooth.resize(len);
      derivative.resize(len);
      for (int c = 0; c < n_; ++c) {
        if (sg) {
          sg->Apply(d.X.col(c).segment(b, len), d.h, smooth);
        } else {
          smooth = d.X.col(c).segment(b, len);
        }
        CentralDifference(smooth, d.h, derivative);
        a.xs.col(c).segment(b, len) = smooth;
        a.dx.col(c).segment(b, len) = derivative;
      }
      for (Eigen::Index r = b; r < b + len; ++r) a.samples.push_back(r);
    }
    if (a.samples.empty()) {
      throw InputError(fmt::format("{}: no smooth stretch of at least {} samples (the Savitzky-Golay window)", d.source, needed));
    }
    a.u = d.U;
  }, /*dynamic=*/true);
}

std::string NetworkRegression::UnknownName(Eigen::Index g) const {
  const auto& targets = library_.states();
  if (g < shared_begin_) {
    const Eigen::Index i = g / own_per_agent_, local = g % own_per_agent_;
    const auto terms = static_cast<Eigen::Index>(own_terms_.size());
    return fmt::format("agent {}: {} in d{}/dt", i, library_.term(own_terms_[static_cast<size_t>(local % terms)]).name,
                       targets[static_cast<size_t>(local / terms)]);
  }
  if (g < weights_begin_) {
    const Eigen::Index local = g - shared_begin_;
    const auto terms = static_cast<Eigen::Index>(shared_terms_.size());
    return fmt::format("shared {} in d{}/dt", library_.term(shared_terms_[static_cast<size_t>(local % terms)]).name,
                       targets[static_cast<size_t>(local / terms)]);
  }
  const auto& [i, j] = weight_pairs_[static_cast<size_t>(g - weights_begin_)];
  return options_.symmetric ? fmt::format("weight {} <-> {}", i, j) : fmt::format("weight {} -> {}", j, i);
}

std::vector<double> NetworkRegression::Thresholds() const {
  std::vector<double> t(static_cast<size_t>(unknowns_), options_.threshold);
  std::fill(t.begin() + weights_begin_, t.end(), options_.coupling_threshold);
  return t;
}

Eigen::Index NetworkRegression::CoefficientUnknown(Eigen::Index i, int term, int r) const {
  const auto shared = std::find(shared_terms_.begin(), shared_terms_.end(), term);
  if (shared != shared_terms_.end()) {
    return shared_begin_ + r * static_cast<Eigen::Index>(shared_terms_.size()) + (shared - shared_terms_.begin());
  }
  const auto own = std::find(own_terms_.begin(), own_terms_.end(), term);
  return i * own_per_agent_ + r * static_cast<Eigen::Index>(own_terms_.size()) + (own - own_terms_.begin());
}

const Eigen::MatrixXd& NetworkRegression::InnerCoupling(Eigen::Index i) const {
  return coupling_.size() == 1 ? coupling_[0] : coupling_[static_cast<size_t>(i)];
}

std::vector<Eigen::Index> NetworkRegression::LocalColumns(Eigen::Index i) const {
  std::vector<Eigen::Index> columns;
  for (int r = 0; r < n_; ++r)
    for (int k = 0; k < p_; ++k) columns.push_back(CoefficientUnknown(i, k, r));
  const auto& w = agents_[static_cast<size_t>(i)].weight_unknowns;
  columns.insert(columns.end(), w.begin(), w.end());
  return columns;
}

JointBlock NetworkRegression::CompressedBlock(Eigen::Index i) const {
  // The rows are formed and folded a chunk at a time: the factor is all that stays.
  const Agent& a = agents_[static_cast<size_t>(i)];
  JointBlock block;
  block.columns = LocalColumns(i);
  const auto c = static_cast<Eigen::Index>(block.columns.size());
  const Eigen::Index wb = static_cast<Eigen::Index>(n_) * p_;
  const Eigen::MatrixXd& G = InnerCoupling(i);
  StreamingQr qr(static_cast<int>(c + 1));
  constexpr Eigen::Index kChunk = 256;  // samples per fold (n rows each)
  const auto T = static_cast<Eigen::Index>(a.samples.size());
  Eigen::MatrixXd rows, xs_chunk, u_chunk, theta;
  Eigen::MatrixXd diff(n_, static_cast<Eigen::Index>(a.candidates.size()));
  for (Eigen::Index s0 = 0; s0 < T; s0 += kChunk) {
    const Eigen::Index len = std::min(kChunk, T - s0);
    rows.setZero(len * n_, c + 1);
    xs_chunk.resize(len, n_);
    u_chunk.resize(len, a.u.cols());
    for (Eigen::Index s = 0; s < len; ++s) {
      xs_chunk.row(s) = a.xs.row(a.samples[static_cast<size_t>(s0 + s)]);
      u_chunk.row(s) = a.u.row(a.samples[static_cast<size_t>(s0 + s)]);
    }
    theta = library_.EvaluateDense(xs_chunk, u_chunk);
    for (Eigen::Index s = 0; s < len; ++s) {
      const Eigen::Index t = a.samples[static_cast<size_t>(s0 + s)];
      for (size_t q = 0; q < a.candidates.size(); ++q) {
        diff.col(static_cast<Eigen::Index>(q)) = (agents_[static_cast<size_t>(a.candidates[q])].xs.row(t) - a.xs.row(t)).transpose();
      }
      const Eigen::MatrixXd coupling = G * diff;  // n x candidates
      for (int r = 0; r < n_; ++r) {
        const Eigen::Index row = s * n_ + r;
        rows.row(row).segment(r * p_, p_) = theta.row(s);
        rows.row(row).segment(wb, coupling.cols()) = coupling.row(r);
        rows(row, c) = a.dx(t, r);
      }
    }
    qr.AddRowsInPlace(rows);
  }
  block.R = qr.R();
  block.rows = T * n_;
  return block;
}

std::vector<JointBlock> NetworkRegression::CompressedBlocks() const {
  std::vector<JointBlock> blocks(agents_.size());
  ProgressCounter compressed("compressing the agents' regressions", num_agents());
  parallel_for_rethrowing(0, num_agents(), [&](std::int64_t i) {
    blocks[static_cast<size_t>(i)] = CompressedBlock(i);
    compressed.Done();
  }, /*dynamic=*/true);
  return blocks;
}

void NetworkRegression::FullSystem(Eigen::SparseMatrix<double>* A, Eigen::VectorXd* b) const {
  const Eigen::Index N = num_agents();
  std::vector<Eigen::Index> offset(static_cast<size_t>(N) + 1, 0);
  for (Eigen::Index i = 0; i < N; ++i) {
    offset[static_cast<size_t>(i) + 1] = offset[static_cast<size_t>(i)] + static_cast<Eigen::Index>(Samples(i).size()) * n_;
  }
  // Each unknown's entries, column by column: (agent, local column) pairs in agent order, then
  // the rows of that agent's block (equation-major, so the row indices come out sorted).
  std::vector<std::vector<std::pair<Eigen::Index, Eigen::Index>>> at(static_cast<size_t>(unknowns_));
  std::vector<std::vector<Eigen::Index>> local(static_cast<size_t>(N));
  std::vector<Eigen::MatrixXd> theta(static_cast<size_t>(N));
  parallel_for_rethrowing(0, N, [&](std::int64_t i) {
    theta[static_cast<size_t>(i)] = library_.EvaluateDense(agents_[static_cast<size_t>(i)].xs, agents_[static_cast<size_t>(i)].u);
  }, /*dynamic=*/true);
  for (Eigen::Index i = 0; i < N; ++i) {
    auto& cols = local[static_cast<size_t>(i)];
    cols = LocalColumns(i);
    for (size_t l = 0; l < cols.size(); ++l) at[static_cast<size_t>(cols[l])].emplace_back(i, static_cast<Eigen::Index>(l));
  }
  std::vector<int> outer{0};
  std::vector<int> inner;
  std::vector<double> value;
  const Eigen::Index wb = static_cast<Eigen::Index>(n_) * p_;
  for (Eigen::Index g = 0; g < unknowns_; ++g) {
    for (const auto& [i, l] : at[static_cast<size_t>(g)]) {
      const Agent& a = agents_[static_cast<size_t>(i)];
      const auto T = static_cast<Eigen::Index>(a.samples.size());
      if (l < wb) {  // a library term in equation l / p
        const Eigen::Index r = l / p_, k = l % p_;
        for (Eigen::Index s = 0; s < T; ++s) {
          const double v = theta[static_cast<size_t>(i)](a.samples[static_cast<size_t>(s)], k);
          if (v == 0.0) continue;
          inner.push_back(static_cast<int>(offset[static_cast<size_t>(i)] + r * T + s));
          value.push_back(v);
        }
      } else {  // the weight of candidate l - wb, in every equation the coupling enters
        const Agent& nb = agents_[static_cast<size_t>(a.candidates[static_cast<size_t>(l - wb)])];
        const Eigen::MatrixXd& G = InnerCoupling(i);
        for (int r = 0; r < n_; ++r)
          for (Eigen::Index s = 0; s < T; ++s) {
            const Eigen::Index t = a.samples[static_cast<size_t>(s)];
            const double v = G.row(r).dot(nb.xs.row(t) - a.xs.row(t));
            if (v == 0.0) continue;
            inner.push_back(static_cast<int>(offset[static_cast<size_t>(i)] + r * T + s));
            value.push_back(v);
          }
      }
    }
    outer.push_back(static_cast<int>(inner.size()));
  }
  A->resize(offset.back(), unknowns_);
  A->resizeNonZeros(static_cast<Eigen::Index>(inner.size()));
  std::copy(outer.begin(), outer.end(), A->outerIndexPtr());
  std::copy(inner.begin(), inner.end(), A->innerIndexPtr());
  std::copy(value.begin(), value.end(), A->valuePtr());
  b->resize(offset.back());
  for (Eigen::Index i = 0; i < N; ++i) {
    const Agent& a = agents_[static_cast<size_t>(i)];
    const auto T = static_cast<Eigen::Index>(a.samples.size());
    for (int r = 0; r < n_; ++r)
      for (Eigen::Index s = 0; s < T; ++s) (*b)[offset[static_cast<size_t>(i)] + r * T + s] = a.dx(a.samples[static_cast<size_t>(s)], r);
  }
}

// ---------------------------------------------------------------------------------------------

bool IdentifyNetwork(const NetworkIdentifyOptions& options, const NetworkLogs& logs, NetworkIdentification* result) {
  using Clock = std::chrono::steady_clock;
  *result = NetworkIdentification{};
  auto t0 = Clock::now();
  BeginProgressStage("preparing the agents' regressions");
  const NetworkRegression problem(options, logs);
  auto t1 = Clock::now();
  result->seconds_prepare = std::chrono::duration<double>(t1 - t0).count();
  const std::vector<JointBlock> blocks = problem.CompressedBlocks();
  auto t2 = Clock::now();
  result->seconds_compress = std::chrono::duration<double>(t2 - t1).count();
  JointStlsqOptions so;
  so.threshold = problem.Thresholds();
  so.max_sweeps = options.max_sweeps;
  so.solver = options.solver;
  Eigen::VectorXd x;
  const bool ok = JointStlsq(so, blocks, problem.unknowns(), &x, &result->regression,
                             [&](Eigen::Index g) { return problem.UnknownName(g); });
  result->seconds_solve = std::chrono::duration<double>(Clock::now() - t2).count();
  result->message = result->regression.message;
  if (!ok) return false;
  const Eigen::Index N = problem.num_agents();
  const int n = problem.n(), p = problem.library().size();
  for (Eigen::Index i = 0; i < N; ++i) {
    Eigen::MatrixXd gamma(p, n);
    for (int r = 0; r < n; ++r)
      for (int k = 0; k < p; ++k) gamma(k, r) = x[problem.CoefficientUnknown(i, k, r)];
    SparseModel model(SparseModel::Kind::kDynamics, problem.library(), logs.agents[static_cast<size_t>(i)].inputs, gamma);
    nlohmann::json coupling = nlohmann::json::array();
    const auto& cand = problem.Candidates(i);
    for (size_t q = 0; q < cand.size(); ++q) {
      const double w = x[problem.WeightUnknown(i, q)];
      if (w == 0.0) continue;
      coupling.push_back({{"from", cand[q]}, {"weight", w}});
      result->edges.push_back({cand[q], i, w});
    }
    model.fit["coupling"] = coupling;
    model.fit["inner_coupling"] = MatrixToJson(problem.InnerCoupling(i));
    model.fit["candidates"] = cand.size();
    model.fit["sg_window"] = problem.SavitzkyGolay(i).first;
    model.fit["sg_order"] = problem.SavitzkyGolay(i).second;
    model.options["method"] = "network-identify";
    model.options["symmetric"] = options.symmetric;
    model.options["shared"] = options.shared;
    model.options["candidates"] = options.candidates;
    result->models.push_back(std::move(model));
  }
  return true;
}

EdgeRecovery CompareEdges(const std::vector<Edge>& recovered, const std::vector<Edge>& truth) {
  EdgeRecovery e;
  std::map<std::pair<Eigen::Index, Eigen::Index>, std::pair<double, double>> all;  // (to, from) -> (true, recovered)
  for (const Edge& t : truth) all[{t.to, t.from}].first = t.weight;
  for (const Edge& r : recovered) all[{r.to, r.from}].second = r.weight;
  e.true_edges = static_cast<Eigen::Index>(truth.size());
  e.recovered_edges = static_cast<Eigen::Index>(recovered.size());
  double sum2 = 0;
  for (const auto& [key, w] : all) {
    if (w.first != 0 && w.second != 0) ++e.correct_edges;
    const double err = std::abs(w.second - w.first);
    e.weight_max_error = std::max(e.weight_max_error, err);
    sum2 += err * err;
  }
  e.precision = e.recovered_edges > 0 ? static_cast<double>(e.correct_edges) / static_cast<double>(e.recovered_edges) : 1.0;
  e.recall = e.true_edges > 0 ? static_cast<double>(e.correct_edges) / static_cast<double>(e.true_edges) : 1.0;
  e.weight_rms_error = all.empty() ? 0.0 : std::sqrt(sum2 / static_cast<double>(all.size()));
  return e;
}

}  // namespace mfdc
