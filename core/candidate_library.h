#pragma once
// The candidate library Theta(X, U) of eqs. (8), (9), (12) and (23): a list of named terms, each a
// function of one sample's states x (n) and inputs u (k), evaluated on every sample into the
// columns of an m x p matrix (dense, sparse, or a block of rows at a time for streaming).

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <string>
#include <string_view>
#include <vector>

namespace mfdc {

/// One library term. Variables are numbered states first, then inputs.
struct Term {
  enum class Kind { kConstant, kMonomial, kSin, kCos };
  Kind kind = Kind::kConstant;
  std::vector<int> exponents;  // kMonomial: exponent of each variable (size n + k)
  int variable = -1;           // kSin / kCos: the variable
  int frequency = 1;           // kSin / kCos: sin(frequency * v)
  std::string name;            // canonical: 1, x1, x1^2*x2, x1*u, sin(x1), cos(2*x1)

  int Degree() const;                     // total degree of a monomial (0 otherwise)
  bool UsesInputs(int num_states) const;  // whether any input variable appears
  bool UsesVariable(int v) const;         // whether variable v (0 .. n + k - 1) appears
  double Evaluate(const double* vars) const;
};

/// An ordered set of terms over named states and inputs.
///
/// Spec grammar (comma separated families, terms kept in the order listed, a term named twice
/// kept at its first place):
///   const          the constant 1
///   poly:D         monomials of the states of degree 1..D (poly:A-B: degrees A..B)
///   input          the inputs u_j
///   state*input    x_i * u_j
///   polyxu:D       all monomials of states and inputs of degree 1..D (polyxu:A-B likewise)
///   trig:K         sin(k v), cos(k v) of every state v, k = 1..K
///   paper          eq. (23): const,poly:1,input,poly:2-3,state*input, i.e. for n = 2, k = 1
///                  1 x1 x2 u x1^2 x1*x2 x2^2 x1^3 x1^2*x2 x1*x2^2 x2^3 x1*u x2*u
/// Within a degree, monomials are in descending lexicographic order of the exponents
/// (x1^2, x1*x2, x2^2). Families that need inputs contribute nothing when there are none
/// (the library Theta(X) of eq. (12) used for feedback-law identification, eq. (11)).
class CandidateLibrary {
 public:
  /// Bounds on what a spec or a model file may ask for, checked before any term is built: the
  /// variables (states and inputs, each name at most kMaxNameLength characters), the terms and
  /// a monomial's degree (docs/input-rules.md).
  static constexpr int kMaxVariables = 1000;
  static constexpr int kMaxTerms = 10000;
  static constexpr int kMaxDegree = 12;
  static constexpr std::size_t kMaxNameLength = 128;

  CandidateLibrary() = default;
  /// Throws InputError naming the family and what was expected for an unknown family, a bad
  /// degree or a variable name that is not an identifier.
  static CandidateLibrary FromSpec(std::string_view spec, std::vector<std::string> states,
                                   std::vector<std::string> inputs);
  /// Library holding exactly the named terms (canonical names, e.g. from a model file), in order;
  /// each name is parsed on its own. Throws InputError for a name that is not canonical or names
  /// an unknown variable, a term listed twice and the bounds above.
  static CandidateLibrary FromTermNames(const std::vector<std::string>& names,
                                        std::vector<std::string> states, std::vector<std::string> inputs);

  const std::vector<Term>& terms() const { return terms_; }
  const Term& term(int j) const { return terms_[static_cast<size_t>(j)]; }
  int size() const { return static_cast<int>(terms_.size()); }
  std::vector<std::string> Names() const;
  /// Index of a term by canonical name, or -1.
  int IndexOf(std::string_view name) const;
  const std::vector<std::string>& states() const { return states_; }
  const std::vector<std::string>& inputs() const { return inputs_; }
  int num_variables() const { return static_cast<int>(states_.size() + inputs_.size()); }

  /// Theta(X, U): X is m x n, U is m x k (k may be 0). Returns m x p.
  Eigen::MatrixXd EvaluateDense(const Eigen::Ref<const Eigen::MatrixXd>& X,
                                const Eigen::Ref<const Eigen::MatrixXd>& U) const;
  /// The same matrix in compressed sparse column form; exact zeros are not stored.
  Eigen::SparseMatrix<double> EvaluateSparse(const Eigen::Ref<const Eigen::MatrixXd>& X,
                                             const Eigen::Ref<const Eigen::MatrixXd>& U) const;
  /// Rows [begin, begin + out.rows()) of Theta into out (out.rows() x p, column-major), for
  /// streaming the library a block at a time without materializing it.
  void EvaluateRows(const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& U,
                    Eigen::Index begin, Eigen::Ref<Eigen::MatrixXd> out) const;

 private:
  static void EvaluateTermRows(const Term& t, const Eigen::Ref<const Eigen::MatrixXd>& X,
                               const Eigen::Ref<const Eigen::MatrixXd>& U, Eigen::Index begin,
                               Eigen::Ref<Eigen::VectorXd> col);
  std::vector<std::string> states_, inputs_;
  std::vector<Term> terms_;
};

/// Canonical name of a monomial with the given exponents over the named variables ("1" if all 0).
std::string MonomialName(const std::vector<int>& exponents, const std::vector<std::string>& variables);

}  // namespace mfdc
