#include "graphs/consensus_design.h"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <optional>
#include <vector>

#include "core/error.h"
#include "core/parallel_for.h"
#include "graphs/laplacian_spectrum.h"
#include "graphs/linear_network.h"
#include "solvers/dense_eigenvalues.h"
#include "solvers/lmi.h"
#include "solvers/riccati.h"
#include "solvers/rightmost_arnoldi.h"

namespace mfdc {

bool GainDesignOptions::IsValid(std::string* error) const {
  if (!(q > 0 && std::isfinite(q)))
    return Refuse(error, fmt::format("GainDesignOptions::q = {}: expected a finite number > 0", q));
  if (!(r > 0 && std::isfinite(r)))
    return Refuse(error, fmt::format("GainDesignOptions::r = {}: expected a finite number > 0", r));
  // Above 1e6 the coupling c = factor / (2 lambda) of a weakly connected graph overflows the gains.
  if (!(coupling_factor > 0 && coupling_factor <= 1e6)) {
    return Refuse(error, fmt::format("GainDesignOptions::coupling_factor = {}: expected a number in (0, 1e6]", coupling_factor));
  }
  if (method == GainDesignMethod::kGiven && (given_gain.size() == 0 || !given_gain.allFinite())) {
    return Refuse(error, "GainDesignOptions::given_gain: expected finite numbers K1,K2,...");
  }
  return true;
}

std::vector<int> ControlledStates(const Eigen::Ref<const Eigen::MatrixXd>& B) {
  std::vector<int> c;
  for (Eigen::Index i = 0; i < B.rows(); ++i)
    if (B.row(i).cwiseAbs().maxCoeff() > 0) c.push_back(static_cast<int>(i));
  return c;
}

namespace {

// The graph eigenvalue the coupling bound is set against.
double DesignEigenvalue(const Graph& graph, const Eigen::Ref<const Eigen::VectorXd>& pinning,
                        Protocol protocol, LaplacianSpectrum* spectrum) {
  if (protocol == Protocol::kTracking) {
    *spectrum = ComputeLaplacianSpectrum(graph, pinning);
    return spectrum->pinned_min_eigenvalue;
  }
  *spectrum = ComputeLaplacianSpectrum(graph);
  return spectrum->beta;
}

}  // namespace

Eigen::MatrixXd RiccatiSolution(const LinearAgent& a, const GainDesignOptions& options, const std::string& name) {
  const Eigen::Index n = a.A.rows(), k = a.B.cols();
  RiccatiSummary s;
  Eigen::MatrixXd P;
  if (!SolveContinuousRiccati(RiccatiOptions{}, a.A, a.B, options.q * Eigen::MatrixXd::Identity(n, n),
                              options.r * Eigen::MatrixXd::Identity(k, k), &P, &s)) {
    throw InputError(fmt::format("agent '{}': no stabilizing Riccati solution ({}); is it controllable?", name, s.message));
  }
  return P;
}

Eigen::MatrixXd RiccatiGain(const LinearAgent& a, const Eigen::Ref<const Eigen::MatrixXd>& P, const GainDesignOptions& options,
                            double coupling) {
  return (coupling / options.r) * (a.B.transpose() * P);
}

double RiccatiMargin(const LinearAgent& a, const Eigen::Ref<const Eigen::MatrixXd>& P, const GainDesignOptions& options,
                     double coupling, double lambda) {
  const Eigen::MatrixXd lhs =
      a.A.transpose() * P + P * a.A - (2 * coupling * lambda / options.r) * (P * a.B * a.B.transpose() * P);
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(0.5 * (lhs + lhs.transpose())).eigenvalues().maxCoeff();
}

std::string RiccatiMessage(const GainDesignOptions& options, double coupling, double lambda) {
  return fmt::format("riccati: c = {:.6g} = {:g} / (2 x {:.6g}), Q = {:g} I, R = {:g} I{}", coupling, options.coupling_factor,
                     lambda, options.q, options.r, options.common_gain ? ", one common P" : ", P_i per agent");
}

namespace {

// The LQI weight of the integral state when none is given and none is chosen.
constexpr double kDefaultIntegralWeight = 100;

// P of A^T P + P A - P B R^-1 B^T P + Q = 0, or InputError naming the agent.
Eigen::MatrixXd StabilizingRiccati(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& Q, double r,
                                   const std::string& name) {
  RiccatiSummary s;
  Eigen::MatrixXd P;
  if (!SolveContinuousRiccati(RiccatiOptions{}, A, B, Q, r * Eigen::MatrixXd::Identity(B.cols(), B.cols()), &P, &s)) {
    throw InputError(fmt::format("agent '{}': no stabilizing Riccati solution ({}); is it controllable?", name, s.message));
  }
  return P;
}

// The LQI augmentation of one agent: ([A 0; C 0], [B; 0]) with zeta' = C e, C the controlled row.
LinearAgent Augmented(const LinearAgent& a, int controlled) {
  const Eigen::Index n = a.A.rows(), k = a.B.cols();
  LinearAgent g{Eigen::MatrixXd::Zero(n + 1, n + 1), Eigen::MatrixXd::Zero(n + 1, k)};
  g.A.topLeftCorner(n, n) = a.A;
  g.A(n, controlled) = 1.0;
  g.B.topRows(n) = a.B;
  return g;
}

GainDesign DesignGainsOnSpectrum(const GainDesignOptions& options, const ProtocolOptions& protocol, const Graph& graph,
                                 const LaplacianSpectrum& spectrum, double lambda, const std::vector<LinearAgent>& agents,
                                 const std::vector<std::string>& names) {
  const size_t N = agents.size();
  GainDesign d;
  d.K.resize(N);
  d.r = spectrum.r.size() == graph.num_nodes()
            ? spectrum.r
            : Eigen::VectorXd::Constant(graph.num_nodes(), 1.0 / static_cast<double>(graph.num_nodes()));
  d.lambda = lambda;
  d.lambda_2 = spectrum.lambda_2;
  d.lambda_max = spectrum.lambda_max;
  const Eigen::Index n = agents[0].A.rows(), k = agents[0].B.cols();
  const bool integral = protocol.integral;
  int controlled = 0;
  if (integral) {
    const auto c = ControlledStates(agents[0].B);
    if (k != 1 || c.size() != 1) {
      throw InputError(fmt::format("integral action (LQI) takes agents with one input driving one state; these have {} inputs "
                                   "driving {} states",
                                   k, c.size()));
    }
    if (options.method != GainDesignMethod::kRiccati) {
      throw InputError("integral action is designed by LQI on the Riccati design: use it with the riccati design");
    }
    controlled = c[0];
  }
  switch (options.method) {
    case GainDesignMethod::kGiven: {
      if (options.given_gain.size() != n * k) {
        throw InputError(fmt::format("GainDesignOptions::given_gain has {} entries, expected {} (k x n = {} x {})",
                                     options.given_gain.size(), n * k, k, n));
      }
      const Eigen::MatrixXd K =
          Eigen::Map<const Eigen::MatrixXd>(options.given_gain.data(), n, k).transpose();
      for (auto& Ki : d.K) Ki = K;
      d.coupling = 1.0;
      d.condition_met = true;  // nothing to check but the closed loop itself
      d.margin = 0;
      d.message = "given gain";
      break;
    }
    case GainDesignMethod::kRiccati: {
      d.coupling = options.coupling_factor / (2 * d.lambda);
      // With integral action every agent is designed augmented (LQI), Q = diag(q I, w).
      std::vector<LinearAgent> design(N);
      for (size_t i = 0; i < N; ++i) design[i] = integral ? Augmented(agents[i], controlled) : agents[i];
      const Eigen::Index m = design[0].A.rows();
      Eigen::MatrixXd Q = options.q * Eigen::MatrixXd::Identity(m, m);
      if (integral) Q(n, n) = protocol.integral_weight > 0 ? protocol.integral_weight : kDefaultIntegralWeight;
      std::vector<Eigen::MatrixXd> P(N);
      if (options.common_gain) {
        LinearAgent mean{Eigen::MatrixXd::Zero(m, m), Eigen::MatrixXd::Zero(m, k)};
        for (const auto& a : design) {
          mean.A += a.A / static_cast<double>(N);
          mean.B += a.B / static_cast<double>(N);
        }
        const Eigen::MatrixXd Pc = StabilizingRiccati(mean.A, mean.B, Q, options.r, "mean of the agents");
        for (auto& Pi : P) Pi = Pc;
      } else {
        parallel_for_rethrowing(0, static_cast<std::int64_t>(N), [&](std::int64_t i) {
          const size_t a = static_cast<size_t>(i);
          P[a] = StabilizingRiccati(design[a].A, design[a].B, Q, options.r, names[a]);
        }, /*dynamic=*/false, /*serial_below=*/256);
      }
      if (integral) d.integral_gain.resize(static_cast<Eigen::Index>(N));
      Eigen::VectorXd margins(static_cast<Eigen::Index>(N));
      parallel_for(0, static_cast<std::int64_t>(N), [&](std::int64_t i) {
        const size_t a = static_cast<size_t>(i);
        const Eigen::MatrixXd Ki = RiccatiGain(design[a], P[a], options, d.coupling);
        d.K[a] = Ki.leftCols(n);
        if (integral) d.integral_gain[i] = Ki(0, n);
        margins[i] = RiccatiMargin(design[a], P[a], options, d.coupling, d.lambda);
      }, /*dynamic=*/false, /*serial_below=*/256);
      d.margin = N ? margins.maxCoeff() : -std::numeric_limits<double>::infinity();
      d.condition_met = d.margin < 0;
      d.message = RiccatiMessage(options, d.coupling, d.lambda) +
                  (integral ? fmt::format(", LQI (integral weight {:g})", Q(n, n)) : "");
      break;
    }
    case GainDesignMethod::kPaper16: {
      std::vector<Eigen::MatrixXd> A;
      for (const auto& a : agents) A.push_back(a.A);
      const Paper16Summary res =
          SolvePaper16Lmi(Paper16Options{}, A, agents[0].B, spectrum.beta, spectrum.eta_0);
      d.coupling = 1.0;
      d.margin = res.margin;
      d.condition_met = res.feasible;
      d.message = fmt::format("paper16 (beta = {:.6g}, eta_0 = {:.6g}): {}", spectrum.beta,
                              spectrum.eta_0, res.message);
      for (auto& Ki : d.K) Ki = res.K.size() ? res.K : Eigen::MatrixXd::Zero(k, n);
      break;
    }
  }
  return d;
}

// Checks what DesignGains and DesignVerifiedGains share; returns the open-loop design for
// Protocol::kNone (else nothing) and fills the spectrum and the eigenvalue of the coupling bound.
bool PrepareDesign(const GainDesignOptions& options, const ProtocolOptions& protocol, const Graph& graph,
                   const Eigen::Ref<const Eigen::VectorXd>& pinning, const std::vector<LinearAgent>& agents,
                   const std::vector<std::string>& names, GainDesign* open_loop, LaplacianSpectrum* spectrum,
                   double* lambda) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  const size_t N = agents.size();
  if (static_cast<Eigen::Index>(N) != graph.num_nodes()) {
    throw InputError(fmt::format("the graph has {} nodes but there are {} agents", graph.num_nodes(), N));
  }
  if (protocol.protocol == Protocol::kNone) {
    open_loop->K.resize(N);
    open_loop->r = Eigen::VectorXd::Constant(graph.num_nodes(), 1.0 / static_cast<double>(graph.num_nodes()));
    for (size_t i = 0; i < N; ++i) open_loop->K[i] = Eigen::MatrixXd::Zero(agents[i].B.cols(), agents[i].A.rows());
    open_loop->condition_met = true;
    open_loop->message = "open loop: no gains";
    return true;
  }
  const Eigen::Index n = agents[0].A.rows(), k = agents[0].B.cols();
  for (size_t i = 0; i < N; ++i) {
    if (agents[i].A.rows() != n || agents[i].B.rows() != n || agents[i].B.cols() != k) {
      throw InputError(fmt::format(
          "agent '{}' has {} states and {} inputs, agent '{}' has {} and {}: a network needs "
          "agents of one shape",
          names[i], agents[i].A.rows(), agents[i].B.cols(), names[0], n, k));
    }
  }
  *lambda = DesignEigenvalue(graph, pinning, protocol.protocol, spectrum);
  return false;
}

}  // namespace

