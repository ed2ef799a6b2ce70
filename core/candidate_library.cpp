#include "core/candidate_library.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cassert>
#include <cctype>
#include <charconv>
#include <cmath>
#include <unordered_map>
#include <unordered_set>

#include "core/echo.h"
#include "core/error.h"

namespace mfdc {

namespace {

bool IsIdentifier(const std::string& s) {
  if (s.empty() || !(std::isalpha(static_cast<unsigned char>(s[0])) || s[0] == '_')) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.';
  });
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

// An integer in 1..max written as plain digits (an exponent, a frequency, a degree), or 0.
int SmallInteger(std::string_view text, int max) {
  int value = 0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || ptr != text.data() + text.size() || value < 1 || value > max) return 0;
  return value;
}

int ParsePositive(std::string_view text, std::string_view family) {
  const int value = SmallInteger(text, CandidateLibrary::kMaxDegree);
  if (value == 0) {
    throw InputError(fmt::format("library family '{}': expected an integer in 1..{}, found '{}'", Echo(family),
                                 CandidateLibrary::kMaxDegree, Echo(text)));
  }
  return value;
}

// "D" -> (1, D); "A-B" -> (A, B).
std::pair<int, int> ParseDegreeRange(std::string_view text, std::string_view family) {
  const auto dash = text.find('-');
  if (dash == std::string_view::npos) return {1, ParsePositive(text, family)};
  const int lo = ParsePositive(text.substr(0, dash), family);
  const int hi = ParsePositive(text.substr(dash + 1), family);
  if (lo > hi) throw InputError(fmt::format("library family '{}': degree range {}-{} is empty", family, lo, hi));
  return {lo, hi};
}

// All exponent vectors over `vars` variables (taken from `first`..first+vars-1 of a vector of size
// total) with total degree d, in descending lexicographic order.
void Monomials(int first, int vars, int total, int d, std::vector<std::vector<int>>* out) {
  std::vector<int> e(static_cast<size_t>(total), 0);
  // Recursive enumeration: exponent of variable i from d down to 0.
  auto rec = [&](auto&& self, int i, int left) -> void {
    if (i == vars - 1) {
      e[static_cast<size_t>(first + i)] = left;
      out->push_back(e);
      e[static_cast<size_t>(first + i)] = 0;
      return;
    }
    for (int p = left; p >= 0; --p) {
      e[static_cast<size_t>(first + i)] = p;
      self(self, i + 1, left - p);
    }
    e[static_cast<size_t>(first + i)] = 0;
  };
  if (vars > 0) rec(rec, 0, d);
}

std::string TrigName(const char* fn, int frequency, const std::string& var) {
  return frequency == 1 ? fmt::format("{}({})", fn, var) : fmt::format("{}({}*{})", fn, frequency, var);
}

// Monomials of total degree d in `vars` variables: C(vars + d - 1, d), as a double (no overflow).
double MonomialCount(int vars, int d) {
  if (vars <= 0) return 0;
  double c = 1;
  for (int i = 1; i <= d; ++i) c = c * (vars - 1 + i) / i;
  return c;
}

void CheckVariables(const std::vector<std::string>& states, const std::vector<std::string>& inputs) {
  if (states.empty()) throw InputError("library: at least one state is needed");
  if (states.size() + inputs.size() > static_cast<size_t>(CandidateLibrary::kMaxVariables)) {
    throw InputError(fmt::format("library: expected at most {} states and inputs, found {} states and {} inputs",
                                 CandidateLibrary::kMaxVariables, states.size(), inputs.size()));
  }
  auto check = [](const std::vector<std::string>& names, const char* what) {
    for (const auto& v : names) {
      if (!IsIdentifier(v) || v.size() > CandidateLibrary::kMaxNameLength) {
        throw InputError(fmt::format("{} name '{}': expected an identifier ([A-Za-z_][A-Za-z0-9_.]*) of at most {} characters",
                                     what, Echo(v), CandidateLibrary::kMaxNameLength));
      }
    }
  };
  check(states, "state");
  check(inputs, "input");
}

