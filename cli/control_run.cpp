#include "cli/control_run.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <chrono>
#include <filesystem>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/parallel_for.h"

namespace mfdc::cli {

namespace {
double Since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
nlohmann::json FiniteOrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
}  // namespace

LinearAgent LinearPart(const SparseModel& model, bool* nonlinear) {
  const auto& s = model.states();
  const auto& in = model.inputs();
  LinearAgent a{Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(s.size()), static_cast<Eigen::Index>(s.size())),
                Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(s.size()), static_cast<Eigen::Index>(in.size()))};
  *nonlinear = false;
  for (size_t i = 0; i < s.size(); ++i) {
    for (int j = 0; j < model.library().size(); ++j) {
      const double c = model.coefficients()(j, static_cast<Eigen::Index>(i));
      if (c == 0) continue;
      const std::string& name = model.library().term(j).name;
      const auto si = std::find(s.begin(), s.end(), name);
      const auto ui = std::find(in.begin(), in.end(), name);
      if (si != s.end()) {
        a.A(static_cast<Eigen::Index>(i), si - s.begin()) = c;
      } else if (ui != in.end()) {
        a.B(static_cast<Eigen::Index>(i), ui - in.begin()) = c;
      } else {
        *nonlinear = true;
      }
    }
  }
  return a;
}

std::vector<SparseModel> LearnedModels(const Scenario& sc, const std::string& models_dir, const IdentifyOptions& identify) {
  const auto N = static_cast<std::int64_t>(sc.agents.size());
  std::vector<SparseModel> models(static_cast<size_t>(N));
  std::vector<std::string> errors(static_cast<size_t>(N));
  parallel_for(0, N, [&](std::int64_t a) {
    const auto& agent = sc.agents[static_cast<size_t>(a)];
    try {
      if (!models_dir.empty()) {
        const std::string path = (std::filesystem::path(models_dir) / (agent.name + ".json")).string();
        SparseModel m = SparseModel::Load(path);
        if (m.kind() != SparseModel::Kind::kDynamics) throw InputError(fmt::format("{}: not a dynamics model", path));
        if (m.states() != agent.states || m.inputs() != agent.inputs) {
          throw InputError(fmt::format("{}: the model's states [{}] and inputs [{}] do not match agent '{}' of the scenario "
                                       "([{}] and [{}])",
                                       path, fmt::join(m.states(), ", "), fmt::join(m.inputs(), ", "), agent.name,
                                       fmt::join(agent.states, ", "), fmt::join(agent.inputs, ", ")));
        }
        models[static_cast<size_t>(a)] = std::move(m);
        return;
      }
      const double t_train = sc.identification_t_end > 0 ? sc.identification_t_end : sc.duration;
      const Eigen::MatrixXd log = SimulateAgent(sc, static_cast<int>(a), std::llround(t_train / sc.sample_time) + 1);
      const Eigen::Index n = agent.dynamics.num_states(), k = agent.dynamics.num_inputs();
      const Eigen::Index m = log.rows();
      const IdentificationData data{agent.name, sc.sample_time, log.block(0, 1, m, n), log.block(0, 1 + n, m, k), agent.states,
                                    agent.inputs};
      IdentifySummary summary;
      if (!Identify(identify, data, &models[static_cast<size_t>(a)], &summary)) throw NumericalError(summary.message);
    } catch (const std::exception& e) {
      errors[static_cast<size_t>(a)] = e.what();
    }
  }, /*dynamic=*/true);
  for (const auto& e : errors)
    if (!e.empty()) throw InputError(e);
  return models;
}