GainDesign DesignGains(const GainDesignOptions& options, const ProtocolOptions& protocol,
                       const Graph& graph, const Eigen::Ref<const Eigen::VectorXd>& pinning,
                       const std::vector<LinearAgent>& agents,
                       const std::vector<std::string>& names) {
  GainDesign open_loop;
  LaplacianSpectrum spectrum;
  double lambda = 0;
  if (PrepareDesign(options, protocol, graph, pinning, agents, names, &open_loop, &spectrum, &lambda)) return open_loop;
  return DesignGainsOnSpectrum(options, protocol, graph, spectrum, lambda, agents, names);
}

GainDesign DesignVerifiedGains(const GainDesignOptions& options, const ProtocolOptions& protocol, const Graph& graph,
                               const Eigen::Ref<const Eigen::VectorXd>& pinning, const std::vector<LinearAgent>& agents,
                               const std::vector<std::string>& names, const DesignCheck& reject) {
  GainDesign open_loop;
  LaplacianSpectrum spectrum;
  double lambda = 0;
  // A try that is verified stable and not rejected; its message says why not otherwise.
  auto accepted = [&](GainDesign* d) {
    if (!d->verification.verified_stable()) return false;
    if (!reject) return true;
    const std::string why = reject(*d);
    if (why.empty()) return true;
    d->verification.message += "; rejected: " + why;
    return false;
  };
  // Each try's Arnoldi run is kept short (100 rounds; 150 of the smaller basis matrix-free): an
  // inconclusive try moves on to the next.
  // Beyond the dense check the loop without integral states is applied matrix-free by the network
  // kernels (graphs/linear_network.h): at 10^6 agents that saves assembling 1.6e7 non-zeros
  // twice (triplets, then by rows for parallel products).
  const bool matrix_free = !protocol.integral && !agents.empty() && graph.num_nodes() * agents[0].A.rows() > 3000;
  auto verify = [&](GainDesign* d) {
    if (matrix_free) {
      ArnoldiOptions o;
      o.ncv = 20;
      o.max_restarts = 150;
      d->verification = VerifyClosedLoop(ClosedLoopNetwork(graph, pinning, agents, *d, protocol), o);
    } else {
      d->verification = VerifyClosedLoop(ClosedLoopMatrix(graph, pinning, agents, *d, protocol), 3000, 100);
    }
  };
  if (PrepareDesign(options, protocol, graph, pinning, agents, names, &open_loop, &spectrum, &lambda)) {
    verify(&open_loop);
    open_loop.condition_met = open_loop.verification.verified_stable();
    return open_loop;
  }
  if (options.method != GainDesignMethod::kRiccati) {
    GainDesign d = DesignGainsOnSpectrum(options, protocol, graph, spectrum, lambda, agents, names);
    verify(&d);
    d.condition_met = d.condition_met && accepted(&d);
    return d;
  }
  std::vector<std::string> attempts;
  if (protocol.integral && protocol.integral_weight <= 0) {
    // The integral weight chosen by the closed loop: the largest verified decay rate.
    GainDesign best;
    bool found = false;
    for (double w : {1.0, 10.0, 100.0, 1000.0}) {
      ProtocolOptions p = protocol;
      p.integral_weight = w;
      GainDesign d = DesignGainsOnSpectrum(options, p, graph, spectrum, lambda, agents, names);
      verify(&d);
      attempts.push_back(fmt::format("integral weight {:g}: {}", w, d.verification.message));
      if (accepted(&d) && (!found || d.verification.decay_rate > best.verification.decay_rate)) {
        best = std::move(d);
        found = true;
      }
    }
    if (found) {
      best.condition_met = true;
      best.attempts = std::move(attempts);
      best.message += fmt::format(" (the weight of 1, 10, 100 and 1000 with the largest decay rate)");
      return best;
    }
  }
  GainDesign inconclusive;  // the first design whose check proved nothing either way
  bool have_inconclusive = false;
  for (double scale : {1.0, 1e-1, 1e-2, 1e-3, 1e-4}) {
    std::optional<GainDesign> chosen;  // the first verified form at this coupling
    std::string other_form;            // the other form's verified decay rate, for the message
    std::size_t tries_before = 0;      // attempts before the chosen one
    for (bool common : {options.common_gain, !options.common_gain}) {
      GainDesignOptions o = options;
      o.coupling_factor *= scale;
      o.common_gain = common;
      GainDesign d = DesignGainsOnSpectrum(o, protocol, graph, spectrum, lambda, agents, names);
      verify(&d);
      const bool ok = accepted(&d);
      const char* form = common ? "one common P" : "P_i per agent";
      attempts.push_back(fmt::format("{}, coupling factor {:g}: {}", form, o.coupling_factor, d.verification.message));
      if (ok && chosen) {
        other_form = fmt::format("; {} decays at {:.4g}", form, d.verification.decay_rate);
      } else if (ok) {
        chosen = std::move(d);
        tries_before = attempts.size() - 1;
        // The other form is checked too, for comparison, only where that is cheap (the dense
        // check): beyond, a second Arnoldi run would cost as much as the first.
        if (chosen->verification.method == "dense") continue;
        break;
      } else if (!have_inconclusive && !reject && d.verification.method == "arnoldi-unconverged" && d.verification.stable) {
        inconclusive = d;
        have_inconclusive = true;
      }
    }
    if (chosen) {
      GainDesign& d = *chosen;
      d.condition_met = true;
      d.attempts = std::move(attempts);
      if (tries_before > 0) {
        d.message += fmt::format(" (chosen after {} designs{})", tries_before,
                                 reject ? " not verified stable or not accepted" : " whose closed loop was not verified stable");
      }
      if (!other_form.empty()) d.message += fmt::format("; decay rate {:.4g}{}", d.verification.decay_rate, other_form);
      return std::move(d);
    }
  }
  if (have_inconclusive) {
    inconclusive.condition_met = false;
    inconclusive.attempts = std::move(attempts);
    inconclusive.message += "; no design could be verified stable, this one was not shown unstable";
    return inconclusive;
  }
  throw NumericalError(fmt::format("no Riccati design gives a closed loop verified stable{} on these models ({} tried, coupling "
                                   "factor {:g} down to {:g}, P_i per agent and common); the first: {}; the last: {}",
                                   reject ? " and accepted" : "", attempts.size(), options.coupling_factor,
                                   options.coupling_factor * 1e-4, attempts.front(), attempts.back()));
}