// One canonical term name over `vars` (states first, n of them); false when it is not one.
// Only the name's own variables are looked up, so the cost does not depend on how many terms
// the variables could make.
bool ParseTermName(std::string_view name, const std::vector<std::string>& vars, int n,
                   const std::unordered_map<std::string_view, int>& index, Term* t) {
  *t = Term{};
  t->name = std::string(name);
  if (name == "1") return true;
  for (const auto* fn : {"sin", "cos"}) {
    const std::string_view f(fn);
    if (name.size() < f.size() + 3 || name.substr(0, f.size()) != f || name[f.size()] != '(' || name.back() != ')') continue;
    std::string_view inner = name.substr(f.size() + 1, name.size() - f.size() - 2);
    int frequency = 1;
    if (const auto star = inner.find('*'); star != std::string_view::npos) {
      frequency = SmallInteger(inner.substr(0, star), CandidateLibrary::kMaxDegree);
      inner = inner.substr(star + 1);
    }
    const auto it = index.find(inner);
    if (frequency == 0 || it == index.end() || it->second >= n) return false;
    t->kind = f == "sin" ? Term::Kind::kSin : Term::Kind::kCos;
    t->variable = it->second;
    t->frequency = frequency;
    return TrigName(fn, frequency, vars[static_cast<size_t>(it->second)]) == name;
  }
  t->kind = Term::Kind::kMonomial;
  t->exponents.assign(vars.size(), 0);
  int degree = 0;
  for (size_t pos = 0; pos <= name.size();) {
    const size_t star = std::min(name.find('*', pos), name.size());
    std::string_view factor = name.substr(pos, star - pos);
    pos = star + 1;
    int power = 1;
    if (const auto caret = factor.find('^'); caret != std::string_view::npos) {
      power = SmallInteger(factor.substr(caret + 1), CandidateLibrary::kMaxDegree);
      if (power < 2) return false;
      factor = factor.substr(0, caret);
    }
    const auto it = index.find(factor);
    if (it == index.end()) return false;
    t->exponents[static_cast<size_t>(it->second)] += power;
    degree += power;
    if (degree > CandidateLibrary::kMaxDegree) return false;
    if (star == name.size()) break;
  }
  return MonomialName(t->exponents, vars) == name;  // variables in order, each once
}

}  // namespace

int Term::Degree() const {
  if (kind != Kind::kMonomial) return 0;
  int d = 0;
  for (int e : exponents) d += e;
  return d;
}

bool Term::UsesVariable(int v) const {
  if (kind == Kind::kMonomial) {
    return v >= 0 && static_cast<size_t>(v) < exponents.size() && exponents[static_cast<size_t>(v)] != 0;
  }
  return (kind == Kind::kSin || kind == Kind::kCos) && variable == v;
}

bool Term::UsesInputs(int num_states) const {
  if (kind == Kind::kMonomial) {
    for (size_t i = static_cast<size_t>(num_states); i < exponents.size(); ++i)
      if (exponents[i] != 0) return true;
    return false;
  }
  return (kind == Kind::kSin || kind == Kind::kCos) && variable >= num_states;
}

double Term::Evaluate(const double* vars) const {
  switch (kind) {
    case Kind::kConstant: return 1.0;
    case Kind::kSin: return std::sin(frequency * vars[variable]);
    case Kind::kCos: return std::cos(frequency * vars[variable]);
    case Kind::kMonomial: {
      double v = 1.0;
      for (size_t i = 0; i < exponents.size(); ++i)
        for (int p = 0; p < exponents[i]; ++p) v *= vars[i];
      return v;
    }
  }
  return 0.0;
}

