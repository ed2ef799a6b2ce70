// The derivative chosen with an automatic Savitzky-Golay window (DerivativeMethod::kAuto): the
// fitted polynomial's derivative on a clean log, where central differences' truncation error
// dominates, and central differences of the smoothed signal on a noisy one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "core/scenario.h"
#include "solvers/sindy.h"
#include "tests/test_support.h"

namespace mfdc {
namespace {

// dx/dt = A x + B u under a held random input, h = 0.01 (coarse enough for eq. 7's truncation
// error to show), 60 s.
Scenario CoarseLinearLog(double noise_std) {
  const std::string text = R"({"format": "mfdc-scenario/1", "sample_time": 0.01, "duration": 60,
    "states": ["x1", "x2"], "inputs": ["u"],
    "inputs_schedule": [{"type": "random", "t_start": 0, "t_end": 60, "hold": 2, "amplitude": 1, "seed": 5}],
    "noise": {"std": )" + std::to_string(noise_std) + R"(, "seed": 9},
    "agents": [{"name": "lin", "model": "linear", "A": [[-0.3, 2], [-2, -0.3]], "B": [[1], [0.5]], "x0": [1, 0]}]})";
  return Scenario::FromJson(nlohmann::json::parse(text), "test");
}

struct DerivativeFit {
  std::string derivative;
  double worst = 0;  // largest |learned - true| coefficient
};

DerivativeFit IdentifyWithDerivative(const Scenario& sc, DerivativeMethod derivative) {
  IdentifyOptions o;
  o.stlsq.normalize_columns = true;
  o.stlsq.threshold_path = 24;
  o.sg_window = 0;
  o.derivative = derivative;
  SparseModel model;
  IdentifySummary summary;
  EXPECT_TRUE(Identify(o, test::AgentDataUpTo(sc, 0, 60), &model, &summary)) << summary.message;
  DerivativeFit fit;
  fit.derivative = model.options.value("derivative", "");
  const auto truth = sc.agents[0].dynamics.TrueCoefficients(model.states(), model.inputs());
  for (const auto& eq : model.states())
    for (const auto& term : model.library().Names())
      fit.worst = std::max(fit.worst, std::abs(truth.at(eq).value(term, 0.0) - model.Coefficient(eq, term)));
  return fit;
}

TEST(DerivativeChoice, CleanLogTakesThePolynomialsDerivative) {
  const Scenario sc = CoarseLinearLog(0);
  const DerivativeFit chosen = IdentifyWithDerivative(sc, DerivativeMethod::kAuto);
  const DerivativeFit central = IdentifyWithDerivative(sc, DerivativeMethod::kCentralDifference);
  EXPECT_EQ(chosen.derivative, "savgol");
  EXPECT_EQ(central.derivative, "central");
  // Eq. (7) at h = 0.01 leaves a truncation error of order h^2 x'''/6 in every row.
  EXPECT_LT(chosen.worst, 1e-6);
  EXPECT_GT(central.worst, 100 * chosen.worst);
}

TEST(DerivativeChoice, NoisyLogKeepsCentralDifferences) {
  const Scenario sc = CoarseLinearLog(0.01);
  const DerivativeFit chosen = IdentifyWithDerivative(sc, DerivativeMethod::kAuto);
  const DerivativeFit polynomial = IdentifyWithDerivative(sc, DerivativeMethod::kSavitzkyGolay);
  EXPECT_EQ(chosen.derivative, "central");
  EXPECT_EQ(polynomial.derivative, "savgol");
  EXPECT_LT(chosen.worst, 0.01);
}

}  // namespace
}  // namespace mfdc
