#include "graphs/network_simulation.h"

#include <fmt/format.h>

#include <cassert>
#include <cmath>

#include "core/error.h"
#include "core/parallel_for.h"

namespace mfdc {

bool NetworkSimulationOptions::IsValid(std::string* error) const {
  auto fail = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (!(t_end > 0 && std::isfinite(t_end)))
    return fail(fmt::format("t-end = {}: expected a finite number > 0", t_end));
  if (!(step > 0 && step <= t_end))
    return fail(fmt::format("step = {}: expected 0 < step <= t-end ({})", step, t_end));
  if (record_every < 1) return fail(fmt::format("every = {}: expected >= 1", record_every));
  return true;
}

namespace {

// Below this many agents one step is cheaper than waking the threads.
constexpr std::int64_t kSerialBelow = 4096;

struct NetworkRhs {
  const NetworkSystem& s;
  Eigen::Index N, n, k, q, stride;
  bool coupled, tracking, ff, integral;
  // Flat copies of what the inner loop reads, so one agent's input is a few contiguous loads:
  // the adjacency in CSR arrays, degrees + pinning, gains (k x n row-major), steady states.
  const int* outer = nullptr;
  const int* inner = nullptr;
  const double* weight = nullptr;
  std::vector<double> diagonal, gains, x_star, u_star;

  explicit NetworkRhs(const NetworkSystem& sys)
      : s(sys),
        N(sys.graph->num_nodes()),
        n(sys.n),
        k(sys.k),
        q(sys.protocol.integral && sys.protocol.protocol != Protocol::kNone ? static_cast<Eigen::Index>(sys.controlled.size())
                                                                            : 0),
        stride(n + q),
        coupled(sys.protocol.protocol != Protocol::kNone),
        tracking(sys.protocol.protocol == Protocol::kTracking),
        ff(!sys.x_star.empty()),
        integral(q > 0) {
    const auto& adj = sys.graph->adjacency();
    assert(adj.isCompressed());
    outer = adj.outerIndexPtr();
    inner = adj.innerIndexPtr();
    weight = adj.valuePtr();
    const Eigen::VectorXd degree = sys.graph->InDegrees();
    diagonal.resize(static_cast<size_t>(N));
    for (Eigen::Index i = 0; i < N; ++i) diagonal[static_cast<size_t>(i)] = degree[i] + (tracking ? sys.pinning[i] : 0.0);
    if (coupled) {
      gains.resize(static_cast<size_t>(N * k * n));
      for (Eigen::Index i = 0; i < N; ++i)
        for (Eigen::Index r = 0; r < k; ++r)
          for (Eigen::Index c = 0; c < n; ++c) gains[static_cast<size_t>((i * k + r) * n + c)] = sys.design.K[static_cast<size_t>(i)](r, c);
    }
    if (ff) {
      x_star.resize(static_cast<size_t>(N * n));
      u_star.resize(static_cast<size_t>(N * k));
      for (Eigen::Index i = 0; i < N; ++i) {
        for (Eigen::Index c = 0; c < n; ++c) x_star[static_cast<size_t>(i * n + c)] = sys.x_star[static_cast<size_t>(i)][c];
        for (Eigen::Index c = 0; c < k; ++c) u_star[static_cast<size_t>(i * k + c)] = sys.u_star[static_cast<size_t>(i)][c];
      }
    }
  }

  // u_i at state y (all agents), into u (k); e is scratch of size n.
  void Input(const double* y, Eigen::Index i, double* u, double* e) const {
    for (Eigen::Index c = 0; c < k; ++c) u[c] = 0;
    if (!coupled) return;
    const double* xi = y + i * stride;
    const double gi = tracking ? s.pinning[i] : 0.0;
    // e = sum_j a_ij (xt_j - xt_i) + g_i (ref - xt_i), xt = x - x* with feedforward.
    for (Eigen::Index c = 0; c < n; ++c) e[c] = 0;
    for (int p = outer[i]; p < outer[i + 1]; ++p) {
      const Eigen::Index j = inner[p];
      const double* xj = y + j * stride;
      const double w = weight[p];
      if (ff) {
        for (Eigen::Index c = 0; c < n; ++c) e[c] += w * (xj[c] - x_star[static_cast<size_t>(j * n + c)]);
      } else {
        for (Eigen::Index c = 0; c < n; ++c) e[c] += w * xj[c];
      }
    }
    const double di = diagonal[static_cast<size_t>(i)];
    for (Eigen::Index c = 0; c < n; ++c) e[c] -= di * (xi[c] - (ff ? x_star[static_cast<size_t>(i * n + c)] : 0.0));
    if (tracking && !ff) {
      for (int c : s.controlled) e[c] += gi * s.protocol.reference;
    }
    const double* K = gains.data() + i * k * n;
    for (Eigen::Index r = 0; r < k; ++r) {
      double v = ff ? u_star[static_cast<size_t>(i * k + r)] : 0.0;
      for (Eigen::Index c = 0; c < n; ++c) v += K[r * n + c] * e[c];
      u[r] = v;
    }
    if (integral) {
      for (Eigen::Index c = 0; c < q; ++c) u[0] += s.design.integral_gain[i] * xi[n + c];
    }
  }