namespace {

NetworkSystem MakeSystem(const Graph& graph, const Eigen::VectorXd& pinning, const Eigen::VectorXd& r, const GainDesign& design,
                         const ControlRunOptions& o, const std::vector<LinearAgent>& learned_linear, std::vector<AgentRhs> f) {
  NetworkSystem s;
  s.graph = &graph;
  s.pinning = pinning;
  s.r = r;
  s.n = static_cast<int>(learned_linear[0].A.rows());
  s.k = static_cast<int>(learned_linear[0].B.cols());
  s.f = std::move(f);
  s.design = design;
  s.protocol = o.protocol;
  s.controlled = ControlledStates(learned_linear[0].B);
  if (o.protocol.feedforward && o.protocol.protocol == Protocol::kTracking) {
    // The steady state each agent must hold, from its learned model: what the agent itself knows.
    for (const auto& a : learned_linear) {
      Eigen::VectorXd xs, us;
      SteadyState(a, s.controlled, o.protocol.reference, &xs, &us);
      s.x_star.push_back(xs);
      s.u_star.push_back(us);
    }
  }
  return s;
}

}  // namespace

ControlRunResult RunControl(const ControlRunOptions& o, const Scenario& sc, const Graph& graph,
                            const std::vector<SparseModel>& learned) {
  using Clock = std::chrono::steady_clock;
  ControlRunResult run;
  const size_t N = sc.agents.size();
  std::vector<std::string> names;
  std::vector<LinearAgent> learned_linear, true_linear;
  std::vector<char> learned_nonlinear;
  bool all_true_linear = true;
  for (size_t i = 0; i < N; ++i) {
    names.push_back(sc.agents[i].name);
    bool nonlinear = false;
    learned_linear.push_back(LinearPart(learned[i], &nonlinear));
    learned_nonlinear.push_back(nonlinear);
    if (nonlinear) {
      fmt::print(stderr, "mfdc: note: agent '{}': its learned model has nonlinear terms; the gain design uses its linear part\n",
                 names[i]);
    }
    const auto& d = sc.agents[i].dynamics;
    all_true_linear &= d.type == AgentDynamics::Type::kLinear;
    true_linear.push_back(d.type == AgentDynamics::Type::kLinear ? LinearAgent{d.A, d.B} : learned_linear.back());
  }
  Eigen::VectorXd pinning = Eigen::VectorXd::Zero(graph.num_nodes());
  if (o.protocol.protocol == Protocol::kTracking) pinning = LeaderPinning(graph.num_nodes(), o.protocol.leaders);
  // The design checks the graph (connected; the leader reaches everyone) and computes its spectrum.
  auto t0 = Clock::now();
  run.design = DesignGains(o.design, o.protocol, graph, pinning, learned_linear, names);
  run.seconds["design"] = Since(t0);

  t0 = Clock::now();
  run.verify_learned = VerifyClosedLoop(ClosedLoopMatrix(graph, pinning, learned_linear, run.design, o.protocol));
  if (all_true_linear) {
    run.verify_true = VerifyClosedLoop(ClosedLoopMatrix(graph, pinning, true_linear, run.design, o.protocol));
  } else {
    run.verify_true = run.verify_learned;
    run.verify_true.message = "true dynamics are nonlinear: verified on the learned models' linear part";
  }
  run.seconds["verify"] = Since(t0);

  // Linear agents (true or learned) get a flat matrix-vector right-hand side; the general
  // evaluators serve nonlinear ones.
  auto linear_rhs = [](const LinearAgent& a) -> AgentRhs {
    const Eigen::Index n = a.A.rows(), k = a.B.cols();
    std::vector<double> ab(static_cast<size_t>(n * (n + k)));
    for (Eigen::Index r = 0; r < n; ++r) {
      for (Eigen::Index c = 0; c < n; ++c) ab[static_cast<size_t>(r * (n + k) + c)] = a.A(r, c);
      for (Eigen::Index c = 0; c < k; ++c) ab[static_cast<size_t>(r * (n + k) + n + c)] = a.B(r, c);
    }
    return [ab = std::move(ab), n, k](const double* x, const double* u, double* dx) {
      for (Eigen::Index r = 0; r < n; ++r) {
        const double* row = ab.data() + r * (n + k);
        double s = 0;
        for (Eigen::Index c = 0; c < n; ++c) s += row[c] * x[c];
        for (Eigen::Index c = 0; c < k; ++c) s += row[n + c] * u[c];
        dx[r] = s;
      }
    };
  };
  std::vector<AgentRhs> f_true, f_learned;
  for (size_t i = 0; i < N; ++i) {
    const AgentDynamics* d = &sc.agents[i].dynamics;
    if (d->type == AgentDynamics::Type::kLinear) {
      f_true.push_back(linear_rhs(true_linear[i]));
    } else {
      f_true.push_back([d](const double* x, const double* u, double* dx) { d->Evaluate(x, u, dx); });
    }
    const SparseModel* m = &learned[i];
    if (!learned_nonlinear[i]) {
      f_learned.push_back(linear_rhs(learned_linear[i]));
    } else {
      f_learned.push_back([m](const double* x, const double* u, double* dx) { m->Evaluate(x, u, dx); });
    }
  }
  run.system_true = MakeSystem(graph, pinning, run.design.r, run.design, o, learned_linear, std::move(f_true));
  run.system_learned = MakeSystem(graph, pinning, run.design.r, run.design, o, learned_linear, std::move(f_learned));
  std::vector<Eigen::VectorXd> x0;
  for (const auto& a : sc.agents) x0.push_back(a.x0);
  t0 = Clock::now();
  if (o.simulate_true) {
    run.true_run = SimulateNetwork(o.simulation, run.system_true, x0);
    run.metrics_true = ComputeMetrics(run.true_run, run.system_true);
  }
  if (o.simulate_learned) {
    run.learned_run = SimulateNetwork(o.simulation, run.system_learned, x0);
    run.metrics_learned = ComputeMetrics(run.learned_run, run.system_learned);
  }
  run.seconds["simulate"] = Since(t0);
  if (o.simulate_true && o.simulate_learned && !run.true_run.diverged && !run.learned_run.diverged) {
    run.learned_vs_true_max_abs = (run.true_run.x - run.learned_run.x).cwiseAbs().maxCoeff();
  }
  return run;
}

