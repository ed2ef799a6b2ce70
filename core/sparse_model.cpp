#include "core/sparse_model.h"

#include <fmt/format.h>

#include <algorithm>
#include <cassert>
#include <cmath>

#include "core/atomic_file.h"
#include "core/echo.h"
#include "core/error.h"
#include "core/integrators.h"
#include "core/json_input.h"

namespace mfdc {

SparseModel::SparseModel(Kind kind, CandidateLibrary library, std::vector<std::string> inputs, Eigen::MatrixXd gamma)
    : kind_(kind), library_(std::move(library)), inputs_(std::move(inputs)), gamma_(std::move(gamma)) {
  assert(gamma_.rows() == library_.size());
  assert(kind_ == Kind::kFeedbackLaw || inputs_ == library_.inputs());
  assert(gamma_.cols() == static_cast<Eigen::Index>(targets().size()));
  BuildActive();
}

void SparseModel::BuildActive() {
  active_terms_.clear();
  for (int j = 0; j < library_.size(); ++j)
    if ((gamma_.row(j).array() != 0.0).any()) active_terms_.push_back(j);
  active_gamma_.resize(static_cast<Eigen::Index>(active_terms_.size()), gamma_.cols());
  for (size_t a = 0; a < active_terms_.size(); ++a) active_gamma_.row(static_cast<Eigen::Index>(a)) = gamma_.row(active_terms_[a]);
}

double SparseModel::Coefficient(const std::string& target, const std::string& term) const {
  const auto& t = targets();
  const auto it = std::find(t.begin(), t.end(), target);
  const int j = library_.IndexOf(term);
  if (it == t.end() || j < 0) return 0.0;
  return gamma_(j, it - t.begin());
}

int SparseModel::NumActiveTerms() const { return static_cast<int>((gamma_.array() != 0.0).count()); }

std::string SparseModel::Equations(int digits) const {
  std::string out;
  const auto& t = targets();
  for (size_t k = 0; k < t.size(); ++k) {
    out += kind_ == Kind::kDynamics ? fmt::format("d{}/dt =", t[k]) : fmt::format("{} =", t[k]);
    bool first = true;
    for (int j = 0; j < library_.size(); ++j) {
      const double c = gamma_(j, static_cast<Eigen::Index>(k));
      if (c == 0.0) continue;
      const std::string value = fmt::format("{:.{}g}", std::abs(c), digits);
      const std::string& name = library_.term(j).name;
      const std::string term = name == "1" ? value : fmt::format("{} {}", value, name);
      if (first) {
        out += c < 0 ? fmt::format(" -{}", term) : fmt::format(" {}", term);
      } else {
        out += c < 0 ? fmt::format(" - {}", term) : fmt::format(" + {}", term);
      }
      first = false;
    }
    if (first) out += " 0";
    out += '\n';
  }
  return out;
}

void SparseModel::Evaluate(const double* x, const double* u, double* out) const {
  const int n = static_cast<int>(states().size());
  const int k = static_cast<int>(inputs_.size());
  double vars[32];
  std::vector<double> big;
  double* v = vars;
  if (n + k > 32) {
    big.resize(static_cast<size_t>(n + k));
    v = big.data();
  }
  for (int i = 0; i < n; ++i) v[i] = x[i];
  for (int i = 0; i < k; ++i) v[n + i] = u[i];
  const Eigen::Index targets_n = gamma_.cols();
  for (Eigen::Index t = 0; t < targets_n; ++t) out[t] = 0.0;
  for (size_t a = 0; a < active_terms_.size(); ++a) {
    const double theta = library_.term(active_terms_[a]).Evaluate(v);
    for (Eigen::Index t = 0; t < targets_n; ++t) out[t] += active_gamma_(static_cast<Eigen::Index>(a), t) * theta;
  }
}

Eigen::MatrixXd SparseModel::Simulate(const Eigen::Ref<const Eigen::VectorXd>& x0, const Eigen::Ref<const Eigen::MatrixXd>& U,
                                      double h, int substeps, Eigen::Index* diverged_at, double divergence_bound) const {
  if (kind_ != Kind::kDynamics) throw InputError("a feedback-law model cannot be simulated on its own");
  const Eigen::Index n = static_cast<Eigen::Index>(states().size());
  if (x0.size() != n) throw InputError(fmt::format("initial state has {} entries, the model has {} states", x0.size(), n));
  if (U.cols() != static_cast<Eigen::Index>(inputs_.size())) {
    throw InputError(fmt::format("input has {} columns, the model has {} inputs", U.cols(), inputs_.size()));
  }
  const Eigen::Index m = U.rows();
  Eigen::MatrixXd X(m, n);
  if (diverged_at) *diverged_at = -1;
  if (m == 0) return X;
  Eigen::VectorXd x = x0, u(U.cols());
  Rk4Workspace<> work(n);
  const auto rhs = [this](const double* xs, const double* us, double* dx) { Evaluate(xs, us, dx); };
  const double dt = h / substeps;
  X.row(0) = x.transpose();
  for (Eigen::Index i = 0; i + 1 < m; ++i) {
    // No row of a matrix without columns: its data pointer is null, and Eigen's row would offset it.
    if (U.cols() > 0) u = U.row(i).transpose();
    Rk4Step(rhs, u.data(), dt, substeps, x, work);
    if (!x.allFinite() || x.cwiseAbs().maxCoeff() > divergence_bound) {
      if (diverged_at) *diverged_at = i + 1;
      return X.topRows(i + 1);
    }
    X.row(i + 1) = x.transpose();
  }
  return X;
}

nlohmann::json SparseModel::ToJson() const {
  nlohmann::json j;
  j["format"] = "mfdc-model/1";
  j["kind"] = NameOf(kind_);
  j["states"] = states();
  j["inputs"] = inputs_;
  j["terms"] = library_.Names();
  nlohmann::json coeffs = nlohmann::json::object();
  const auto& t = targets();
  for (size_t k = 0; k < t.size(); ++k) {
    nlohmann::json eq = nlohmann::json::object();
    for (int r = 0; r < library_.size(); ++r) {
      const double c = gamma_(r, static_cast<Eigen::Index>(k));
      if (c != 0.0) eq[library_.term(r).name] = c;
    }
    coeffs[t[k]] = eq;
  }
  j["coefficients"] = coeffs;
  j["fit"] = fit;
  j["options"] = options;
  return j;
}

SparseModel SparseModel::FromJson(const nlohmann::json& j, const std::string& source) {
  if (!j.is_object()) throw InputError(fmt::format("{}: expected a JSON object, found {}", source, Found(j)));
  auto need = [&](const char* key) -> const nlohmann::json& {
    if (!j.contains(key)) throw InputError(fmt::format("{}: missing key '{}'", source, key));
    return j.at(key);
  };
  const std::string top = source + ":";
  try {
    if (need("format") != "mfdc-model/1") {
      throw InputError(fmt::format("{}: expected \"mfdc-model/1\", found {}", Member(top, "format"), Found(need("format"))));
    }
    const std::string kind_name = j.contains("kind") ? String(j["kind"], Member(top, "kind")) : "dynamics";
    const auto kind = FindEnum<Kind>(kind_name);
    if (!kind) {
      throw InputError(
          fmt::format("{}: expected {}, found '{}'", Member(top, "kind"), EnumChoices<Kind>(), Echo(kind_name)));
    }
    const auto max_names = static_cast<size_t>(CandidateLibrary::kMaxVariables);
    const auto states = StringList(need("states"), Member(top, "states"), max_names);
    const auto inputs = StringList(need("inputs"), Member(top, "inputs"), max_names);
    const auto terms = StringList(need("terms"), Member(top, "terms"), static_cast<size_t>(CandidateLibrary::kMaxTerms));
    const bool dynamics = *kind == Kind::kDynamics;
    // A feedback law's library is Theta(X): its terms are over the states only.
    CandidateLibrary lib = CandidateLibrary::FromTermNames(terms, states, dynamics ? inputs : std::vector<std::string>{});
    const auto& targets = dynamics ? states : inputs;
    Eigen::MatrixXd gamma = Eigen::MatrixXd::Zero(lib.size(), static_cast<Eigen::Index>(targets.size()));
    const auto& coeffs = need("coefficients");
    if (!coeffs.is_object()) {
      throw InputError(fmt::format("{}: expected an object, found {}", Member(top, "coefficients"), Found(coeffs)));
    }
    for (auto it = coeffs.begin(); it != coeffs.end(); ++it) {
      const std::string path = "coefficients." + Echo(it.key());
      const auto t = std::find(targets.begin(), targets.end(), it.key());
      if (t == targets.end()) throw InputError(fmt::format("{}: expected one of the model's targets", Member(top, path)));
      if (!it.value().is_object()) {
        throw InputError(fmt::format("{}: expected an object of terms, found {}", Member(top, path), Found(it.value())));
      }
      for (auto c = it.value().begin(); c != it.value().end(); ++c) {
        const std::string term_path = path + "." + Echo(c.key());
        const int r = lib.IndexOf(c.key());
        if (r < 0) throw InputError(fmt::format("{}: expected a term listed in 'terms'", Member(top, term_path)));
        gamma(r, t - targets.begin()) = FiniteNumber(c.value(), Member(top, term_path));
      }
    }
    SparseModel model;
    model.kind_ = dynamics ? Kind::kDynamics : Kind::kFeedbackLaw;
    model.library_ = std::move(lib);
    model.inputs_ = inputs;
    model.gamma_ = std::move(gamma);
    model.fit = j.value("fit", nlohmann::json::object());
    model.options = j.value("options", nlohmann::json::object());
    model.BuildActive();
    return model;
  } catch (const nlohmann::json::exception& e) {
    throw InputError(fmt::format("{}: malformed model (json error {})", source, e.id));
  } catch (const InputError& e) {
    const std::string what = e.what();
    if (what.rfind(source, 0) == 0) throw;
    throw InputError(fmt::format("{}: {}", source, what));
  }
}

void SparseModel::Save(const std::string& path) const { WriteFileAtomically(path, ToJson().dump(2) + "\n"); }

SparseModel SparseModel::Load(const std::string& path) { return FromJson(ReadJsonFile(path), path); }

}  // namespace mfdc