  void operator()(const Eigen::VectorXd& y, Eigen::VectorXd& dy) const {
    parallel_for(
        0, N,
        [&](std::int64_t i) {
          double u[16], e[64];
          Input(y.data(), i, u, e);
          const double* xi = y.data() + i * stride;
          double* dxi = dy.data() + i * stride;
          s.f[static_cast<size_t>(i)](xi, u, dxi);
          if (integral) {
            const double gi = tracking ? s.pinning[i] : 0.0;
            const auto& adj = s.graph->adjacency();
            for (Eigen::Index c = 0; c < q; ++c) {
              const int v = s.controlled[static_cast<size_t>(c)];
              double z = 0;
              for (Graph::Adjacency::InnerIterator it(adj, i); it; ++it)
                z += it.value() * (y[it.col() * stride + v] - xi[v]);
              z += gi * (s.protocol.reference - xi[v]);
              dxi[n + c] = z;
            }
          }
        },
        false, kSerialBelow);
  }
};

// Consensus: ||eta||, eta_i = x_i - sum_j r_j x_j. Tracking: the error of the controlled
// variables from the reference, sqrt(sum_i |C x_i - x_0|^2) (the agents' other states settle at
// values their own dynamics fix, so they never agree).
double Disagreement(const Eigen::VectorXd& y, const NetworkSystem& s, Eigen::Index stride) {
  const Eigen::Index N = s.graph->num_nodes(), n = s.n;
  if (s.protocol.protocol == Protocol::kTracking) {
    double sum = 0;
    for (Eigen::Index i = 0; i < N; ++i)
      for (int c : s.controlled) sum += std::pow(y[i * stride + c] - s.protocol.reference, 2);
    return std::sqrt(sum);
  }
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(n);
  for (Eigen::Index i = 0; i < N; ++i) mean += s.r[i] * y.segment(i * stride, n);
  double sum = 0;
  for (Eigen::Index i = 0; i < N; ++i) sum += (y.segment(i * stride, n) - mean).squaredNorm();
  return std::sqrt(sum);
}

}  // namespace

NetworkTrajectory SimulateNetwork(const NetworkSimulationOptions& options,
                                  const NetworkSystem& system,
                                  const std::vector<Eigen::VectorXd>& x0) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError("--" + error);
  if (system.n > 64 || system.k > 16)
    throw InputError("network agents are limited to 64 states and 16 inputs");
  const NetworkRhs rhs(system);
  const Eigen::Index N = rhs.N, n = rhs.n, k = rhs.k, stride = rhs.stride;
  if (static_cast<Eigen::Index>(x0.size()) != N ||
      static_cast<Eigen::Index>(system.f.size()) != N) {
    throw InputError(fmt::format("{} initial states and {} agent models for {} graph nodes",
                                 x0.size(), system.f.size(), N));
  }
  Eigen::VectorXd y = Eigen::VectorXd::Zero(N * stride);
  for (Eigen::Index i = 0; i < N; ++i) y.segment(i * stride, n) = x0[static_cast<size_t>(i)];
  const auto steps = static_cast<Eigen::Index>(std::llround(options.t_end / options.step));
  const double h = options.t_end / static_cast<double>(steps);
  const Eigen::Index records = steps / options.record_every + 1;
  NetworkTrajectory out;
  out.t.resize(records);
  out.x.resize(records, N * n);
  out.u.resize(records, N * k);
  out.disagreement.resize(records);
  Eigen::VectorXd k1(y.size()), k2(y.size()), k3(y.size()), k4(y.size()), tmp(y.size());
  Eigen::VectorXd u(N * k);
  auto inputs = [&](const Eigen::VectorXd& state) {
    parallel_for(
        0, N,
        [&](std::int64_t i) {
          double e[64];
          rhs.Input(state.data(), i, u.data() + i * k, e);
        },
        false, kSerialBelow);
  };
  Eigen::Index rec = 0;
  for (Eigen::Index step = 0; step <= steps; ++step) {
    const bool record = step % options.record_every == 0;
    inputs(y);
    out.control_effort += (step < steps ? h : 0.0) * u.squaredNorm();
    if (record && rec < records) {
      out.t[rec] = static_cast<double>(step) * h;
      for (Eigen::Index i = 0; i < N; ++i)
        out.x.row(rec).segment(i * n, n) = y.segment(i * stride, n).transpose();
      out.u.row(rec) = u.transpose();
      out.disagreement[rec] = Disagreement(y, system, stride);
      ++rec;
    }
    if (step == steps) break;
    rhs(y, k1);
    tmp = y + 0.5 * h * k1;
    rhs(tmp, k2);
    tmp = y + 0.5 * h * k2;
    rhs(tmp, k3);
    tmp = y + h * k3;
    rhs(tmp, k4);
    y += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    if (!y.allFinite() || y.cwiseAbs().maxCoeff() > options.divergence_bound) {
      out.diverged = true;
      out.message = fmt::format("the network diverged at t = {:.6g} s (max |x| {:.3g} > {:.3g})",
                                static_cast<double>(step + 1) * h, y.cwiseAbs().maxCoeff(),
                                options.divergence_bound);
      out.t.conservativeResize(rec);
      out.x.conservativeResize(rec, Eigen::NoChange);
      out.u.conservativeResize(rec, Eigen::NoChange);
      out.disagreement.conservativeResize(rec);
      return out;
    }
  }
  out.message = fmt::format("simulated {} steps of {:g} s", steps, h);
  return out;
}