void SteadyState(const LinearAgent& agent, const std::vector<int>& controlled, double x0,
                 Eigen::VectorXd* x_star, Eigen::VectorXd* u_star) {
  const Eigen::Index n = agent.A.rows(), k = agent.B.cols(),
                     q = static_cast<Eigen::Index>(controlled.size());
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n + q, n + k);
  M.topLeftCorner(n, n) = agent.A;
  M.topRightCorner(n, k) = agent.B;
  for (Eigen::Index c = 0; c < q; ++c) M(n + c, controlled[static_cast<size_t>(c)]) = 1.0;
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(n + q);
  rhs.tail(q).setConstant(x0);
  const auto qr = M.colPivHouseholderQr();
  if (qr.rank() < n + k)
    throw NumericalError("agent has no unique steady state holding the reference (feedforward)");
  const Eigen::VectorXd s = qr.solve(rhs);
  if ((M * s - rhs).norm() > 1e-9 * (1 + std::abs(x0)))
    throw NumericalError("no steady state holds the reference (feedforward)");
  *x_star = s.head(n);
  *u_star = s.tail(k);
}

Eigen::SparseMatrix<double> ClosedLoopMatrix(const Graph& graph,
                                             const Eigen::Ref<const Eigen::VectorXd>& pinning,
                                             const std::vector<LinearAgent>& agents,
                                             const GainDesign& design,
                                             const ProtocolOptions& protocol) {
  const Eigen::Index N = graph.num_nodes();
  const Eigen::Index n = agents[0].A.rows();
  const auto controlled = ControlledStates(agents[0].B);
  const bool integral = protocol.integral && protocol.protocol != Protocol::kNone;
  const Eigen::Index q = integral ? static_cast<Eigen::Index>(controlled.size()) : 0;
  const Eigen::Index s = n + q;
  const bool coupled = protocol.protocol != Protocol::kNone;
  const bool tracking = protocol.protocol == Protocol::kTracking;
  const auto& adj = graph.adjacency();
  const Eigen::VectorXd deg = graph.InDegrees();
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(static_cast<size_t>(N * s * s + (coupled ? adj.nonZeros() * s * s : 0)));
  for (Eigen::Index i = 0; i < N; ++i) {
    const auto& a = agents[static_cast<size_t>(i)];
    const double gi = tracking ? pinning[i] : 0.0;
    Eigen::MatrixXd diag = a.A;
    Eigen::MatrixXd BK;
    if (coupled) {
      BK = a.B * design.K[static_cast<size_t>(i)];
      diag -= (deg[i] + gi) * BK;
    }
    for (Eigen::Index r = 0; r < n; ++r)
      for (Eigen::Index c = 0; c < n; ++c)
        if (diag(r, c) != 0) t.emplace_back(i * s + r, i * s + c, diag(r, c));
    if (integral) {
      // dx_i/dt gains B_i k_I z_i; dz_i/dt = sum_j a_ij C (x_j - x_i) - g_i C x_i (+ g_i x_0).
      for (Eigen::Index r = 0; r < n; ++r)
        for (Eigen::Index c = 0; c < q; ++c)
          if (a.B(r, 0) != 0)
            t.emplace_back(i * s + r, i * s + n + c, a.B(r, 0) * design.integral_gain[i]);
      for (Eigen::Index c = 0; c < q; ++c)
        t.emplace_back(i * s + n + c, i * s + controlled[static_cast<size_t>(c)], -(deg[i] + gi));
    }
    if (!coupled) continue;
    for (Graph::Adjacency::InnerIterator it(adj, i); it; ++it) {
      const Eigen::Index j = it.col();
      for (Eigen::Index r = 0; r < n; ++r)
        for (Eigen::Index c = 0; c < n; ++c)
          if (BK(r, c) != 0) t.emplace_back(i * s + r, j * s + c, it.value() * BK(r, c));
      for (Eigen::Index c = 0; c < q; ++c)
        t.emplace_back(i * s + n + c, j * s + controlled[static_cast<size_t>(c)], it.value());
    }
  }
  Eigen::SparseMatrix<double> A(N * s, N * s);
  A.setFromTriplets(t.begin(), t.end());
  return A;
}

