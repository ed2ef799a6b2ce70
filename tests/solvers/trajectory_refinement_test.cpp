// Output-error refinement by multiple shooting, checked against the true coefficients of the
// oscillators of tests/data/small_scenario.json (h = 1e-3, 10 s of held random input) with
// Gaussian measurement noise added to the logged states.
#include "solvers/trajectory_refinement.h"

#include <gtest/gtest.h>

#include "tests/test_support.h"

#include <cmath>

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