bool ControlRunResult::ok() const {
  return verify_true.stable && verify_learned.stable && !true_run.diverged && !learned_run.diverged;
}

std::string ControlRunResult::Problem() const {
  if (true_run.diverged) return "true dynamics: " + true_run.message;
  if (learned_run.diverged) return "learned dynamics: " + learned_run.message;
  if (!verify_true.stable) return "true dynamics: " + verify_true.message;
  if (!verify_learned.stable) return "learned dynamics: " + verify_learned.message;
  return "";
}

nlohmann::json ControlRunResult::Metrics(const Graph& graph, const std::vector<ScenarioAgent>& agents) const {
  nlohmann::json j;
  const bool tracking = system_true.protocol.protocol == Protocol::kTracking;
  j["feasible"] = design.condition_met && verify_true.stable && verify_learned.stable;
  j["design_condition_met"] = design.condition_met;
  j["closed_loop_stable"] = verify_true.stable && verify_learned.stable;
  j["margin"] = FiniteOrNull(design.margin);
  j["decay_rate_eig"] = FiniteOrNull(verify_true.decay_rate);
  j["decay_rate_eig_learned"] = FiniteOrNull(verify_learned.decay_rate);
  j["decay_rate_fit"] = FiniteOrNull(metrics_true.decay_rate_fit);
  j["disagreement_ratio"] = FiniteOrNull(metrics_true.disagreement_ratio);
  j["settling_time"] = FiniteOrNull(metrics_true.settling_time);
  j["tracking_error"] = tracking ? FiniteOrNull(metrics_true.tracking_error) : nlohmann::json(nullptr);
  j["steady_offset"] = tracking ? FiniteOrNull(metrics_true.offset) : nlohmann::json(nullptr);
  if (tracking) {
    // |C x_i - x_0| of every agent at the end of the run (true dynamics).
    nlohmann::json per_agent = nlohmann::json::object();
    const Eigen::Index last = true_run.t.size() - 1;
    for (size_t i = 0; i < agents.size() && i < 1000 && last >= 0; ++i) {
      double e = 0;
      for (int c : system_true.controlled)
        e = std::max(e, std::abs(true_run.x(last, static_cast<Eigen::Index>(i) * system_true.n + c) - system_true.protocol.reference));
      per_agent[agents[i].name] = FiniteOrNull(e);
    }
    j["tracking_error_per_agent"] = per_agent;
  }
  j["tracking_error_learned"] = tracking ? FiniteOrNull(metrics_learned.tracking_error) : nlohmann::json(nullptr);
  j["learned_vs_true_max_abs"] = FiniteOrNull(learned_vs_true_max_abs);
  j["control_effort"] = FiniteOrNull(true_run.control_effort);
  j["coupling"] = design.coupling;
  j["graph_eigenvalue"] = design.lambda;
  j["design_message"] = design.message;
  j["verification"] = {{"true", verify_true.message}, {"learned", verify_learned.message}};
  j["graph"] = {{"nodes", graph.num_nodes()}, {"edges", graph.NumEdges()}, {"directed", graph.directed()}};
  nlohmann::json gains = nlohmann::json::object();
  const size_t shown = std::min<size_t>(agents.size(), 1000);
  for (size_t i = 0; i < shown; ++i) {
    nlohmann::json g = nlohmann::json::array();
    const auto& K = design.K[i];
    for (Eigen::Index r = 0; r < K.rows(); ++r)
      for (Eigen::Index c = 0; c < K.cols(); ++c) g.push_back(K(r, c));
    gains[agents[i].name] = g;
  }
  j["gains"] = gains;
  if (design.integral_gain.size()) j["integral_gains_first"] = design.integral_gain.head(std::min<Eigen::Index>(design.integral_gain.size(), 10));
  j["seconds"] = seconds;
  return j;
}

