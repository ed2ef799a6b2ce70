// Inputs as they were applied (core/input_hold.h): a linear system driven by a smooth multisine
// (the input varies within each sample interval) and by a held random input (constant over each
// interval), integrated far more finely than sampled. The weak form and the trajectory refinement
// recover the truth with the matching hold, and are biased by the wrong one.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <fmt/format.h>

#include "core/counter_random.h"
#include "core/error.h"
#include "core/input_hold.h"
#include "solvers/sindy.h"
#include "solvers/trajectory_refinement.h"

namespace mfdc {
namespace {

// dx1/dt = -0.5 x1 + 2 x2 + u,  dx2/dt = -2 x1 - 0.3 x2 + 0.5 u.
constexpr double kA[2][2] = {{-0.5, 2.0}, {-2.0, -0.3}};
constexpr double kB[2] = {1.0, 0.5};

double Multisine(double t) { return std::sin(1.3 * t) + 0.5 * std::sin(3.7 * t + 1.0) + 0.3 * std::sin(7.1 * t + 2.0); }

// m samples every h; `held`: a random value in [-1, 1] held for 20 samples, else the multisine
// applied continuously. 100 RK4 substeps per sample with the input at each stage's time.
IdentificationData LinearSystemData(bool held, Eigen::Index m = 2000, double h = 0.01) {
  IdentificationData d;
  d.source = held ? "held" : "multisine";
  d.h = h;
  d.states = {"x1", "x2"};
  d.inputs = {"u"};
  d.X.resize(m, 2);
  d.U.resize(m, 1);
  auto input = [&](Eigen::Index i, double t) {
    if (held) return 2.0 * static_cast<double>(SplitMix64(SplitMix64(7) ^ static_cast<std::uint64_t>(i / 20)) >> 11) * 0x1.0p-53 - 1.0;
    return Multisine(t);
  };
  auto f = [&](const Eigen::Vector2d& x, double u) {
    return Eigen::Vector2d(kA[0][0] * x[0] + kA[0][1] * x[1] + kB[0] * u, kA[1][0] * x[0] + kA[1][1] * x[1] + kB[1] * u);
  };
  Eigen::Vector2d x(1.0, -0.5);
  constexpr int kSub = 100;
  const double dt = h / kSub;
  for (Eigen::Index i = 0; i < m; ++i) {
    d.X.row(i) = x.transpose();
    d.U(i, 0) = input(i, i * h);
    for (int s = 0; s < kSub; ++s) {
      const double t = i * h + s * dt;
      auto u = [&](double tt) { return held ? d.U(i, 0) : input(i, tt); };
      const Eigen::Vector2d k1 = f(x, u(t));
      const Eigen::Vector2d k2 = f(x + 0.5 * dt * k1, u(t + 0.5 * dt));
      const Eigen::Vector2d k3 = f(x + 0.5 * dt * k2, u(t + 0.5 * dt));
      const Eigen::Vector2d k4 = f(x + dt * k3, u(t + dt));
      x += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
  }
  return d;
}

double MaxCoefficientError(const SparseModel& model) {
  double worst = 0;
  for (int t = 0; t < 2; ++t) {
    const std::string eq = t == 0 ? "x1" : "x2";
    worst = std::max(worst, std::abs(model.Coefficient(eq, "x1") - kA[t][0]));
    worst = std::max(worst, std::abs(model.Coefficient(eq, "x2") - kA[t][1]));
    worst = std::max(worst, std::abs(model.Coefficient(eq, "u") - kB[t]));
  }
  return worst;
}

SparseModel Weak(const IdentificationData& data, InputHold hold) {
  IdentifyOptions o;
  o.library = "poly:1,input";
  o.formulation = Formulation::kWeak;
  o.input_hold = hold;
  SparseModel model;
  IdentifySummary summary;
  EXPECT_TRUE(Identify(o, data, &model, &summary)) << summary.message;
  return model;
}

// The truth with every coefficient 5 % off.
SparseModel PerturbedTruth() {
  const CandidateLibrary lib = CandidateLibrary::FromSpec("poly:1,input", {"x1", "x2"}, {"u"});
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(lib.size(), 2);
  for (int t = 0; t < 2; ++t) {
    g(lib.IndexOf("x1"), t) = 1.05 * kA[t][0];
    g(lib.IndexOf("x2"), t) = 0.95 * kA[t][1];
    g(lib.IndexOf("u"), t) = 1.05 * kB[t];
  }
  return SparseModel(SparseModel::Kind::kDynamics, lib, {"u"}, g);
}

double Refined(const IdentificationData& data, InputHold hold, TrajectoryRefinementSummary* summary) {
  SparseModel model = PerturbedTruth();
  TrajectoryRefinementOptions o;
  o.input_hold = hold;
  EXPECT_TRUE(RefineTrajectory(o, data, &model, summary)) << summary->message;
  return MaxCoefficientError(model);
}

TEST(InputHold, ParsesAndDetectsPiecewiseConstantInputs) {
  EXPECT_EQ(ParseEnum<InputHold>("zoh", "--input-hold"), InputHold::kZeroOrderHold);
  EXPECT_EQ(ParseEnum<InputHold>("linear", "--input-hold"), InputHold::kLinear);
  EXPECT_EQ(ParseEnum<InputHold>("cubic", "--input-hold"), InputHold::kCubic);
  EXPECT_EQ(NameOf(ParseEnum<InputHold>("auto", "--input-hold")), "auto");
  EXPECT_THROW(ParseEnum<InputHold>("foh", "--input-hold"), InputError);
  const auto held = LinearSystemData(true, 400), smooth = LinearSystemData(false, 400);
  EXPECT_NEAR(ZeroIncrementFraction(held.U)[0], 380.0 / 399.0, 1e-12);
  EXPECT_EQ(ZeroIncrementFraction(smooth.U)[0], 0.0);
  EXPECT_EQ(ResolveInputHold(InputHold::kAuto, held.U), InputHold::kZeroOrderHold);
  EXPECT_EQ(ResolveInputHold(InputHold::kAuto, smooth.U), InputHold::kCubic);
  EXPECT_EQ(ResolveInputHold(InputHold::kLinear, held.U), InputHold::kLinear);
  EXPECT_EQ(ResolveInputHold(InputHold::kAuto, Eigen::MatrixXd(400, 0)), InputHold::kZeroOrderHold);
}

TEST(InputHold, WeakFormRecoversEachKindOfInputWithItsHoldOnly) {
  const auto smooth = LinearSystemData(false), held = LinearSystemData(true);
  const double smooth_linear = MaxCoefficientError(Weak(smooth, InputHold::kLinear));
  const double smooth_zoh = MaxCoefficientError(Weak(smooth, InputHold::kZeroOrderHold));
  const double held_zoh = MaxCoefficientError(Weak(held, InputHold::kZeroOrderHold));
  const double held_linear = MaxCoefficientError(Weak(held, InputHold::kLinear));
  std::printf("weak: smooth linear %.3g zoh %.3g; held zoh %.3g linear %.3g\n", smooth_linear, smooth_zoh, held_zoh, held_linear);
  EXPECT_LT(smooth_linear, 1e-3);
  EXPECT_GT(smooth_zoh, 3 * smooth_linear);
  EXPECT_LT(held_zoh, 3e-3);  // the kinks at the switches: O(h^2) each
  EXPECT_GT(held_linear, 5 * held_zoh);
  // auto picks the right one for each and records it.
  const SparseModel a = Weak(smooth, InputHold::kAuto);
  EXPECT_EQ(a.options.value("input_hold", ""), "cubic");
  EXPECT_EQ(MaxCoefficientError(a), smooth_linear);  // the weak form interpolates either way
  EXPECT_EQ(Weak(held, InputHold::kAuto).options.value("input_hold", ""), "zoh");
}

TEST(InputHold, RefinementRecoversEachKindOfInputWithItsHoldOnly) {
  const auto smooth = LinearSystemData(false), held = LinearSystemData(true);
  TrajectoryRefinementSummary s;
  const double smooth_cubic = Refined(smooth, InputHold::kCubic, &s);
  EXPECT_FALSE(s.kept_start) << s.message;
  const double smooth_linear = Refined(smooth, InputHold::kLinear, &s);
  EXPECT_FALSE(s.kept_start) << s.message;
  const double smooth_zoh = Refined(smooth, InputHold::kZeroOrderHold, &s);
  const double held_zoh = Refined(held, InputHold::kZeroOrderHold, &s);
  EXPECT_FALSE(s.kept_start) << s.message;
  const double held_linear = Refined(held, InputHold::kLinear, &s);
  std::printf("refine: smooth cubic %.3g linear %.3g zoh %.3g; held zoh %.3g linear %.3g\n", smooth_cubic, smooth_linear,
              smooth_zoh, held_zoh, held_linear);
  EXPECT_LT(smooth_linear, 1e-4);
  EXPECT_GT(smooth_zoh, 10 * smooth_linear);
  // The line's midpoint error h^2 |u''| / 8 against the cubic's 3 h^4 |u''''| / 128.
  EXPECT_LT(smooth_cubic, smooth_linear / 10);
  EXPECT_LT(held_zoh, 1e-4);
  EXPECT_GT(held_linear, 10 * held_zoh);
}

}  // namespace
}  // namespace mfdc