std::string MonomialName(const std::vector<int>& exponents, const std::vector<std::string>& variables) {
  std::string name;
  for (size_t i = 0; i < exponents.size(); ++i) {
    if (exponents[i] == 0) continue;
    if (!name.empty()) name += '*';
    name += variables[i];
    if (exponents[i] > 1) name += fmt::format("^{}", exponents[i]);
  }
  return name.empty() ? "1" : name;
}

CandidateLibrary CandidateLibrary::FromSpec(std::string_view spec, std::vector<std::string> states,
                                            std::vector<std::string> inputs) {
  CheckVariables(states, inputs);
  CandidateLibrary lib;
  lib.states_ = std::move(states);
  lib.inputs_ = std::move(inputs);
  const int n = static_cast<int>(lib.states_.size());
  const int k = static_cast<int>(lib.inputs_.size());
  const int nv = n + k;
  std::vector<std::string> vars = lib.states_;
  vars.insert(vars.end(), lib.inputs_.begin(), lib.inputs_.end());
  std::unordered_set<std::string> names;
  auto add = [&](Term t) {
    if (names.insert(t.name).second) lib.terms_.push_back(std::move(t));  // else named by an earlier family
  };
  // A family's terms are counted before they are built: the library stays within kMaxTerms.
  auto budget = [&](double count, std::string_view family) {
    if (static_cast<double>(lib.terms_.size()) + count > kMaxTerms) {
      throw InputError(fmt::format("library '{}': family '{}' takes the library past {} terms for {} states and {} inputs; "
                                   "choose a smaller degree or fewer columns",
                                   Echo(spec), Echo(family), kMaxTerms, n, k));
    }
  };

  auto add_monomials = [&](int first, int count, int lo, int hi, std::string_view family) {
    for (int d = lo; d <= hi; ++d) {
      budget(MonomialCount(count, d), family);
      std::vector<std::vector<int>> es;
      Monomials(first, count, nv, d, &es);
      for (auto& e : es) {
        Term t;
        t.kind = Term::Kind::kMonomial;
        t.name = MonomialName(e, vars);
        t.exponents = std::move(e);
        add(std::move(t));
      }
    }
  };

  // "paper" may stand alone or among other families: expand it in place.
  std::string expanded;
  for (size_t pos = 0; pos <= spec.size();) {
    const size_t comma = std::min(spec.find(',', pos), spec.size());
    const std::string_view family = Trim(spec.substr(pos, comma - pos));
    if (!expanded.empty()) expanded += ',';
    expanded += family == "paper" ? std::string("const,poly:1,input,poly:2-3,state*input") : std::string(family);
    pos = comma + 1;
  }
  if (Trim(spec).empty()) throw InputError("library spec is empty: expected e.g. 'paper' or 'const,poly:3,input'");
  size_t pos = 0;
  while (pos <= expanded.size()) {
    const size_t comma = std::min(expanded.find(',', pos), expanded.size());
    const std::string_view family = Trim(std::string_view(expanded).substr(pos, comma - pos));
    pos = comma + 1;
    const auto colon = family.find(':');
    const std::string_view head = family.substr(0, colon);
    const std::string_view arg = colon == std::string_view::npos ? std::string_view{} : family.substr(colon + 1);
    const bool has_arg = colon != std::string_view::npos;
    auto no_arg = [&] {
      if (has_arg) throw InputError(fmt::format("library family '{}' takes no argument", family));
    };
    if (head == "const") {
      no_arg();
      Term t;
      t.name = "1";
      add(std::move(t));
    } else if (head == "poly" && has_arg) {
      const auto [lo, hi] = ParseDegreeRange(arg, family);
      add_monomials(0, n, lo, hi, family);
    } else if (head == "polyxu" && has_arg) {
      const auto [lo, hi] = ParseDegreeRange(arg, family);
      add_monomials(0, nv, lo, hi, family);
    } else if (head == "input") {
      no_arg();
      add_monomials(n, k, 1, 1, family);
    } else if (head == "state*input") {
      no_arg();
      budget(static_cast<double>(n) * k, family);
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < k; ++j) {
          Term t;
          t.kind = Term::Kind::kMonomial;
          t.exponents.assign(static_cast<size_t>(nv), 0);
          t.exponents[static_cast<size_t>(i)] = 1;
          t.exponents[static_cast<size_t>(n + j)] = 1;
          t.name = MonomialName(t.exponents, vars);
          add(std::move(t));
        }
    } else if (head == "trig" && has_arg) {
      const int kmax = ParsePositive(arg, family);
      budget(2.0 * kmax * n, family);
      for (int f = 1; f <= kmax; ++f)
        for (int i = 0; i < n; ++i) {
          for (int c = 0; c < 2; ++c) {
            Term t;
            t.kind = c == 0 ? Term::Kind::kSin : Term::Kind::kCos;
            t.variable = i;
            t.frequency = f;
            t.name = TrigName(c == 0 ? "sin" : "cos", f, vars[static_cast<size_t>(i)]);
            add(std::move(t));
          }
        }
    } else {
      throw InputError(fmt::format(
          "library family '{}' is unknown: expected paper, const, poly:D, input, state*input, polyxu:D or trig:K",
          family));
    }
    if (comma == expanded.size()) break;
  }
  if (lib.terms_.empty()) throw InputError(fmt::format("library '{}' has no terms for these variables", spec));
  return lib;
}