void WriteTrajectories(const std::string& path, const ControlRunResult& run, const Scenario& sc) {
  const auto& tt = run.true_run;
  const auto& tl = run.learned_run;
  const Eigen::Index R = std::max(tt.t.size(), tl.t.size());
  const auto& t = tt.t.size() == R ? tt.t : tl.t;
  WriteFileAtomically(path, [&](std::ostream& out) {
    std::string line = "t";
    if (tt.t.size()) line += ",disagreement.true";
    if (tl.t.size()) line += ",disagreement.learned";
    for (const char* which : {"true", "learned"}) {
      const auto& tr = std::string(which) == "true" ? tt : tl;
      if (tr.t.size() == 0) continue;
      for (const auto& a : sc.agents) {
        for (const auto& s : a.states) line += fmt::format(",{}.{}.{}", a.name, s, which);
        for (const auto& u : a.inputs) line += fmt::format(",{}.{}.{}", a.name, u, which);
      }
    }
    out << line << '\n';
    for (Eigen::Index r = 0; r < R; ++r) {
      line = fmt::format("{:.10g}", t[r]);
      for (const auto* tr : {&tt, &tl}) {
        if (tr->t.size() == 0) continue;
        line += r < tr->t.size() ? fmt::format(",{:.10g}", tr->disagreement[r]) : ",";
      }
      for (const auto* tr : {&tt, &tl}) {
        if (tr->t.size() == 0) continue;
        const Eigen::Index n = run.system_true.n, k = run.system_true.k;
        for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(sc.agents.size()); ++i) {
          for (Eigen::Index c = 0; c < n; ++c) line += r < tr->t.size() ? fmt::format(",{:.10g}", tr->x(r, i * n + c)) : ",";
          for (Eigen::Index c = 0; c < k; ++c) line += r < tr->t.size() ? fmt::format(",{:.10g}", tr->u(r, i * k + c)) : ",";
        }
      }
      line += '\n';
      out << line;
    }
  });
}

}  // namespace mfdc::cli
