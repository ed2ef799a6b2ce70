#include "core/candidate_library.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"

namespace mfdc {
namespace {

TEST(CandidateLibrary, PaperLibraryHasEq23TermsInOrder) {
  const auto lib = CandidateLibrary::FromSpec("paper", {"x1", "x2"}, {"u"});
  const std::vector<std::string> expected = {"1",    "x1",      "x2",      "u",    "x1^2", "x1*x2", "x2^2",
                                             "x1^3", "x1^2*x2", "x1*x2^2", "x2^3", "x1*u", "x2*u"};
  EXPECT_EQ(lib.Names(), expected);
}

TEST(CandidateLibrary, SameTermsAsIssueSpellingInAnotherOrder) {
  const auto a = CandidateLibrary::FromSpec("paper", {"x1", "x2"}, {"u"}).Names();
  auto b = CandidateLibrary::FromSpec("const,poly:3,input,state*input", {"x1", "x2"}, {"u"}).Names();
  auto sa = a;
  std::sort(sa.begin(), sa.end());
  std::sort(b.begin(), b.end());
  EXPECT_EQ(sa, b);
}

TEST(CandidateLibrary, FamiliesAndCounts) {
  // polyxu:3 over 3 variables: C(3+3, 3) - 1 = 19 monomials of degree 1..3.
  EXPECT_EQ(CandidateLibrary::FromSpec("polyxu:3", {"x1", "x2"}, {"u"}).size(), 19);
  const auto trig = CandidateLibrary::FromSpec("trig:2", {"x1", "x2"}, {"u"}).Names();
  const std::vector<std::string> expected = {"sin(x1)", "cos(x1)", "sin(x2)", "cos(x2)",
                                             "sin(2*x1)", "cos(2*x1)", "sin(2*x2)", "cos(2*x2)"};
  EXPECT_EQ(trig, expected);
  // Duplicates named by two families appear once, at their first place.
  const auto dup = CandidateLibrary::FromSpec("poly:1,polyxu:1", {"x1", "x2"}, {"u"}).Names();
  EXPECT_EQ(dup, (std::vector<std::string>{"x1", "x2", "u"}));
  // Without inputs, input families contribute nothing (Theta(X) of eq. 12).
  EXPECT_EQ(CandidateLibrary::FromSpec("paper", {"x1", "x2"}, {}).size(), 10);
}

TEST(CandidateLibrary, ValuesDenseSparseAndRowsAgreeWithDirectFormulas) {
  const auto lib = CandidateLibrary::FromSpec("paper,trig:2", {"x1", "x2"}, {"u"});
  const int m = 50;
  Eigen::MatrixXd X(m, 2), U(m, 1);
  for (int i = 0; i < m; ++i) {
    X(i, 0) = std::sin(0.3 * i) - 0.2;
    X(i, 1) = std::cos(0.7 * i);
    U(i, 0) = (i % 7 == 0) ? 0.0 : 0.1 * i + 0.05;  // zero exactly where i % 7 == 0, whatever the rounding
  }
  const Eigen::MatrixXd dense = lib.EvaluateDense(X, U);
  const Eigen::MatrixXd sparse = Eigen::MatrixXd(lib.EvaluateSparse(X, U));
  EXPECT_EQ((dense - sparse).cwiseAbs().maxCoeff(), 0.0);
  for (int i = 0; i < m; ++i) {
    const double x1 = X(i, 0), x2 = X(i, 1), u = U(i, 0);
    EXPECT_DOUBLE_EQ(dense(i, lib.IndexOf("1")), 1.0);
    EXPECT_DOUBLE_EQ(dense(i, lib.IndexOf("x1^2*x2")), x1 * x1 * x2);
    EXPECT_DOUBLE_EQ(dense(i, lib.IndexOf("x1*x2^2")), x1 * x2 * x2);
    EXPECT_DOUBLE_EQ(dense(i, lib.IndexOf("x2*u")), x2 * u);
    EXPECT_DOUBLE_EQ(dense(i, lib.IndexOf("cos(2*x1)")), std::cos(2 * x1));
    EXPECT_DOUBLE_EQ(dense(i, lib.IndexOf("sin(x2)")), std::sin(x2));
  }
  // Sparse storage drops the exact zeros of u (every 7th sample).
  const auto s = lib.EvaluateSparse(X, U);
  EXPECT_EQ(s.col(lib.IndexOf("u")).nonZeros(), m - (m + 6) / 7);
  // A block of rows equals the same rows of the whole matrix.
  Eigen::MatrixXd block(10, lib.size());
  lib.EvaluateRows(X, U, 17, block);
  EXPECT_EQ((block - dense.middleRows(17, 10)).cwiseAbs().maxCoeff(), 0.0);
  // Term::Evaluate at one point agrees with the vectorised path.
  const double vars[3] = {X(5, 0), X(5, 1), U(5, 0)};
  for (int j = 0; j < lib.size(); ++j) EXPECT_NEAR(lib.term(j).Evaluate(vars), dense(5, j), 1e-15) << lib.term(j).name;
}

TEST(CandidateLibrary, FromTermNamesRoundTrips) {
  const auto lib = CandidateLibrary::FromSpec("paper,trig:2", {"theta", "omega"}, {"u1", "u2"});
  const auto back = CandidateLibrary::FromTermNames(lib.Names(), {"theta", "omega"}, {"u1", "u2"});
  EXPECT_EQ(back.Names(), lib.Names());
  EXPECT_THROW(CandidateLibrary::FromTermNames({"x9"}, {"x1"}, {"u"}), InputError);
}

TEST(CandidateLibrary, BadSpecsAreRefusedByName) {
  auto message = [](const std::string& spec) {
    try {
      CandidateLibrary::FromSpec(spec, {"x1", "x2"}, {"u"});
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("poly:0").find("poly:0"), std::string::npos);
  EXPECT_NE(message("cubic").find("'cubic' is unknown"), std::string::npos);
  EXPECT_NE(message("trig:x").find("trig:x"), std::string::npos);
  EXPECT_NE(message("const:2").find("takes no argument"), std::string::npos);
  EXPECT_THROW(CandidateLibrary::FromSpec("paper", {"x 1"}, {}), InputError);
}

}  // namespace
}  // namespace mfdc

namespace mfdc {
namespace {

std::string TermRefusal(const std::vector<std::string>& names, const std::vector<std::string>& states,
                        const std::vector<std::string>& inputs) {
  try {
    CandidateLibrary::FromTermNames(names, states, inputs);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(CandidateLibrary, TermNamesAreParsedOneByOne) {
  // Seven states and an input: degree 12 has C(19, 12) = 50388 monomials, none of them built.
  const std::vector<std::string> states = {"x1", "x2", "x3", "x4", "x5", "x6", "x7"};
  const auto lib = CandidateLibrary::FromTermNames({"x1^12", "x2*x7^3*u", "cos(3*x4)", "1"}, states, {"u"});
  ASSERT_EQ(lib.size(), 4);
  EXPECT_EQ(lib.term(0).exponents, (std::vector<int>{12, 0, 0, 0, 0, 0, 0, 0}));
  EXPECT_EQ(lib.term(1).exponents, (std::vector<int>{0, 1, 0, 0, 0, 0, 3, 1}));
  EXPECT_EQ(lib.term(2).kind, Term::Kind::kCos);
  EXPECT_EQ(lib.term(2).variable, 3);
  EXPECT_EQ(lib.term(2).frequency, 3);
  EXPECT_EQ(lib.term(3).kind, Term::Kind::kConstant);
  const double vars[8] = {1.5, 2, 0, 0.25, 0, 0, -1, 3};
  EXPECT_DOUBLE_EQ(lib.term(0).Evaluate(vars), std::pow(1.5, 12));
  EXPECT_DOUBLE_EQ(lib.term(1).Evaluate(vars), -6);
  EXPECT_DOUBLE_EQ(lib.term(2).Evaluate(vars), std::cos(0.75));
}

TEST(CandidateLibrary, NonCanonicalOrUnknownTermNamesAreRefused) {
  for (const char* bad : {"x2*x1", "x1*x1", "x1^1", "x1^13", "x1^6*x2^7", "sin(1*x1)", "sin(u)", "sin(13*x1)",
                                "x3", "", "*", "x1*", "x1^", "cos(x1", "x1^02"}) {
    EXPECT_NE(TermRefusal({bad}, {"x1", "x2"}, {"u"}).find("expected a canonical term"), std::string::npos) << bad;
  }
  EXPECT_EQ(TermRefusal({"x1", "x1"}, {"x1"}, {}), "library term 'x1' is listed twice");
  EXPECT_EQ(TermRefusal({"x1"}, {"x1", "x1"}, {}), "library: variable 'x1' is named twice");
}

TEST(CandidateLibrary, SizesFromInputAreBoundedBeforeTheWork) {
  std::vector<std::string> many;
  for (int i = 0; i < 3000; ++i) many.push_back(fmt::format("u{}", i));
  EXPECT_EQ(TermRefusal({"x1"}, {"x1"}, many), "library: expected at most 1000 states and inputs, found 1 states and 3000 inputs");
  EXPECT_NE(TermRefusal({"x1"}, {std::string(129, 'x')}, {}).find("of at most 128 characters"), std::string::npos);
  // poly:12 over 30 states: C(41, 12) = 7.0e9 terms, refused before one is built.
  std::vector<std::string> states;
  for (int i = 1; i <= 30; ++i) states.push_back(fmt::format("x{}", i));
  try {
    CandidateLibrary::FromSpec("const,poly:12", states, {"u"});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("family 'poly:12' takes the library past 10000 terms"), std::string::npos) << e.what();
  }
  EXPECT_EQ(CandidateLibrary::FromSpec("poly:2", states, {"u"}).size(), 30 + 465);
}

}  // namespace
}  // namespace mfdc