CandidateLibrary CandidateLibrary::FromTermNames(const std::vector<std::string>& names,
                                                 std::vector<std::string> states,
                                                 std::vector<std::string> inputs) {
  CheckVariables(states, inputs);
  if (names.size() > static_cast<size_t>(kMaxTerms)) {
    throw InputError(fmt::format("library: expected at most {} terms, found {}", kMaxTerms, names.size()));
  }
  CandidateLibrary lib;
  lib.states_ = std::move(states);
  lib.inputs_ = std::move(inputs);
  std::vector<std::string> vars = lib.states_;
  vars.insert(vars.end(), lib.inputs_.begin(), lib.inputs_.end());
  std::unordered_map<std::string_view, int> index;
  for (size_t v = 0; v < vars.size(); ++v) {
    if (!index.emplace(vars[v], static_cast<int>(v)).second) {
      throw InputError(fmt::format("library: variable '{}' is named twice", Echo(vars[v])));
    }
  }
  std::unordered_set<std::string_view> seen;
  lib.terms_.reserve(names.size());
  for (const auto& name : names) {
    Term t;
    if (!ParseTermName(name, vars, static_cast<int>(lib.states_.size()), index, &t)) {
      throw InputError(fmt::format("library term '{}': expected a canonical term (1, x1, x1^2*u, sin(x1), cos(2*x1)) of "
                                   "degree at most {} over the states and inputs",
                                   Echo(name), kMaxDegree));
    }
    if (!seen.insert(name).second) throw InputError(fmt::format("library term '{}' is listed twice", Echo(name)));
    lib.terms_.push_back(std::move(t));
  }
  return lib;
}

std::vector<std::string> CandidateLibrary::Names() const {
  std::vector<std::string> names;
  names.reserve(terms_.size());
  for (const auto& t : terms_) names.push_back(t.name);
  return names;
}

int CandidateLibrary::IndexOf(std::string_view name) const {
  for (size_t j = 0; j < terms_.size(); ++j)
    if (terms_[j].name == name) return static_cast<int>(j);
  return -1;
}

void CandidateLibrary::EvaluateRows(const Eigen::Ref<const Eigen::MatrixXd>& X,
                                    const Eigen::Ref<const Eigen::MatrixXd>& U, Eigen::Index begin,
                                    Eigen::Ref<Eigen::MatrixXd> out) const {
  [[maybe_unused]] const Eigen::Index n = X.cols(), k = U.cols(), rows = out.rows();
  assert(n == static_cast<Eigen::Index>(states_.size()) && k == static_cast<Eigen::Index>(inputs_.size()));
  assert(out.cols() == size() && begin + rows <= X.rows());
  for (int j = 0; j < size(); ++j) EvaluateTermRows(terms_[static_cast<size_t>(j)], X, U, begin, out.col(j));
}

