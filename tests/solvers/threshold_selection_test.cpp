// The threshold chosen from the data (StlsqOptions::threshold_path), thresholds on scaled
// coefficients at any units, and the warnings Identify attaches to a doubtful model.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <tuple>

#include "core/error.h"
#include "core/scenario.h"
#include "solvers/sindy.h"
#include "solvers/stlsq.h"
#include "tests/test_support.h"

namespace mfdc {
namespace {

using test::AgentDataUpTo;

// One linear agent dx/dt = A x + B u under a held random input, h = 1e-3, 40 s.
Scenario LinearScenario(const std::string& A, const std::string& B, double noise_std = 0, double amplitude = 2,
                        const std::string& x0 = "[1, 0]") {
  const std::string text = R"({"format": "mfdc-scenario/1", "sample_time": 1e-3, "duration": 40,
    "states": ["x1", "x2"], "inputs": ["u"],
    "inputs_schedule": [{"type": "random", "t_start": 0, "t_end": 40, "hold": 0.4, "amplitude": )" + std::to_string(amplitude) + R"(, "seed": 3}],
    "noise": {"std": )" + std::to_string(noise_std) + R"(, "seed": 7},
    "agents": [{"name": "lin", "model": "linear", "A": )" + A + R"(, "B": )" + B + R"(, "x0": )" + x0 + R"(}]})";
  return Scenario::FromJson(nlohmann::json::parse(text), "test");
}

IdentifyOptions AutoOptions() {
  IdentifyOptions o;
  o.stlsq.normalize_columns = true;
  o.stlsq.threshold_path = 24;
  o.sg_window = 0;  // chosen by GCV, as on the command line
  return o;
}

// Terms whose activity differs from the truth, and the largest |learned - true|.
struct Comparison {
  int wrong_terms = 0;
  double worst = 0;
};

Comparison Compare(const SparseModel& model, const AgentDynamics& truth) {
  const auto t = truth.TrueCoefficients(model.states(), model.inputs());
  Comparison c;
  for (const auto& eq : model.states())
    for (const auto& term : model.library().Names()) {
      const double tv = t[eq].value(term, 0.0), mv = model.Coefficient(eq, term);
      c.worst = std::max(c.worst, std::abs(tv - mv));
      c.wrong_terms += (tv != 0.0) != (mv != 0.0);
    }
  return c;
}

bool HasWarning(const IdentifySummary& s, const std::string& text) {
  return std::any_of(s.warnings.begin(), s.warnings.end(), [&](const std::string& w) { return w.find(text) != std::string::npos; });
}

TEST(ThresholdPath, KeepsASmallTrueCoefficientThatAFixedThresholdDrops) {
  // dx1/dt = -0.05 x1 + 2 x2 + u: the -0.05 is at the old fixed threshold; scaled by
  // rms(x1) / rms(dx1/dt) it is smaller still.
  const Scenario sc = LinearScenario("[[-0.05, 2], [-2, -0.3]]", "[[1], [0]]");
  const auto data = AgentDataUpTo(sc, 0, 40);
  SparseModel model;
  IdentifySummary summary;
  ASSERT_TRUE(Identify(AutoOptions(), data, &model, &summary)) << summary.message;
  const Comparison c = Compare(model, sc.agents[0].dynamics);
  EXPECT_EQ(c.wrong_terms, 0) << model.Equations();
  EXPECT_LT(c.worst, 1e-4) << model.Equations();
  EXPECT_TRUE(summary.warnings.empty()) << summary.warnings.front();
  EXPECT_EQ(summary.stlsq.path_length, 24);
  ASSERT_EQ(model.fit["threshold"].size(), 2u);

  // A fixed threshold above the term's scaled size drops it; the residual of dx1/dt then leaves
  // the whole library's far behind, and the model says so.
  IdentifyOptions fixed;
  fixed.stlsq.normalize_columns = true;
  fixed.stlsq.threshold = 0.1;
  SparseModel dropped;
  IdentifySummary ds;
  ASSERT_TRUE(Identify(fixed, data, &dropped, &ds)) << ds.message;
  EXPECT_EQ(dropped.Coefficient("x1", "x1"), 0.0) << dropped.Equations();
  EXPECT_GT(ds.residual_rms[0], 100 * ds.full_residual_rms[0]);
  EXPECT_TRUE(HasWarning(ds, "dx1/dt: residual rms")) << dropped.Equations();
  EXPECT_FALSE(HasWarning(ds, "dx2/dt: residual rms"));
}