TrajectoryMetrics ComputeMetrics(const NetworkTrajectory& tr, const NetworkSystem& s) {
  TrajectoryMetrics m;
  const Eigen::Index R = tr.t.size();
  if (R < 2) return m;
  const double d0 = tr.disagreement[0];
  m.disagreement_ratio = d0 > 0 ? tr.disagreement[R - 1] / d0 : 0.0;
  // Least-squares slope of log ||eta|| over the second half of the run (early beats between modes
  // make the start a poor guide to the asymptotic rate).
  double st = 0, sl = 0, stt = 0, stl = 0;
  Eigen::Index cnt = 0;
  for (Eigen::Index r = R / 2; r < R; ++r) {
    if (!(tr.disagreement[r] > 0)) continue;
    const double t = tr.t[r], l = std::log(tr.disagreement[r]);
    st += t;
    sl += l;
    stt += t * t;
    stl += t * l;
    ++cnt;
  }
  const double denom = cnt * stt - st * st;
  m.decay_rate_fit = (cnt >= 2 && denom > 0) ? -(cnt * stl - st * sl) / denom : 0.0;
  m.settling_time = std::numeric_limits<double>::infinity();
  for (Eigen::Index r = R - 1; r >= 0; --r) {
    if (tr.disagreement[r] > 0.02 * d0) {
      m.settling_time = r + 1 < R ? tr.t[r + 1] : std::numeric_limits<double>::infinity();
      break;
    }
    if (r == 0) m.settling_time = 0;
  }
  if (s.protocol.protocol == Protocol::kTracking) {
    const Eigen::Index N = s.graph->num_nodes(), tail = std::max<Eigen::Index>(1, R / 10);
    for (Eigen::Index i = 0; i < N; ++i)
      for (int c : s.controlled) {
        const Eigen::Index col = i * s.n + c;
        m.tracking_error =
            std::max(m.tracking_error, std::abs(tr.x(R - 1, col) - s.protocol.reference));
        m.offset =
            std::max(m.offset, std::abs(tr.x.col(col).tail(tail).mean() - s.protocol.reference));
      }
  }
  return m;
}

}  // namespace mfdc
