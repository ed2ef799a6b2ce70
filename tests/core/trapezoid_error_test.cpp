// TrapezoidErrorEstimate and LeftPointTrapezoid against the trapezoid rule's true error on
// integrals known in closed form.
#include "core/trapezoid_error.h"

#include <gtest/gtest.h>

#include <cmath>

namespace mfdc {
namespace {

// The rule over `steps` even steps of f on [0, T], with its estimate.
template <typename F>
TrapezoidErrorEstimate TrapezoidOver(F&& f, double T, int steps) {
  TrapezoidErrorEstimate rule;
  const double h = T / steps;
  for (int s = 0; s < steps; ++s) rule.Add(h, f(s * h), f((s + 1) * h));
  return rule;
}

TEST(TrapezoidErrorEstimate, MatchesTheRulesErrorOnFineSteps) {
  // int_0^2 e^{-3t} dt = (1 - e^{-6}) / 3: the estimate within 1 % of the rule's error, for an
  // even and an odd number of steps (the odd one's last step counts in both sums).
  auto f = [](double t) { return std::exp(-3 * t); };
  const double exact = (1 - std::exp(-6.0)) / 3;
  for (int steps : {200, 201}) {
    const TrapezoidErrorEstimate rule = TrapezoidOver(f, 2.0, steps);
    double sum = 0;
    const double h = 2.0 / steps;
    for (int s = 0; s < steps; ++s) sum += 0.5 * h * (f(s * h) + f((s + 1) * h));
    EXPECT_NEAR(rule.fine(), sum, 1e-15);
    const double error = std::abs(rule.fine() - exact);
    EXPECT_GT(error, 1e-6) << steps;  // the rule's error is large enough to measure
    EXPECT_NEAR(rule.Estimate() / error, 1.0, 0.01) << steps;
  }
}

TEST(TrapezoidErrorEstimate, TellsTheSizeOfTheErrorOfLongSteps) {
  // Steps as long as the integrand's time scale (h = 1, rate 1): not asymptotic, yet the estimate
  // is within a factor of 3 of the error, which is 8 % of the integral.
  auto f = [](double t) { return std::exp(-t); };
  const TrapezoidErrorEstimate rule = TrapezoidOver(f, 6.0, 6);
  const double exact = 1 - std::exp(-6.0);
  const double error = std::abs(rule.fine() - exact);
  EXPECT_GT(error, 0.05 * exact);
  EXPECT_GT(rule.Estimate(), error / 3);
  EXPECT_LT(rule.Estimate(), error * 3);
}

TEST(TrapezoidErrorEstimate, IsZeroWhereTheRuleIsExactAndNaNWithoutAPair) {
  // A linear integrand: the rule is exact over any steps, and the estimate is 0.
  const TrapezoidErrorEstimate rule = TrapezoidOver([](double t) { return 2 + 3 * t; }, 1.0, 7);
  EXPECT_NEAR(rule.fine(), 3.5, 1e-14);
  EXPECT_NEAR(rule.Estimate(), 0.0, 1e-14);
  // One step (or none) has no pair to compare with: no estimate, however far off the rule is.
  EXPECT_TRUE(std::isnan(TrapezoidErrorEstimate().Estimate()));
  EXPECT_TRUE(std::isnan(TrapezoidOver([](double t) { return std::exp(-t); }, 5.0, 1).Estimate()));
}

TEST(LeftPointTrapezoid, TurnsTheLeftPointSumIntoTheTrapezoidRule) {
  // int_0^1 t^2 dt = 1/3 over 10 steps: the trapezoid rule's error is h^2 / 6 exactly for t^2,
  // and the estimate |T_2h - T_h| / 3 = ((2h)^2 - h^2) / 18 is that error exactly too.
  auto f = [](double t) { return t * t; };
  const int steps = 10;
  const double h = 1.0 / steps;
  LeftPointTrapezoid rule;
  double left_point = 0;
  for (int k = 0; k < steps; ++k) {
    rule.StepStart(h, f(k * h));
    left_point += h * f(k * h);
  }
  const double total = left_point + rule.Finish(h, f(1.0));
  EXPECT_NEAR(total, 1.0 / 3 + h * h / 6, 1e-15);
  EXPECT_NEAR(rule.estimate().Estimate(), h * h / 6, 1e-15);
  // The same as the rule fed each step's two ends, bit for bit.
  const TrapezoidErrorEstimate direct = TrapezoidOver(f, 1.0, steps);
  EXPECT_EQ(rule.estimate().fine(), direct.fine());
  EXPECT_EQ(rule.estimate().Difference(), direct.Difference());
  // One step: the correction still makes it the trapezoid, and there is no estimate.
  LeftPointTrapezoid one;
  one.StepStart(2.0, 1.0);
  EXPECT_EQ(2.0 * 1.0 + one.Finish(2.0, 5.0), 6.0);
  EXPECT_TRUE(std::isnan(one.estimate().Estimate()));
}

}  // namespace
}  // namespace mfdc
