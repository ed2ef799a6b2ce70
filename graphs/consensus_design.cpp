#include "graphs/consensus_design.h"

#include <Spectra/GenEigsSolver.h>
#include <Spectra/MatOp/SparseGenMatProd.h>
#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>

#include "core/error.h"
#include "graphs/laplacian_spectrum.h"
#include "solvers/lmi.h"
#include "solvers/riccati.h"

namespace mfdc {

Protocol ParseProtocol(const std::string& name) {
  if (name == "none") return Protocol::kNone;
  if (name == "consensus") return Protocol::kConsensus;
  if (name == "tracking") return Protocol::kTracking;
  throw InputError(fmt::format("--protocol {}: expected none, consensus or tracking", name));
}

GainDesignMethod ParseGainDesign(const std::string& name) {
  if (name == "riccati") return GainDesignMethod::kRiccati;
  if (name == "paper16") return GainDesignMethod::kPaper16;
  throw InputError(fmt::format("--design {}: expected riccati or paper16", name));
}

bool GainDesignOptions::IsValid(std::string* error) const {
  auto fail = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (!(q > 0 && std::isfinite(q)))
    return fail(fmt::format("q = {}: expected a finite number > 0", q));
  if (!(r > 0 && std::isfinite(r)))
    return fail(fmt::format("r = {}: expected a finite number > 0", r));
  if (!(coupling_factor > 0 && std::isfinite(coupling_factor))) {
    return fail(fmt::format("coupling-factor = {}: expected a finite number > 0", coupling_factor));
  }
  if (method == GainDesignMethod::kGiven && (given_gain.size() == 0 || !given_gain.allFinite())) {
    return fail("gain: expected finite numbers K1,K2,...");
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

GainDesign DesignGains(const GainDesignOptions& options, const ProtocolOptions& protocol,
                       const Graph& graph, const Eigen::Ref<const Eigen::VectorXd>& pinning,
                       const std::vector<LinearAgent>& agents,
                       const std::vector<std::string>& names) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError("--" + error);
  const size_t N = agents.size();
  if (static_cast<Eigen::Index>(N) != graph.num_nodes()) {
    throw InputError(
        fmt::format("the graph has {} nodes but there are {} agents", graph.num_nodes(), N));
  }
  GainDesign d;
  d.K.resize(N);
  d.r = Eigen::VectorXd::Constant(graph.num_nodes(), 1.0 / static_cast<double>(graph.num_nodes()));
  if (protocol.protocol == Protocol::kNone) {
    for (size_t i = 0; i < N; ++i)
      d.K[i] = Eigen::MatrixXd::Zero(agents[i].B.cols(), agents[i].A.rows());
    d.condition_met = true;
    d.message = "open loop: no gains";
    return d;
  }
  LaplacianSpectrum spectrum;
  d.lambda = DesignEigenvalue(graph, pinning, protocol.protocol, &spectrum);
  if (spectrum.r.size() == graph.num_nodes()) d.r = spectrum.r;
  const Eigen::Index n = agents[0].A.rows(), k = agents[0].B.cols();
  for (size_t i = 0; i < N; ++i) {
    if (agents[i].A.rows() != n || agents[i].B.rows() != n || agents[i].B.cols() != k) {
      throw InputError(fmt::format(
          "agent '{}' has {} states and {} inputs, agent '{}' has {} and {}: a network needs "
          "agents of one shape",
          names[i], agents[i].A.rows(), agents[i].B.cols(), names[0], n, k));
    }
  }
  switch (options.method) {
    case GainDesignMethod::kGiven: {
      if (options.given_gain.size() != n * k) {
        throw InputError(fmt::format("--gain has {} entries, expected {} (k x n = {} x {})",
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
      std::vector<Eigen::MatrixXd> P(N);
      if (options.common_gain) {
        LinearAgent mean{Eigen::MatrixXd::Zero(n, n), Eigen::MatrixXd::Zero(n, k)};
        for (const auto& a : agents) {
          mean.A += a.A / static_cast<double>(N);
          mean.B += a.B / static_cast<double>(N);
        }
        const Eigen::MatrixXd Pc = RiccatiSolution(mean, options, "mean of the agents");
        for (auto& Pi : P) Pi = Pc;
      } else {
        for (size_t i = 0; i < N; ++i) P[i] = RiccatiSolution(agents[i], options, names[i]);
      }
      d.margin = -std::numeric_limits<double>::infinity();
      for (size_t i = 0; i < N; ++i) {
        d.K[i] = RiccatiGain(agents[i], P[i], options, d.coupling);
        d.margin = std::max(d.margin, RiccatiMargin(agents[i], P[i], options, d.coupling, d.lambda));
      }
      d.condition_met = d.margin < 0;
      d.message = RiccatiMessage(options, d.coupling, d.lambda);
      break;
    }
    case GainDesignMethod::kPaper16: {
      std::vector<Eigen::MatrixXd> A;
      for (const auto& a : agents) A.push_back(a.A);
      const Paper16Result res =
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
  if (protocol.integral) {
    const auto controlled = ControlledStates(agents[0].B);
    d.integral_gain.resize(static_cast<Eigen::Index>(N));
    for (size_t i = 0; i < N; ++i) {
      // Static gain from u to the controlled variable, -C A^-1 B: the integrator then closes a
      // loop of bandwidth about integral_gain (1/s) whatever the agent's DC gain.
      const Eigen::VectorXd x = agents[i].A.fullPivLu().solve(agents[i].B.col(0));
      double dc = 0;
      for (int c : controlled) dc -= x[c];
      if (!std::isfinite(dc) || std::abs(dc) < 1e-12) {
        throw InputError(fmt::format(
            "agent '{}': no static gain from its input to its controlled variable; integral action "
            "cannot hold a reference",
            names[i]));
      }
      d.integral_gain[static_cast<Eigen::Index>(i)] = protocol.integral_gain / dc;
    }
  }
  return d;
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

ClosedLoopVerification VerifyClosedLoop(const Eigen::SparseMatrix<double>& A_cl,
                                        Eigen::Index dense_max) {
  ClosedLoopVerification v;
  const Eigen::Index dim = A_cl.rows();
  if (dim <= dense_max) {
    Eigen::EigenSolver<Eigen::MatrixXd> es(Eigen::MatrixXd(A_cl), false);
    if (es.info() != Eigen::Success)
      throw NumericalError("closed-loop eigenvalues: the dense eigensolver did not converge");
    v.rightmost_real = es.eigenvalues().real().maxCoeff();
    v.method = "dense";
  } else {
    Spectra::SparseGenMatProd<double> op(A_cl);
    const Eigen::Index nev = 4, ncv = 40;
    Spectra::GenEigsSolver<Spectra::SparseGenMatProd<double>> solver(op, nev, ncv);
    solver.init();
    solver.compute(Spectra::SortRule::LargestReal, 5000, 1e-10);
    if (solver.info() != Spectra::CompInfo::Successful) {
      throw NumericalError(fmt::format(
          "closed-loop eigenvalues: Arnoldi (Spectra) did not converge on the {} x {} closed loop",
          dim, dim));
    }
    v.rightmost_real = solver.eigenvalues().real().maxCoeff();
    v.method = "arnoldi";
  }
  v.decay_rate = -v.rightmost_real;
  v.stable = v.rightmost_real < 0;
  v.message = v.stable
                  ? fmt::format("closed loop stable: rightmost eigenvalue real part {:.6g} ({})",
                                v.rightmost_real, v.method)
                  : fmt::format("closed loop UNSTABLE: rightmost eigenvalue real part {:.6g} ({})",
                                v.rightmost_real, v.method);
  return v;
}

}  // namespace mfdc