TEST(ThresholdPath, KeepsASmallTrueTermTheNoiseHidesFromTheResidualRule) {
  // The paper's first oscillator (a damping of 0.1 beside a frequency of 2) over its 25 s of
  // random input, at noise std 0.05: dropping -0.1 x1 moves the residual of dx1/dt less than the
  // rule's 10 %, but the whole library's fit holds it more than kSignificantT block-jackknife
  // standard errors out, where no spurious term is.
  const Scenario sc = Scenario::FromJson(nlohmann::json::parse(R"({"format": "mfdc-scenario/1",
    "sample_time": 5e-5, "duration": 25, "states": ["x1", "x2"], "inputs": ["u"],
    "inputs_schedule": [{"type": "random", "t_start": 0, "t_end": 25, "hold": 0.5, "amplitude": 1, "seed": 2024}],
    "noise": {"std": 0.05, "seed": 1},
    "agents": [{"name": "osc1", "model": "linear", "A": [[-0.1, 2], [-2, -0.1]], "B": [[1], [0]], "x0": [1, 0]}]})"),
                                         "test");
  const auto data = AgentDataUpTo(sc, 0, 25);
  IdentifyOptions residual_rule_only = AutoOptions();
  SparseModel dropped;
  IdentifySummary ds;
  ASSERT_TRUE(Identify(residual_rule_only, data, &dropped, &ds)) << ds.message;
  EXPECT_GT(Compare(dropped, sc.agents[0].dynamics).wrong_terms, 0) << dropped.Equations();

  IdentifyOptions guarded = AutoOptions();
  guarded.stlsq.keep_significant_t = kSignificantT;
  SparseModel kept;
  IdentifySummary ks;
  ASSERT_TRUE(Identify(guarded, data, &kept, &ks)) << ks.message;
  const Comparison c = Compare(kept, sc.agents[0].dynamics);
  EXPECT_EQ(c.wrong_terms, 0) << kept.Equations();
  EXPECT_LT(c.worst, 0.01) << kept.Equations();
  EXPECT_TRUE(ks.warnings.empty()) << ks.warnings.front();
  // The jackknife errors are several times the nominal ones of the same whole-library fit (the
  // residuals of a smoothed log are correlated over the window), and the model records its own
  // coefficients' jackknife errors, within 3 of which the actual errors lie.
  const int x1 = kept.library().IndexOf("x1");
  ASSERT_GE(x1, 0);
  ASSERT_EQ(ks.full_standard_errors.rows(), kept.library().size());
  // `options` at a fixed threshold instead of the path.
  auto fixed_threshold = [&](IdentifyOptions options, double threshold, SparseModel* model, IdentifySummary* summary) {
    options.stlsq.threshold_path = 0;
    options.stlsq.threshold = threshold;
    return Identify(options, data, model, summary);
  };
  SparseModel whole_model;
  IdentifySummary ws;
  ASSERT_TRUE(fixed_threshold(residual_rule_only, 0, &whole_model, &ws)) << ws.message;
  EXPECT_EQ(ws.standard_errors_kind, "nominal-least-squares");
  EXPECT_GT(ks.full_standard_errors(x1, 0), 3 * ws.standard_errors(x1, 0));
  EXPECT_EQ(ks.standard_errors_kind, "block-jackknife");
  EXPECT_EQ(kept.fit["standard_errors_kind"], "block-jackknife");
  for (const auto& [eq, term, truth] : {std::tuple{"x1", "x1", -0.1}, {"x1", "x2", 2.0}, {"x1", "u", 1.0}, {"x2", "x1", -2.0}, {"x2", "x2", -0.1}}) {
    const int j = kept.library().IndexOf(term), k = std::string(eq) == "x1" ? 0 : 1;
    EXPECT_GT(ks.standard_errors(j, k), 0) << eq << " " << term;
    EXPECT_LT(std::abs(kept.Coefficient(eq, term) - truth), 3 * ks.standard_errors(j, k)) << eq << " " << term;
  }

  // A fixed threshold above the term drops it, and the model says which term, with its |t|.
  SparseModel fixed_model;
  IdentifySummary fs;
  ASSERT_TRUE(fixed_threshold(guarded, 0.1, &fixed_model, &fs)) << fs.message;
  EXPECT_EQ(fixed_model.Coefficient("x1", "x1"), 0.0) << fixed_model.Equations();
  EXPECT_TRUE(HasWarning(fs, "dx1/dt: dropped x1 (")) << fixed_model.Equations();
}