ClosedLoopVerification VerifyClosedLoopOperator(Eigen::Index dim, const std::function<void(const double*, double*)>& apply,
                                                const ArnoldiOptions& o) {
  ClosedLoopVerification v;
  if (dim <= o.dense_max) {
    Eigen::MatrixXd M(dim, dim);
    Eigen::VectorXd e = Eigen::VectorXd::Zero(dim);
    for (Eigen::Index c = 0; c < dim; ++c) {
      e[c] = 1;
      apply(e.data(), M.col(c).data());
      e[c] = 0;
    }
    v.eigenvalues = DenseEigenvalues(M);
    std::sort(v.eigenvalues.begin(), v.eigenvalues.end(),
              [](const std::complex<double>& a, const std::complex<double>& b) { return a.real() > b.real(); });
    v.rightmost_real = v.eigenvalues.real().maxCoeff();
    v.method = "dense";
    v.decay_rate = -v.rightmost_real;
    v.stable = v.rightmost_real < 0;
    v.message = fmt::format("closed loop {}: rightmost eigenvalue real part {:.6g} (dense)", v.stable ? "stable" : "UNSTABLE",
                            v.rightmost_real);
    return v;
  }
  RightmostArnoldiOptions ao;
  ao.krylov_dimension = o.ncv;
  ao.max_restarts = o.max_restarts;
  ao.tolerance = o.tolerance;
  ao.pairs = o.nev;
  RightmostArnoldiSummary summary;
  ComputeRightmostEigenvalues(ao, dim, apply, &summary);
  // A pair counts as an eigenvalue when its residual on the operator is at most
  // 1e-6 max(1, |lambda|); the rightmost must have converged for the check to be conclusive.
  std::vector<std::complex<double>> verified;
  bool unstable_proof = false;  // a verified eigenvalue right of the axis by more than its residual
  for (Eigen::Index k = 0; k < summary.ritz_values.size(); ++k) {
    const std::complex<double> lambda = summary.ritz_values[k];
    if (summary.residuals[k] > 1e-6 * std::max(1.0, std::abs(lambda))) continue;
    verified.push_back(lambda);
    unstable_proof = unstable_proof || lambda.real() > summary.residuals[k];
  }
  v.eigenvalues = Eigen::Map<const Eigen::VectorXcd>(verified.data(), static_cast<Eigen::Index>(verified.size()));
  // The summary's pairs come by decreasing real part, so the first verified one is the rightmost.
  v.rightmost_real = verified.empty() ? std::numeric_limits<double>::quiet_NaN() : verified.front().real();
  v.decay_rate = -v.rightmost_real;
  if (summary.converged() || unstable_proof) {
    v.method = "arnoldi";
    v.stable = v.rightmost_real < 0;
    v.message = fmt::format("closed loop {}: rightmost {}eigenvalue real part {:.6g} (arnoldi, {} operator products)",
                            v.stable ? "stable" : "UNSTABLE", summary.converged() ? "" : "verified ", v.rightmost_real,
                            summary.operator_products);
    if (!summary.converged()) v.message += "; the rightmost Ritz value did not converge, so the rightmost may lie further right";
    return v;
  }
  v.method = "arnoldi-unconverged";
  v.stable = !(v.rightmost_real >= 0);
  v.message = fmt::format("closed loop not verified on {} states: {}; {}", dim, summary.message,
                          verified.empty() ? std::string("no eigenvalue verified")
                                           : fmt::format("rightmost verified eigenvalue real part {:.6g}", v.rightmost_real));
  return v;
}

