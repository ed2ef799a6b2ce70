// mfdc_systems: logs of canonical systems for scripts/systems-study, with their true coefficients.
//
//   mfdc_systems NAME --noise LEVEL --seed S --out LOG.csv --truth TRUTH.json
//   mfdc_systems --list
//
// Each system is integrated by classical RK4 with 200 substeps per sample and its inputs
// evaluated at every stage's time (a smooth input is applied as the smooth signal it is, not
// held): steps of h / 200 (1e-5 for Lorenz at h = 2e-3, 5e-5 for the others), where RK4's local
// error, about (L h / 200)^5 for L the largest rate of the system, is below 1e-15. Measurement
// noise: Gaussian, std LEVEL times each state's standard deviation over the log (about its
// mean, so a state that oscillates about an offset, as Lotka-Volterra's or Lorenz's z, is not
// given more noise than its motion), from counter-based draws
// (core/counter_random.h) of seed S, added to the logged states only. The truth is written as
// a model's "coefficients" ({state: {term: value}}) in the names of the candidate
// library the study uses for the system (LIBRARY in --list).
#include <fmt/format.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "core/counter_random.h"

namespace {

struct System {
  std::string name, library, description;
  std::vector<std::string> states, inputs;
  double h = 0.01;
  long samples = 3001;
  std::vector<double> x0;
  // dx/dt at (t, x, u) and u(t).
  std::function<void(const double* x, const double* u, double* dx)> f;
  std::function<void(double t, double* u)> input;
  std::map<std::string, std::map<std::string, double>> truth;
};

std::vector<System> Systems() {
  std::vector<System> s;
  {
    System l;
    l.name = "lorenz";
    l.description = "Lorenz with control (SINDYc): sigma 10, rho 28, beta 8/3, +u1^2 in dx1, -u2 in dx3, u = (sin 2t, t^2)";
    l.library = "const,polyxu:1-2";
    l.states = {"x1", "x2", "x3"};
    l.inputs = {"u1", "u2"};
    l.h = 0.002;
    l.samples = 5001;
    l.x0 = {-8, 8, 27};
    l.f = [](const double* x, const double* u, double* dx) {
      dx[0] = 10 * (x[1] - x[0]) + u[0] * u[0];
      dx[1] = x[0] * (28 - x[2]) - x[1];
      dx[2] = x[0] * x[1] - 8.0 / 3.0 * x[2] - u[1];
    };
    l.input = [](double t, double* u) {
      u[0] = std::sin(2 * t);
      u[1] = t * t;
    };
    l.truth = {{"x1", {{"x1", -10}, {"x2", 10}, {"u1^2", 1}}},
               {"x2", {{"x1", 28}, {"x2", -1}, {"x1*x3", -1}}},
               {"x3", {{"x1*x2", 1}, {"x3", -8.0 / 3.0}, {"u2", -1}}}};
    s.push_back(l);
  }
  {
    System v;
    v.name = "vanderpol";
    v.description = "Van der Pol, mu 1, additive multisine input in dx2";
    v.library = "const,poly:1-3,input";
    v.states = {"x1", "x2"};
    v.inputs = {"u"};
    v.samples = 4001;
    v.x0 = {2, 0};
    v.f = [](const double* x, const double* u, double* dx) {
      dx[0] = x[1];
      dx[1] = (1 - x[0] * x[0]) * x[1] - x[0] + u[0];
    };
    v.input = [](double t, double* u) { u[0] = 0.5 * std::sin(1.1 * t) + 0.3 * std::sin(2.9 * t + 1) + 0.2 * std::sin(5.3 * t + 2); };
    v.truth = {{"x1", {{"x2", 1}}}, {"x2", {{"x1", -1}, {"x2", 1}, {"x1^2*x2", -1}, {"u", 1}}}};
    s.push_back(v);
  }
  {
    System d;
    d.name = "duffing";
    d.description = "forced double-well Duffing: x'' = x - x^3 - 0.2 x' + u, u = 0.4 cos(1.2 t)";
    d.library = "const,poly:1-3,input";
    d.states = {"x1", "x2"};
    d.inputs = {"u"};
    d.samples = 4001;
    d.x0 = {1, 0};
    d.f = [](const double* x, const double* u, double* dx) {
      dx[0] = x[1];
      dx[1] = x[0] - x[0] * x[0] * x[0] - 0.2 * x[1] + u[0];
    };
    d.input = [](double t, double* u) { u[0] = 0.4 * std::cos(1.2 * t); };
    d.truth = {{"x1", {{"x2", 1}}}, {"x2", {{"x1", 1}, {"x1^3", -1}, {"x2", -0.2}, {"u", 1}}}};
    s.push_back(d);
  }
  {
    System lv;
    lv.name = "lotka-volterra";
    lv.description = "Lotka-Volterra, no input: x1' = x1 - 0.5 x1 x2, x2' = -x2 + 0.5 x1 x2";
    lv.library = "const,poly:1-2";
    lv.states = {"x1", "x2"};
    lv.samples = 3001;
    lv.x0 = {4, 1};
    lv.f = [](const double* x, const double*, double* dx) {
      dx[0] = x[0] - 0.5 * x[0] * x[1];
      dx[1] = -x[1] + 0.5 * x[0] * x[1];
    };
    lv.input = [](double, double*) {};
    lv.truth = {{"x1", {{"x1", 1}, {"x1*x2", -0.5}}}, {"x2", {{"x2", -1}, {"x1*x2", 0.5}}}};
    s.push_back(lv);
  }
  {
    System a;
    a.name = "linear";
    a.description = "sparse linear, 3 states, 2 smooth (multisine) inputs";
    a.library = "poly:1,input";
    a.states = {"x1", "x2", "x3"};
    a.inputs = {"u1", "u2"};
    a.samples = 3001;
    a.x0 = {1, 0, -1};
    a.f = [](const double* x, const double* u, double* dx) {
      dx[0] = -0.3 * x[0] + 2 * x[1] + u[0];
      dx[1] = -2 * x[0] - 0.3 * x[1];
      dx[2] = 0.5 * x[1] - x[2] + u[1];
    };
    a.input = [](double t, double* u) {
      u[0] = std::sin(1.3 * t) + 0.5 * std::sin(3.1 * t);
      u[1] = std::cos(0.7 * t) + 0.4 * std::sin(2.3 * t + 1);
    };
    a.truth = {{"x1", {{"x1", -0.3}, {"x2", 2}, {"u1", 1}}},
               {"x2", {{"x1", -2}, {"x2", -0.3}}},
               {"x3", {{"x2", 0.5}, {"x3", -1}, {"u2", 1}}}};
    s.push_back(a);
  }
  {
    System p;
    p.name = "pendulum";
    p.description = "damped pendulum: x1' = x2, x2' = -4 sin(x1) - 0.2 x2 + u, multisine u";
    p.library = "const,poly:1,trig:1,input";
    p.states = {"x1", "x2"};
    p.inputs = {"u"};
    p.samples = 5001;
    p.x0 = {2.5, 0};
    p.f = [](const double* x, const double* u, double* dx) {
      dx[0] = x[1];
      dx[1] = -4 * std::sin(x[0]) - 0.2 * x[1] + u[0];
    };
    p.input = [](double t, double* u) { u[0] = 0.8 * std::sin(0.9 * t) + 0.5 * std::sin(2.3 * t + 1); };
    p.truth = {{"x1", {{"x2", 1}}}, {"x2", {{"sin(x1)", -4}, {"x2", -0.2}, {"u", 1}}}};
    s.push_back(p);
  }
  return s;
}

// Standard normal draw i of seed (Box-Muller on two counter-based uniforms in (0, 1)).
double Gaussian(std::uint64_t seed, std::uint64_t i) {
  const auto uniform = [&](std::uint64_t stream) {
    const std::uint64_t z = mfdc::SplitMix64(mfdc::SplitMix64(mfdc::SplitMix64(seed) ^ stream) ^ i);
    return (static_cast<double>(z >> 11) + 0.5) * 0x1.0p-53;
  };
  return std::sqrt(-2 * std::log(uniform(1))) * std::cos(2 * M_PI * uniform(2));
}

int Usage(const char* why) {
  std::fprintf(stderr, "mfdc_systems: %s\nusage: mfdc_systems NAME --noise LEVEL --seed S --out LOG.csv --truth TRUTH.json | --list\n", why);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  const auto systems = Systems();
  std::string name, out, truth_path;
  double noise = 0;
  std::uint64_t seed = 1;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--list") {
      for (const auto& s : systems) fmt::print("{}\t{}\t{}\n", s.name, s.library, s.description);
      return 0;
    }
    if (a + 1 >= argc && arg.rfind("--", 0) == 0) return Usage(("option " + arg + " needs a value").c_str());
    try {
      if (arg == "--noise") {
        noise = std::stod(argv[++a]);
      } else if (arg == "--seed") {
        seed = std::stoull(argv[++a]);
      } else if (arg == "--out") {
        out = argv[++a];
      } else if (arg == "--truth") {
        truth_path = argv[++a];
      } else if (arg.rfind("--", 0) == 0) {
        return Usage(("unknown option " + arg).c_str());
      } else {
        name = arg;
      }
    } catch (const std::exception&) {
      return Usage(("bad value for " + arg).c_str());
    }
  }
  if (!(noise >= 0 && std::isfinite(noise))) return Usage("--noise: expected a finite number >= 0");
  const System* sys = nullptr;
  for (const auto& s : systems)
    if (s.name == name) sys = &s;
  if (!sys) return Usage(("unknown system '" + name + "' (see --list)").c_str());
  if (out.empty() || truth_path.empty()) return Usage("--out and --truth are required");

  const int n = static_cast<int>(sys->states.size()), k = static_cast<int>(sys->inputs.size());
  const long m = sys->samples;
  Eigen::MatrixXd X(m, n), U(m, std::max(k, 1));
  U.setZero();
  constexpr int kSubsteps = 200;
  const double dt = sys->h / kSubsteps;
  Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(sys->x0.data(), n), xs(n), k1(n), k2(n), k3(n), k4(n);
  Eigen::VectorXd u(std::max(k, 1));
  auto f = [&](double t, const Eigen::VectorXd& state, Eigen::VectorXd& dx) {
    sys->input(t, u.data());
    sys->f(state.data(), u.data(), dx.data());
  };
  for (long i = 0; i < m; ++i) {
    const double t0 = static_cast<double>(i) * sys->h;
    X.row(i) = x.transpose();
    sys->input(t0, u.data());
    U.row(i) = u.transpose();
    for (int s = 0; s < kSubsteps; ++s) {
      const double t = t0 + s * dt;
      f(t, x, k1);
      xs = x + 0.5 * dt * k1;
      f(t + 0.5 * dt, xs, k2);
      xs = x + 0.5 * dt * k2;
      f(t + 0.5 * dt, xs, k3);
      xs = x + dt * k3;
      f(t + dt, xs, k4);
      x += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    if (!x.allFinite()) {
      std::fprintf(stderr, "mfdc_systems: %s diverged at sample %ld\n", sys->name.c_str(), i);
      return 1;
    }
  }
  for (int c = 0; c < n; ++c) {
    const double mean = X.col(c).mean();
    const double sd = std::sqrt((X.col(c).array() - mean).square().sum() / static_cast<double>(m));
    for (long i = 0; i < m; ++i) X(i, c) += noise * sd * Gaussian(seed, static_cast<std::uint64_t>(i * n + c));
  }

  std::FILE* csv = std::fopen(out.c_str(), "w");
  if (!csv) return Usage(("cannot write " + out).c_str());
  std::string header = "t";
  for (const auto& s : sys->states) header += "," + s;
  for (const auto& s : sys->inputs) header += "," + s;
  std::fprintf(csv, "%s\n", header.c_str());
  for (long i = 0; i < m; ++i) {
    std::string line = fmt::format("{:.17g}", static_cast<double>(i) * sys->h);
    for (int c = 0; c < n; ++c) line += fmt::format(",{:.17g}", X(i, c));
    for (int c = 0; c < k; ++c) line += fmt::format(",{:.17g}", U(i, c));
    std::fprintf(csv, "%s\n", line.c_str());
  }
  std::fclose(csv);

  std::FILE* tj = std::fopen(truth_path.c_str(), "w");
  if (!tj) return Usage(("cannot write " + truth_path).c_str());
  std::string json = "{\"library\": \"" + sys->library + "\", \"coefficients\": {";
  bool first_eq = true;
  for (const auto& [eq, terms] : sys->truth) {
    json += fmt::format("{}\"{}\": {{", first_eq ? "" : ", ", eq);
    first_eq = false;
    bool first = true;
    for (const auto& [term, value] : terms) {
      json += fmt::format("{}\"{}\": {:.17g}", first ? "" : ", ", term, value);
      first = false;
    }
    json += "}";
  }
  json += "}}\n";
  std::fputs(json.c_str(), tj);
  std::fclose(tj);
  return 0;
}
