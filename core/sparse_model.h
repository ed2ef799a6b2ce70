#pragma once
// A learned model: each target's equation as a sparse combination of library terms, eq. (10)
// (dx/dt = Theta(x, u) Gamma) or, for a feedback law, eq. (11) (u = Theta(x) Gamma_u).

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "core/candidate_library.h"

namespace mfdc {

class SparseModel {
 public:
  enum class Kind { kDynamics, kFeedbackLaw };

  SparseModel() = default;
  /// gamma is p x (number of targets): column k holds the coefficients of target k's equation.
  /// Targets are the states (kDynamics) or the inputs (kFeedbackLaw). A dynamics library is over
  /// states and `inputs`; a feedback law's library, Theta(X) of eq. (12), is over the states only.
  SparseModel(Kind kind, CandidateLibrary library, std::vector<std::string> inputs, Eigen::MatrixXd gamma);

  Kind kind() const { return kind_; }
  const CandidateLibrary& library() const { return library_; }
  const std::vector<std::string>& states() const { return library_.states(); }
  const std::vector<std::string>& inputs() const { return inputs_; }
  /// Names of the targets (the left-hand sides).
  const std::vector<std::string>& targets() const { return kind_ == Kind::kDynamics ? states() : inputs_; }
  const Eigen::MatrixXd& coefficients() const { return gamma_; }
  /// Coefficient of a term (by canonical name) in a target's equation; 0 when inactive or absent.
  double Coefficient(const std::string& target, const std::string& term) const;
  int NumActiveTerms() const;

  /// Human-readable equations, one per line: "dx1/dt = -0.1 x1 + 2 x2 + 1 u" (feedback laws:
  /// "u = ..."), coefficients with `digits` significant digits.
  std::string Equations(int digits = 6) const;

  /// Right-hand side at one point, using only the active terms: out[k] = sum_j Gamma(j, k) theta_j(x, u).
  void Evaluate(const double* x, const double* u, double* out) const;

  /// Fixed-step RK4 simulation of a kDynamics model from x0 under inputs U (m x k) sampled every h
  /// and held constant over each step (zero-order hold), with `substeps` RK4 steps per sample.
  /// Returns the m x n trajectory (row 0 = x0). Stops early and sets *diverged_at to the sample
  /// index when the state becomes non-finite or exceeds divergence_bound (else -1).
  Eigen::MatrixXd Simulate(const Eigen::Ref<const Eigen::VectorXd>& x0, const Eigen::Ref<const Eigen::MatrixXd>& U,
                           double h, int substeps = 1, Eigen::Index* diverged_at = nullptr,
                           double divergence_bound = 1e12) const;

  /// JSON form {"format": "mfdc-model/1", "kind", "states", "inputs", "terms", "coefficients":
  /// {target: {term: value}} (non-zero terms only), "fit", "options"}.
  nlohmann::json ToJson() const;
  /// Parses and validates; throws InputError naming `source` and the offending key.
  static SparseModel FromJson(const nlohmann::json& j, const std::string& source);
  void Save(const std::string& path) const;  // atomically
  static SparseModel Load(const std::string& path);

  /// Free-form fit statistics and options recorded with the model (kept through Save/Load).
  nlohmann::json fit = nlohmann::json::object();
  nlohmann::json options = nlohmann::json::object();

 private:
  void BuildActive();
  Kind kind_ = Kind::kDynamics;
  CandidateLibrary library_;
  std::vector<std::string> inputs_;
  Eigen::MatrixXd gamma_;
  // Active terms only, for evaluation: indices into the library and their coefficient rows.
  std::vector<int> active_terms_;
  Eigen::MatrixXd active_gamma_;
};
/// The model file's "kind" values.
template <>
struct EnumNames<SparseModel::Kind> {
  static constexpr EnumName<SparseModel::Kind> kTable[] = {{SparseModel::Kind::kDynamics, "dynamics"},
                                                           {SparseModel::Kind::kFeedbackLaw, "feedback-law"}};
};

}  // namespace mfdc
