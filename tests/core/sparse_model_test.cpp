#include "core/sparse_model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "core/error.h"

namespace mfdc {
namespace {

SparseModel Oscillator() {
  const auto lib = CandidateLibrary::FromSpec("paper", {"x1", "x2"}, {"u"});
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(lib.size(), 2);
  g(lib.IndexOf("x1"), 0) = -0.1;
  g(lib.IndexOf("x2"), 0) = 2;
  g(lib.IndexOf("u"), 0) = 1;
  g(lib.IndexOf("x1"), 1) = -2;
  g(lib.IndexOf("x2"), 1) = -0.1;
  return SparseModel(SparseModel::Kind::kDynamics, lib, {"u"}, g);
}

TEST(SparseModel, PrintsEquations) {
  EXPECT_EQ(Oscillator().Equations(), "dx1/dt = -0.1 x1 + 2 x2 + 1 u\ndx2/dt = -2 x1 - 0.1 x2\n");
}

TEST(SparseModel, JsonRoundTripKeepsOnlyNonZeros) {
  const SparseModel m = Oscillator();
  const auto j = m.ToJson();
  EXPECT_EQ(j["format"], "mfdc-model/1");
  EXPECT_EQ(j["coefficients"]["x1"].size(), 3u);
  EXPECT_EQ(j["coefficients"]["x2"].size(), 2u);
  EXPECT_EQ(j["coefficients"]["x1"]["x2"], 2.0);
  const std::string path = (std::filesystem::temp_directory_path() / "mfdc_model_test.json").string();
  m.Save(path);
  const SparseModel back = SparseModel::Load(path);
  std::filesystem::remove(path);
  EXPECT_EQ(back.coefficients(), m.coefficients());
  EXPECT_EQ(back.library().Names(), m.library().Names());
}

TEST(SparseModel, RejectsMalformedFilesByKey) {
  auto j = Oscillator().ToJson();
  j["coefficients"]["x1"]["x7"] = 1.0;
  try {
    SparseModel::FromJson(j, "m.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("m.json: coefficients.x1.x7: expected a term listed in 'terms'"), std::string::npos) << e.what();
  }
  j = Oscillator().ToJson();
  j.erase("terms");
  EXPECT_THROW(SparseModel::FromJson(j, "m.json"), InputError);
  j = Oscillator().ToJson();
  j["format"] = "other/2";
  EXPECT_THROW(SparseModel::FromJson(j, "m.json"), InputError);
}

TEST(SparseModel, SimulationMatchesTheClosedFormSolution) {
  // With u = 0: x(t) = exp(-0.1 t) [cos 2t, -sin 2t] from x0 = (1, 0).
  const SparseModel m = Oscillator();
  const double h = 1e-3;
  const int steps = 5000;
  const Eigen::MatrixXd U = Eigen::MatrixXd::Zero(steps + 1, 1);
  const Eigen::MatrixXd X = m.Simulate(Eigen::Vector2d(1, 0), U, h);
  const double t = steps * h;
  EXPECT_NEAR(X(steps, 0), std::exp(-0.1 * t) * std::cos(2 * t), 1e-11);
  EXPECT_NEAR(X(steps, 1), -std::exp(-0.1 * t) * std::sin(2 * t), 1e-11);
}

TEST(SparseModel, DivergenceIsDetected) {
  const auto lib = CandidateLibrary::FromSpec("poly:2", {"x"}, {});
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(lib.size(), 1);
  g(lib.IndexOf("x^2"), 0) = 1;  // dx/dt = x^2 blows up at t = 1 from x0 = 1
  const SparseModel m(SparseModel::Kind::kDynamics, lib, {}, g);
  Eigen::Index at = -1;
  const Eigen::MatrixXd X = m.Simulate(Eigen::VectorXd::Ones(1), Eigen::MatrixXd::Zero(3001, 0), 1e-3, 1, &at);
  EXPECT_GT(at, 900);
  EXPECT_LT(at, 1100);
  EXPECT_TRUE(X.allFinite());
}

}  // namespace
}  // namespace mfdc