TEST(ThresholdPath, DropsTheSpuriousTermsNoiseLeavesAboveAFixedThreshold) {
  // States of rms 0.09 (small units) with 1% noise (std 1e-3): the paper's fixed 0.05 on raw
  // coefficients keeps cubic terms of |c| 0.05-0.1 the truth does not have; the path does not.
  const Scenario sc = LinearScenario("[[-0.1, 2], [-2, -0.1]]", "[[1], [0]]", 0.001, 0.2, "[0.2, 0]");
  const auto data = AgentDataUpTo(sc, 0, 40);
  SparseModel plain, chosen;
  IdentifySummary ps, cs;
  IdentifyOptions paper;  // the paper's fixed 0.05 on raw coefficients
  paper.sg_window = 0;
  ASSERT_TRUE(Identify(paper, data, &plain, &ps)) << ps.message;
  ASSERT_TRUE(Identify(AutoOptions(), data, &chosen, &cs)) << cs.message;
  EXPECT_GT(Compare(plain, sc.agents[0].dynamics).wrong_terms, 0) << plain.Equations();
  const Comparison c = Compare(chosen, sc.agents[0].dynamics);
  EXPECT_EQ(c.wrong_terms, 0) << chosen.Equations();
  EXPECT_LT(c.worst, 0.01) << chosen.Equations();
}

TEST(ThresholdPath, SameModelAtAnyUnits) {
  const Scenario sc = LinearScenario("[[-0.1, 2], [-2, -0.1]]", "[[1], [0]]");
  const auto data = AgentDataUpTo(sc, 0, 20);
  SparseModel reference;
  IdentifySummary rs;
  ASSERT_TRUE(Identify(AutoOptions(), data, &reference, &rs)) << rs.message;
  ASSERT_EQ(Compare(reference, sc.agents[0].dynamics).wrong_terms, 0) << reference.Equations();
  for (const double scale : {1e-8, 1e8}) {
    IdentificationData scaled = data;
    scaled.X *= scale;
    scaled.U *= scale;
    SparseModel model;
    IdentifySummary s;
    ASSERT_TRUE(Identify(AutoOptions(), scaled, &model, &s)) << s.message;
    const Eigen::MatrixXd& a = model.coefficients();
    const Eigen::MatrixXd& b = reference.coefficients();
    EXPECT_TRUE(((a.array() != 0) == (b.array() != 0)).all()) << scale << "\n" << model.Equations();
    // The linear terms carry the dynamics and do not change with the units.
    for (Eigen::Index k = 0; k < a.cols(); ++k)
      for (Eigen::Index j = 0; j < a.rows(); ++j)
        if (b(j, k) != 0) {
          EXPECT_NEAR(a(j, k), b(j, k), 1e-6 * std::abs(b(j, k))) << scale << " " << j << " " << k;
        }
    EXPECT_TRUE(s.warnings.empty()) << scale << ": " << s.warnings.front();
  }
}