ClosedLoopVerification VerifyClosedLoop(const Eigen::SparseMatrix<double>& A_cl, Eigen::Index dense_max, Eigen::Index max_restarts) {
  ArnoldiOptions o;
  o.ncv = 30;
  o.max_restarts = max_restarts;
  o.tolerance = 1e-8;
  o.dense_max = dense_max;
  if (A_cl.rows() <= dense_max) {
    return VerifyClosedLoopOperator(
        A_cl.rows(), [&](const double* x, double* y) {
          Eigen::Map<Eigen::VectorXd>(y, A_cl.rows()) = A_cl * Eigen::Map<const Eigen::VectorXd>(x, A_cl.cols());
        },
        o);
  }
  // By rows, so that the products run in parallel over blocks of rows.
  const Eigen::SparseMatrix<double, Eigen::RowMajor> rows = A_cl;
  return VerifyClosedLoopOperator(
      rows.rows(),
      [&](const double* x, double* y) {
        const Eigen::Map<const Eigen::VectorXd> in(x, rows.cols());
        parallel_for_blocks(rows.rows(), 1 << 14, [&](Eigen::Index start, Eigen::Index count) {
          Eigen::Map<Eigen::VectorXd>(y + start, count).noalias() = rows.middleRows(start, count) * in;
        });
      },
      o);
}

}  // namespace mfdc