void CandidateLibrary::EvaluateTermRows(const Term& t, const Eigen::Ref<const Eigen::MatrixXd>& X,
                                        const Eigen::Ref<const Eigen::MatrixXd>& U, Eigen::Index begin,
                                        Eigen::Ref<Eigen::VectorXd> col) {
  const Eigen::Index n = X.cols(), rows = col.rows();
  auto var = [&](int v) {
    return v < n ? X.col(v).segment(begin, rows) : U.col(v - n).segment(begin, rows);
  };
  {
    switch (t.kind) {
      case Term::Kind::kConstant: col.setOnes(); break;
      case Term::Kind::kSin: col = (t.frequency * var(t.variable).array()).sin().matrix(); break;
      case Term::Kind::kCos: col = (t.frequency * var(t.variable).array()).cos().matrix(); break;
      case Term::Kind::kMonomial: {
        bool first = true;
        for (int v = 0; v < static_cast<int>(t.exponents.size()); ++v) {
          for (int p = 0; p < t.exponents[static_cast<size_t>(v)]; ++p) {
            if (first) {
              col = var(v);
              first = false;
            } else {
              col.array() *= var(v).array();
            }
          }
        }
        if (first) col.setOnes();
        break;
      }
    }
  }
}

Eigen::MatrixXd CandidateLibrary::EvaluateDense(const Eigen::Ref<const Eigen::MatrixXd>& X,
                                                const Eigen::Ref<const Eigen::MatrixXd>& U) const {
  if (X.cols() != static_cast<Eigen::Index>(states_.size()) || U.cols() != static_cast<Eigen::Index>(inputs_.size()) ||
      (U.cols() > 0 && U.rows() != X.rows())) {
    throw InputError(fmt::format("library over {} states and {} inputs given X {}x{} and U {}x{}", states_.size(),
                                 inputs_.size(), X.rows(), X.cols(), U.rows(), U.cols()));
  }
  Eigen::MatrixXd theta(X.rows(), size());
  EvaluateRows(X, U, 0, theta);
  return theta;
}

Eigen::SparseMatrix<double> CandidateLibrary::EvaluateSparse(const Eigen::Ref<const Eigen::MatrixXd>& X,
                                                             const Eigen::Ref<const Eigen::MatrixXd>& U) const {
  if (X.cols() != static_cast<Eigen::Index>(states_.size()) || U.cols() != static_cast<Eigen::Index>(inputs_.size()) ||
      (U.cols() > 0 && U.rows() != X.rows())) {
    throw InputError(fmt::format("library over {} states and {} inputs given X {}x{} and U {}x{}", states_.size(),
                                 inputs_.size(), X.rows(), X.cols(), U.rows(), U.cols()));
  }
  // Built column by column directly in compressed form (no triplets, no sort); exact zeros dropped.
  const Eigen::Index m = X.rows();
  std::vector<int> outer(static_cast<size_t>(size()) + 1, 0);
  std::vector<int> inner;
  std::vector<double> values;
  inner.reserve(static_cast<size_t>(m * size()));
  values.reserve(static_cast<size_t>(m * size()));
  Eigen::VectorXd col(m);
  for (int j = 0; j < size(); ++j) {
    EvaluateTermRows(terms_[static_cast<size_t>(j)], X, U, 0, col);
    for (Eigen::Index i = 0; i < m; ++i) {
      if (col[i] != 0.0) {
        inner.push_back(static_cast<int>(i));
        values.push_back(col[i]);
      }
    }
    outer[static_cast<size_t>(j) + 1] = static_cast<int>(inner.size());
  }
  return Eigen::Map<const Eigen::SparseMatrix<double>>(m, size(), static_cast<Eigen::Index>(values.size()),
                                                       outer.data(), inner.data(), values.data());
}

}  // namespace mfdc
