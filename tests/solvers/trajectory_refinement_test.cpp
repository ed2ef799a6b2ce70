// Output-error refinement by multiple shooting, checked against the true coefficients of the
// oscillators of tests/data/small_scenario.json (h = 1e-3, 10 s of held random input) with
// Gaussian measurement noise added to the logged states.
#include "solvers/trajectory_refinement.h"

#include <gtest/gtest.h>

#include "tests/test_support.h"

#include <cmath>
#include <cstdio>

#include "core/counter_random.h"
#include "core/error.h"
#include "core/scenario.h"
#include "solvers/sindy.h"

namespace mfdc {
namespace {

using test::AgentDataUpTo;

Scenario SmallScenario(double noise_std, std::uint64_t seed) {
  Scenario sc = Scenario::Load(std::string(MFDC_TEST_DATA_DIR) + "/small_scenario.json");
  sc.noise_std = noise_std;
  sc.noise_seed = seed;
  return sc;
}


// The paper library's model with the given coefficients {target: {term: value}}.
SparseModel ModelFrom(const nlohmann::json& coefficients) {
  CandidateLibrary lib = CandidateLibrary::FromSpec("paper", {"x1", "x2"}, {"u"});
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(lib.size(), 2);
  for (int t = 0; t < 2; ++t) {
    const std::string target = t == 0 ? "x1" : "x2";
    for (const auto& [term, value] : coefficients[target].items()) g(lib.IndexOf(term), t) = value.get<double>();
  }
  return SparseModel(SparseModel::Kind::kDynamics, lib, {"u"}, g);
}

nlohmann::json Truth(const Scenario& sc, int a) {
  return sc.agents[static_cast<size_t>(a)].dynamics.TrueCoefficients({"x1", "x2"}, {"u"});
}

// Largest |model - truth| over every coefficient, and whether the patterns agree.
std::pair<double, bool> CompareToTruth(const SparseModel& model, const nlohmann::json& truth) {
  double worst = 0;
  bool pattern = true;
  for (const auto& eq : model.states())
    for (const auto& term : model.library().Names()) {
      const double tv = truth[eq].value(term, 0.0), mv = model.Coefficient(eq, term);
      worst = std::max(worst, std::abs(tv - mv));
      pattern &= (tv != 0.0) == (mv != 0.0);
    }
  return {worst, pattern};
}

TrajectoryRefinementOptions SmallOptions() {
  TrajectoryRefinementOptions o;
  o.segment_samples = 1000;  // 1 s at h = 1e-3
  return o;
}

TEST(RefineTrajectory, NoiseFreeConvergesToTheTruthFromAPerturbedStart) {
  const Scenario sc = SmallScenario(0, 1);
  const auto data = AgentDataUpTo(sc, 1, 10);
  SparseModel model = ModelFrom({{"x1", {{"x1", -0.25}, {"x2", 2.8}, {"u", 1.1}}}, {"x2", {{"x1", -2.1}, {"x2", -0.3}}}});
  TrajectoryRefinementSummary summary;
  ASSERT_TRUE(RefineTrajectory(SmallOptions(), data, &model, &summary)) << summary.message;
  EXPECT_EQ(summary.status, TrajectoryRefinementSummary::Status::kConverged) << summary.message;
  const auto [worst, pattern] = CompareToTruth(model, Truth(sc, 1));
  EXPECT_TRUE(pattern) << model.Equations();
  EXPECT_LT(worst, 1e-9) << model.Equations();  // the logs are this very RK4 map
  EXPECT_LT(summary.rms_after.maxCoeff(), 1e-9);
  EXPECT_GT(summary.rms_before.maxCoeff(), 1e-2);
  EXPECT_LT(summary.iterations, 30);
  EXPECT_EQ(summary.segments, 10);
}

// Two experiments of one agent (4 s each, 2 s apart: the state jumps between them) as one
// identification: the segments stay inside each stretch, so the fit reaches the truth; the same
// rows taken as one continuous log cannot be fitted across the jump.
TEST(RefineTrajectory, SeveralStretchesAreSimulatedEachOnItsOwn) {
  const Scenario sc = SmallScenario(0, 1);
  const auto full = AgentDataUpTo(sc, 1, 10);
  IdentificationData data = full;
  const Eigen::Index first = 4001, gap = 2000, rest = full.X.rows() - first - gap;
  data.X.resize(first + rest, full.X.cols());
  data.U.resize(first + rest, full.U.cols());
  data.X << full.X.topRows(first), full.X.bottomRows(rest);
  data.U << full.U.topRows(first), full.U.bottomRows(rest);
  data.stretch_starts = {first};
  const nlohmann::json start = {{"x1", {{"x1", -0.25}, {"x2", 2.8}, {"u", 1.1}}}, {"x2", {{"x1", -2.1}, {"x2", -0.3}}}};
  SparseModel model = ModelFrom(start);
  TrajectoryRefinementSummary summary;
  ASSERT_TRUE(RefineTrajectory(SmallOptions(), data, &model, &summary)) << summary.message;
  EXPECT_EQ(summary.segments, 8);  // 4 per stretch of 4 s
  const auto [worst, pattern] = CompareToTruth(model, Truth(sc, 1));
  EXPECT_TRUE(pattern) << model.Equations();
  EXPECT_LT(worst, 1e-9) << model.Equations();

  data.stretch_starts.clear();
  SparseModel joined = ModelFrom(start);
  RefineTrajectory(SmallOptions(), data, &joined, &summary);
  EXPECT_GT(CompareToTruth(joined, Truth(sc, 1)).first, 1e-4) << joined.Equations();
}

TEST(RefineTrajectory, NoisyStlsqStartIsImprovedManyTimesOverWithTheExactPattern) {
  const double sigma = 1e-2;
  const Scenario sc = SmallScenario(sigma, 7);
  const auto data = AgentDataUpTo(sc, 0, 10);
  SparseModel model;
  IdentifySummary id;
  ASSERT_TRUE(Identify(IdentifyOptions{}, data, &model, &id)) << id.message;
  const auto truth = Truth(sc, 0);
  const auto [start_error, start_pattern] = CompareToTruth(model, truth);
  // Derivative noise spoils the regression: spurious terms (x1*x2, x1*x2^2), errors ~ 0.07.
  EXPECT_GT(start_error, 5e-2) << model.Equations();
  EXPECT_FALSE(start_pattern) << model.Equations();
  const SparseModel start = model;
  TrajectoryRefinementSummary summary;
  ASSERT_TRUE(RefineTrajectory(SmallOptions(), data, &model, &summary)) << summary.message;
  EXPECT_EQ(summary.status, TrajectoryRefinementSummary::Status::kConverged) << summary.message;
  const auto [error, pattern] = CompareToTruth(model, truth);
  EXPECT_TRUE(pattern) << model.Equations() << summary.message;
  EXPECT_LT(error, 2e-3) << model.Equations();
  EXPECT_LT(error, start_error / 30) << model.Equations();
  // Noise estimate within 10 %, and every coefficient within 5 standard errors of the truth.
  EXPECT_NEAR(summary.noise_std, sigma, 0.1 * sigma);
  ASSERT_EQ(summary.standard_errors.rows(), model.library().size());
  for (int t = 0; t < 2; ++t)
    for (int j = 0; j < model.library().size(); ++j) {
      const std::string eq = t == 0 ? "x1" : "x2", term = model.library().term(j).name;
      const double se = summary.standard_errors(j, t), c = model.Coefficient(eq, term);
      if (c == 0.0) {
        EXPECT_EQ(se, 0.0);
        continue;
      }
      EXPECT_GT(se, 0.0);
      EXPECT_LT(std::abs(c - truth[eq].value(term, 0.0)), 5 * se) << eq << " " << term;
    }
  EXPECT_NEAR(summary.rms_after.maxCoeff(), sigma, 0.1 * sigma);
  EXPECT_GT(summary.rms_before.maxCoeff(), summary.rms_after.maxCoeff());
  EXPECT_FALSE(summary.kept_start) << summary.warning;
  EXPECT_LT(summary.output_error_refined, summary.output_error_start);
  // Every pruned term was a spurious one of the start.
  EXPECT_EQ(static_cast<int>(summary.pruned_terms.size()), start.NumActiveTerms() - model.NumActiveTerms());
  EXPECT_EQ(model.NumActiveTerms(), 5);
}

TEST(RefineTrajectory, PrunesAPlantedSpuriousTermAndKeepsItWhenPruningIsOff) {
  const Scenario sc = SmallScenario(1e-3, 3);
  const auto data = AgentDataUpTo(sc, 2, 10);
  const nlohmann::json start = {{"x1", {{"x1", -0.16}, {"x2", 1.02}, {"u", 0.97}, {"x1^3", 0.3}}},
                                {"x2", {{"x1", -0.98}, {"x2", -0.2}, {"x1*x2", -0.2}}}};
  SparseModel model = ModelFrom(start);
  TrajectoryRefinementSummary summary;
  ASSERT_TRUE(RefineTrajectory(SmallOptions(), data, &model, &summary)) << summary.message;
  const auto [error, pattern] = CompareToTruth(model, Truth(sc, 2));
  EXPECT_TRUE(pattern) << model.Equations();
  EXPECT_LT(error, 1e-3) << model.Equations();
  EXPECT_EQ(summary.pruned_terms, (std::vector<std::string>{"dx1/dt: x1^3", "dx2/dt: x1*x2"}));
  EXPECT_EQ(summary.fits, 2);

  SparseModel kept = ModelFrom(start);
  TrajectoryRefinementOptions o = SmallOptions();
  o.prune = false;
  ASSERT_TRUE(RefineTrajectory(o, data, &kept, &summary)) << summary.message;
  EXPECT_TRUE(summary.pruned_terms.empty());
  EXPECT_EQ(kept.NumActiveTerms(), 7);
  EXPECT_LT(std::abs(kept.Coefficient("x1", "x1^3")), 0.05);  // driven towards 0, not removed
  EXPECT_NE(kept.Coefficient("x1", "x1^3"), 0.0);
}

TEST(RefineTrajectory, StandardErrorsMatchTheMonteCarloSpread) {
  // Refinement from the truth on several noise seeds: the spread of the estimates against the
  // mean reported standard error (factor 2 either way, with 8 seeds the spread itself is +-25 %).
  const double sigma = 5e-3;
  const int seeds = 8;
  std::vector<Eigen::VectorXd> estimates;
  Eigen::VectorXd se_mean;
  TrajectoryRefinementOptions o = SmallOptions();
  o.stride = 2;
  for (int seed = 1; seed <= seeds; ++seed) {
    const Scenario sc = SmallScenario(sigma, static_cast<std::uint64_t>(seed));
    const auto data = AgentDataUpTo(sc, 0, 5);
    SparseModel model = ModelFrom(Truth(sc, 0));
    TrajectoryRefinementSummary summary;
    ASSERT_TRUE(RefineTrajectory(o, data, &model, &summary)) << summary.message;
    ASSERT_TRUE(summary.pruned_terms.empty());
    ASSERT_FALSE(summary.kept_start) << summary.warning;
    Eigen::VectorXd c(5), se(5);
    int i = 0;
    for (int t = 0; t < 2; ++t)
      for (int j = 0; j < model.library().size(); ++j)
        if (model.coefficients()(j, t) != 0.0) {
          c[i] = model.coefficients()(j, t);
          se[i++] = summary.standard_errors(j, t);
        }
    ASSERT_EQ(i, 5);
    estimates.push_back(c);
    se_mean = seed == 1 ? se : Eigen::VectorXd(se_mean + se);
    EXPECT_NEAR(summary.noise_std, sigma, 0.1 * sigma);
  }
  se_mean /= seeds;
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(5), var = Eigen::VectorXd::Zero(5);
  for (const auto& c : estimates) mean += c / seeds;
  for (const auto& c : estimates) var += (c - mean).cwiseAbs2() / (seeds - 1);
  for (int i = 0; i < 5; ++i) {
    const double spread = std::sqrt(var[i]);
    EXPECT_GT(spread, se_mean[i] / 2) << i;
    EXPECT_LT(spread, se_mean[i] * 2) << i;
  }
}

TEST(RefineTrajectory, DivergingStartIsAStatusAndLeavesTheModelUntouched) {
  const Scenario sc = SmallScenario(1e-3, 1);
  const auto data = AgentDataUpTo(sc, 0, 10);
  SparseModel model = ModelFrom({{"x1", {{"x1", 5.0}, {"x1^3", 20.0}}}, {"x2", {{"x2", 1.0}}}});
  const Eigen::MatrixXd before = model.coefficients();
  TrajectoryRefinementSummary summary;
  EXPECT_FALSE(RefineTrajectory(SmallOptions(), data, &model, &summary));
  EXPECT_EQ(summary.status, TrajectoryRefinementSummary::Status::kDiverged);
  EXPECT_NE(summary.message.find("diverges on segment 1"), std::string::npos) << summary.message;
  EXPECT_NE(summary.message.find("segment_samples"), std::string::npos) << summary.message;
  EXPECT_EQ(model.coefficients(), before);
  EXPECT_TRUE(summary.rms_before.size() == 0 || summary.rms_before.allFinite());
}

TEST(RefineTrajectory, RefusesBadOptionsAndMismatchedData) {
  const Scenario sc = SmallScenario(0, 1);
  const auto data = AgentDataUpTo(sc, 0, 1);
  SparseModel model = ModelFrom(Truth(sc, 0));
  TrajectoryRefinementSummary summary;
  auto message = [&](const TrajectoryRefinementOptions& o) {
    try {
      RefineTrajectory(o, data, &model, &summary);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  TrajectoryRefinementOptions o;
  o.segment_samples = 1;
  EXPECT_NE(message(o).find("segment_samples = 1"), std::string::npos);
  o = {};
  o.stride = 0;
  EXPECT_NE(message(o).find("stride = 0"), std::string::npos);
  o = {};
  o.continuity_weight = -1;
  EXPECT_NE(message(o).find("continuity_weight = -1"), std::string::npos);
  o = {};
  o.function_tolerance = 0;
  EXPECT_NE(message(o).find("function_tolerance = 0"), std::string::npos);
  o = {};
  o.threshold = std::nan("");
  EXPECT_NE(message(o).find("threshold = nan"), std::string::npos);
  o = {};
  o.max_iterations = 0;
  EXPECT_NE(message(o).find("max_iterations = 0"), std::string::npos);

  IdentificationData other = data;
  other.states = {"y1", "y2"};
  try {
    RefineTrajectory(TrajectoryRefinementOptions{}, other, &model, &summary);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("[y1, y2]"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace mfdc

namespace mfdc {
namespace {

TEST(AutomaticSegmentSamples, IsTwiceTheFastestStatesCorrelationTime) {
  // A sinusoid's autocorrelation cos(2 pi lag / P) falls below 1/e at lag = acos(1/e) P / (2 pi)
  // = 0.1918 P; the slower and the constant state do not set the scale.
  const Eigen::Index m = 20000;
  Eigen::MatrixXd X(m, 3);
  for (Eigen::Index i = 0; i < m; ++i) {
    X(i, 0) = std::sin(2 * M_PI * i / 5000.0);
    X(i, 1) = std::sin(2 * M_PI * i / 1000.0);
    X(i, 2) = 3.0;
  }
  const double expected = 2 * std::acos(std::exp(-1.0)) / (2 * M_PI) * 1000;  // 383.6
  EXPECT_NEAR(static_cast<double>(AutomaticSegmentSamples(X)), expected, 2 * 5.0);  // lag resolved to m / 4096
  // No state decorrelates within the data: one segment.
  EXPECT_EQ(AutomaticSegmentSamples(X.col(2)), m - 1);
  Eigen::MatrixXd ramp(m, 1);
  for (Eigen::Index i = 0; i < m; ++i) ramp(i, 0) = 1e-3 * i;
  EXPECT_GT(AutomaticSegmentSamples(ramp), m / 10);
}

// Lorenz (sigma 10, rho 28, beta 8/3), h = 2e-3, 5,000 samples, 100 RK4 substeps per sample,
// noise std 0.05 added to the logged states.
IdentificationData LorenzData() {
  IdentificationData d;
  d.source = "lorenz";
  d.h = 2e-3;
  d.states = {"x", "y", "z"};
  const Eigen::Index m = 5000;
  d.X.resize(m, 3);
  d.U.resize(m, 0);
  auto f = [](const Eigen::Vector3d& v) {
    return Eigen::Vector3d(10 * (v[1] - v[0]), v[0] * (28 - v[2]) - v[1], v[0] * v[1] - 8.0 / 3.0 * v[2]);
  };
  Eigen::Vector3d x(-8, 8, 27);
  const double dt = d.h / 100;
  for (Eigen::Index i = 0; i < m; ++i) {
    for (int c = 0; c < 3; ++c) {
      const double u1 = (static_cast<double>(SplitMix64(SplitMix64(11) ^ static_cast<std::uint64_t>(3 * i + c)) >> 11) + 0.5) * 0x1.0p-53;
      const double u2 = (static_cast<double>(SplitMix64(SplitMix64(12) ^ static_cast<std::uint64_t>(3 * i + c)) >> 11) + 0.5) * 0x1.0p-53;
      d.X(i, c) = x[c] + 0.05 * std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * u2);
    }
    for (int s = 0; s < 100; ++s) {
      const Eigen::Vector3d k1 = f(x), k2 = f(x + 0.5 * dt * k1), k3 = f(x + 0.5 * dt * k2), k4 = f(x + dt * k3);
      x += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
  }
  return d;
}

SparseModel LorenzModel(double scale) {
  const CandidateLibrary lib = CandidateLibrary::FromSpec("poly:1-2", {"x", "y", "z"}, {});
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(lib.size(), 3);
  g(lib.IndexOf("x"), 0) = -10 * scale;
  g(lib.IndexOf("y"), 0) = 10 * scale;
  g(lib.IndexOf("x"), 1) = 28 * scale;
  g(lib.IndexOf("y"), 1) = -1 * scale;
  g(lib.IndexOf("x*z"), 1) = -1 * scale;
  g(lib.IndexOf("x*y"), 2) = 1 * scale;
  g(lib.IndexOf("z"), 2) = -8.0 / 3.0 * scale;
  return SparseModel(SparseModel::Kind::kDynamics, lib, {}, g);
}

double LorenzError(const SparseModel& model) { return (model.coefficients() - LorenzModel(1).coefficients()).cwiseAbs().maxCoeff(); }

TEST(RefineTrajectory, ChaoticLogOnOneSegmentKeepsTheStartWithAWarning) {
  const auto data = LorenzData();
  SparseModel model = LorenzModel(1.02);
  const Eigen::MatrixXd start = model.coefficients();
  TrajectoryRefinementOptions o;
  o.segment_samples = data.X.rows();  // one segment of 10 s: many Lyapunov times
  TrajectoryRefinementSummary summary;
  ASSERT_TRUE(RefineTrajectory(o, data, &model, &summary)) << summary.message;
  EXPECT_EQ(summary.segments, 1);
  EXPECT_TRUE(summary.kept_start) << summary.message;
  EXPECT_EQ(model.coefficients(), start);
  EXPECT_NE(summary.warning.find("the start is kept"), std::string::npos) << summary.warning;
  EXPECT_NE(summary.warning.find("long against the data's time scale"), std::string::npos) << summary.warning;
  EXPECT_TRUE(!(summary.output_error_refined <= summary.output_error_start) || summary.status != TrajectoryRefinementSummary::Status::kConverged)
      << summary.message;

  // The automatic segments (the data's time scale) refine the same start towards the truth.
  SparseModel automatic = LorenzModel(1.02);
  ASSERT_TRUE(RefineTrajectory(TrajectoryRefinementOptions{}, data, &automatic, &summary)) << summary.message;
  std::printf("lorenz: segment %lld, output error %.4g -> %.4g, coefficient error %.3g\n",
              static_cast<long long>(summary.segment_samples), summary.output_error_start, summary.output_error_refined,
              LorenzError(automatic));
  EXPECT_FALSE(summary.kept_start) << summary.message;
  EXPECT_GE(summary.segment_samples, 50);
  EXPECT_LE(summary.segment_samples, 500);
  EXPECT_LT(summary.output_error_refined, summary.output_error_start);
  EXPECT_LT(LorenzError(automatic), 0.1 * LorenzError(LorenzModel(1.02)));
}

TEST(RefineTrajectory, AFitThatDoesNotConvergeKeepsTheStart) {
  const Scenario sc = SmallScenario(1e-2, 7);
  const auto data = AgentDataUpTo(sc, 0, 10);
  SparseModel model = ModelFrom({{"x1", {{"x1", -0.25}, {"x2", 2.8}, {"u", 1.1}}}, {"x2", {{"x1", -2.1}, {"x2", -0.3}}}});
  const Eigen::MatrixXd start = model.coefficients();
  TrajectoryRefinementOptions o = SmallOptions();
  o.max_iterations = 1;
  TrajectoryRefinementSummary summary;
  ASSERT_TRUE(RefineTrajectory(o, data, &model, &summary)) << summary.message;
  EXPECT_EQ(summary.status, TrajectoryRefinementSummary::Status::kNoConvergence);
  EXPECT_TRUE(summary.kept_start);
  EXPECT_EQ(model.coefficients(), start);
  EXPECT_NE(summary.warning.find("did not converge in 1 iterations"), std::string::npos) << summary.warning;
  EXPECT_GT(summary.output_error_start, 0);
}

TEST(RefineTrajectory, TheModelRecordSaysWhoseStandardErrorsItHolds) {
  const Scenario sc = SmallScenario(1e-2, 7);
  const auto data = AgentDataUpTo(sc, 0, 10);
  IdentifyOptions plain;
  SparseModel start, kept, refined;
  IdentifySummary s0, s1, s2;
  ASSERT_TRUE(Identify(plain, data, &start, &s0)) << s0.message;
  IdentifyOptions o = plain;
  o.refine = true;
  o.refinement.max_iterations = 1;  // stops short: the start is kept
  ASSERT_TRUE(Identify(o, data, &kept, &s1)) << s1.message;
  ASSERT_TRUE(s1.refinement.kept_start) << s1.refinement.message;
  EXPECT_EQ(kept.coefficients(), start.coefficients());
  // The start's errors stand, under their own name, and the warning is in both records.
  EXPECT_EQ(kept.fit["standard_errors_kind"], s0.standard_errors_kind);
  EXPECT_EQ(kept.fit["standard_errors"], start.fit["standard_errors"]);
  EXPECT_EQ(s1.warnings.back(), s1.refinement.warning);
  EXPECT_EQ(kept.fit["warnings"].back(), s1.refinement.warning);
  EXPECT_EQ(kept.fit["refinement"]["kept_start"], true);
  o.refinement.max_iterations = TrajectoryRefinementOptions{}.max_iterations;
  ASSERT_TRUE(Identify(o, data, &refined, &s2)) << s2.message;
  ASSERT_FALSE(s2.refinement.kept_start) << s2.refinement.warning;
  EXPECT_EQ(refined.fit["standard_errors_kind"], "output-error");
  EXPECT_EQ(s2.standard_errors, s2.refinement.standard_errors);
  EXPECT_NE(refined.fit["standard_errors"], start.fit["standard_errors"]);
  EXPECT_EQ(refined.fit["refinement"]["kept_start"], false);
}

}  // namespace
}  // namespace mfdc