TEST(IdentifyWarnings, ZeroModelUnusedInputAndInputlessLibrary) {
  // B = 0: the input does nothing, so no term in it survives.
  const Scenario sc = LinearScenario("[[-0.1, 2], [-2, -0.1]]", "[[0], [0]]");
  const auto data = AgentDataUpTo(sc, 0, 20);
  SparseModel model;
  IdentifySummary s;
  ASSERT_TRUE(Identify(AutoOptions(), data, &model, &s)) << s.message;
  EXPECT_TRUE(HasWarning(s, "input 'u' enters no equation")) << model.Equations();
  EXPECT_EQ(model.fit["warnings"].size(), s.warnings.size());
  EXPECT_NEAR(model.Coefficient("x1", "x2"), 2.0, 1e-4);

  IdentifyOptions poly = AutoOptions();
  poly.library = "poly:2";
  SparseModel p;
  IdentifySummary psum;
  ASSERT_TRUE(Identify(poly, AgentDataUpTo(LinearScenario("[[-0.1, 2], [-2, -0.1]]", "[[1], [0]]"), 0, 20), &p, &psum));
  EXPECT_TRUE(HasWarning(psum, "has no term in the inputs [u]")) << p.Equations();

  IdentifyOptions huge;
  huge.stlsq.threshold = 1e6;
  SparseModel zero;
  IdentifySummary zs;
  ASSERT_TRUE(Identify(huge, data, &zero, &zs)) << zs.message;
  EXPECT_EQ(zero.NumActiveTerms(), 0);
  EXPECT_TRUE(HasWarning(zs, "no active term")) << zero.Equations();
}

TEST(ResidualAccepted, ToleranceAndFloor) {
  StlsqOptions o;  // tolerance 0.1, floor 1e-3
  EXPECT_TRUE(ResidualAccepted(o, 1.1, 1.0, 0.0));
  EXPECT_FALSE(ResidualAccepted(o, 1.11, 1.0, 0.0));
  EXPECT_TRUE(ResidualAccepted(o, 1e-3, 0.0, 1.0));   // the floor: rounding-level residuals
  EXPECT_FALSE(ResidualAccepted(o, 2e-3, 0.0, 1.0));
}

TEST(LooksLikeInput, NamesOfInputs) {
  for (const char* name : {"u", "u1", "u_left", "force", "Force", "tau", "tau2", "torque_z", "cmd", "action"})
    EXPECT_TRUE(LooksLikeInput(name)) << name;
  for (const char* name : {"x1", "v", "forced", "theta", "position", ""}) EXPECT_FALSE(LooksLikeInput(name)) << name;
}

TEST(SelectIdentificationColumns, GuessedRolesAndLeftOutColumns) {
  const std::vector<std::string> names{"time", "x1", "x2", "force", "extra"};
  const auto guessed = SelectIdentificationColumns("log.csv", names, 0, {}, {});
  EXPECT_EQ(guessed.inputs, std::vector<std::string>{"force"});
  EXPECT_EQ(guessed.states, (std::vector<std::string>{"x1", "x2", "extra"}));
  EXPECT_TRUE(guessed.states_guessed && guessed.inputs_guessed);
  EXPECT_EQ(guessed.time, "time");
  EXPECT_NE(guessed.Describe().find("inputs [force]"), std::string::npos) << guessed.Describe();
  // --states without --inputs: the inputs are still guessed; the column neither names is left out.
  const auto states_only = SelectIdentificationColumns("log.csv", names, 0, {"x1", "x2"}, {});
  EXPECT_EQ(states_only.inputs, std::vector<std::string>{"force"});
  EXPECT_EQ(states_only.unused, std::vector<std::string>{"extra"});
  ASSERT_EQ(states_only.Warnings().size(), 1u);
  EXPECT_NE(states_only.Warnings()[0].find("[extra] left out"), std::string::npos) << states_only.Warnings()[0];
  EXPECT_THROW(SelectIdentificationColumns("log.csv", names, 0, {"x1", "force"}, {"force"}), InputError);
}

}  // namespace
}  // namespace mfdc
