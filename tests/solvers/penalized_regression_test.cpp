#include "solvers/penalized_regression.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fmt/format.h>

#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "core/error.h"
#include "solvers/coordinate_descent.h"
#include "solvers/least_squares.h"

namespace mfdc {
namespace {

const std::string kDataDir = std::string(MFDC_TEST_DATA_DIR) + "/lasso/";

// A numeric CSV with a header row of column names.
struct Table {
  std::vector<std::string> names;
  Eigen::MatrixXd values;
};

Table ReadCsv(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  Table t;
  std::string line, cell;
  std::getline(in, line);
  std::stringstream header(line);
  while (std::getline(header, cell, ',')) t.names.push_back(cell);
  std::vector<double> v;
  Eigen::Index rows = 0;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::stringstream row(line);
    while (std::getline(row, cell, ',')) v.push_back(std::stod(cell));
    ++rows;
  }
  const Eigen::Index cols = static_cast<Eigen::Index>(t.names.size());
  EXPECT_EQ(static_cast<Eigen::Index>(v.size()), rows * cols) << path;
  t.values = Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(v.data(), rows, cols);
  return t;
}

nlohmann::json Reference() {
  std::ifstream in(kDataDir + "reference.json");
  return nlohmann::json::parse(in);
}

struct Case {
  Table X;
  Eigen::VectorXd y;
};

const Case& LoadCase(const std::string& name) {
  static std::map<std::string, Case> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return it->second;
  const nlohmann::json ref = Reference()["cases"][name];
  Case c;
  c.X = ReadCsv(kDataDir + ref["X"].get<std::string>());
  c.y = ReadCsv(kDataDir + ref["y"].get<std::string>()).values.col(0);
  return cache.emplace(name, std::move(c)).first->second;
}

// The elastic-net objective straight from the data (no reduction), for checking.
double DenseObjective(const Eigen::MatrixXd& X, const Eigen::VectorXd& y, const Eigen::VectorXd& w, double alpha,
                      double l1_ratio) {
  const double m = static_cast<double>(X.rows());
  return (y - X * w).squaredNorm() / (2 * m) + alpha * l1_ratio * w.lpNorm<1>() +
         0.5 * alpha * (1 - l1_ratio) * w.squaredNorm();
}

TEST(PenalizedRegression, MatchesScikitLearnReferenceFits) {
  const nlohmann::json ref = Reference();
  int fits = 0;
  for (const auto& [name, spec] : ref["cases"].items()) {
    const Case& c = LoadCase(name);
    ASSERT_EQ(c.X.values.rows(), spec["rows"].get<Eigen::Index>());
    ASSERT_EQ(c.X.values.cols(), spec["columns"].get<Eigen::Index>());
    for (const auto& fit : spec["fits"]) {
      const double alpha = fit["alpha"], l1_ratio = fit["l1_ratio"], objective = fit["objective"];
      Eigen::VectorXd expected(c.X.values.cols());
      for (size_t j = 0; j < c.X.names.size(); ++j) expected[static_cast<Eigen::Index>(j)] = fit["coefficients"][c.X.names[j]];
      PenalizedOptions o;
      o.method = l1_ratio == 1.0 ? PenalizedMethod::kLasso : PenalizedMethod::kElasticNet;
      o.alpha = alpha;
      o.l1_ratio = l1_ratio;
      const std::string what = fmt::format("{} alpha {} l1_ratio {}", name, alpha, l1_ratio);
      Eigen::MatrixXd gamma, gamma_cd;
      PenalizedSummary summary, summary_cd;
      ASSERT_TRUE(PenalizedRegression(o, c.X.values, c.y, &gamma, &summary)) << what << ": " << summary.message;
      EXPECT_EQ(summary.status, PenalizedSummary::Status::kConverged) << what << ": " << summary.message;
      EXPECT_LT(summary.kkt_violation, 1e-10) << what;
      EXPECT_NEAR(summary.objective[0], objective, 1e-8 * objective) << what;
      EXPECT_NEAR(DenseObjective(c.X.values, c.y, gamma.col(0), alpha, l1_ratio), objective, 1e-8 * objective) << what;
      EXPECT_LT((gamma.col(0) - expected).cwiseAbs().maxCoeff(), 1e-5) << what;
      // Same zero pattern as the reference.
      for (Eigen::Index j = 0; j < expected.size(); ++j) EXPECT_EQ(gamma(j, 0) != 0, expected[j] != 0) << what << " term " << j;

      o.solver = PenalizedSolver::kCoordinateDescent;
      o.tolerance = 1e-11;
      ASSERT_TRUE(PenalizedRegression(o, c.X.values, c.y, &gamma_cd, &summary_cd)) << what;
      // Coordinate descent stops on the KKT conditions of the Gram form; the summary recomputes
      // them on the factor, which agrees to rounding (about 1e-11 here), not to the last digit.
      EXPECT_LT(summary_cd.kkt_violation, 1e-9) << what << ": " << summary_cd.message;
      EXPECT_NEAR(summary_cd.objective[0], summary.objective[0], 1e-8 * objective) << what;
      EXPECT_LT((gamma_cd - gamma).cwiseAbs().maxCoeff(), 1e-6) << what;
      ++fits;
    }
  }
  EXPECT_EQ(fits, 16);
}

// y1 = x1 + x2, y2 = x1 - x2 with x3 = 0.6 (x1 + x2) + 0.53 z correlated with both true terms and
// x4 independent: the lasso's irrepresentable condition fails for y1 (0.6 + 0.6 = 1.2 > 1), so at
// every alpha where it keeps x1 and x2 it also keeps x3; the group condition holds
// (||0.6 (1, 1) / sqrt 2 + 0.6 (1, -1) / sqrt 2|| = 0.85 < 1), and the adaptive weights push x3 out.
struct Confounded {
  Eigen::MatrixXd theta, Y;
};

Confounded MakeConfounded() {
  const int m = 2000;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0, 1);
  Confounded s;
  s.theta.resize(m, 4);
  s.Y.resize(m, 2);
  for (int i = 0; i < m; ++i) {
    const double x1 = g(rng), x2 = g(rng), z = g(rng), x4 = g(rng);
    s.theta.row(i) << x1, x2, 0.6 * (x1 + x2) + std::sqrt(0.28) * z, x4;
    s.Y(i, 0) = x1 + x2 + 0.05 * g(rng);
    s.Y(i, 1) = x1 - x2 + 0.05 * g(rng);
  }
  return s;
}

Eigen::MatrixXd Reduce(const Eigen::MatrixXd& theta, const Eigen::MatrixXd& Y) {
  StreamingQr qr(static_cast<int>(theta.cols() + Y.cols()));
  Eigen::MatrixXd block(theta.rows(), theta.cols() + Y.cols());
  block << theta, Y;
  qr.AddRows(block);
  return qr.R();
}

TEST(PenalizedRegression, AdaptiveAndGroupLassoRecoverSupportWhereLassoDoesNot) {
  const Confounded s = MakeConfounded();
  const Eigen::MatrixXd R = Reduce(s.theta, s.Y);
  const Eigen::Index m = s.theta.rows();

  // Lasso path: whenever x1 and x2 are in y1's model, so is x3.
  PenalizedOptions o;
  o.method = PenalizedMethod::kLasso;
  PenalizedPathSummary lasso;
  ASSERT_TRUE(PenalizedPath(o, R, 4, m, 30, &lasso)) << lasso.message;
  int with_true_terms = 0;
  for (const auto& point : lasso.points) {
    if (point.gamma(0, 0) != 0 && point.gamma(1, 0) != 0) {
      ++with_true_terms;
      EXPECT_NE(point.gamma(2, 0), 0) << "alpha " << point.alpha;
    }
  }
  EXPECT_GT(with_true_terms, 10);
  // x3 is the first term to enter y1's model.
  PenalizedSummary summary;
  Eigen::MatrixXd gamma;
  o.alpha = lasso.alpha_max * 0.9;
  ASSERT_TRUE(PenalizedRegressionReduced(o, R, 4, m, &gamma, &summary));
  EXPECT_NE(gamma(2, 0), 0);

  // Adaptive lasso: exactly the true terms of both targets, with the coefficients close to the truth.
  o.method = PenalizedMethod::kAdaptiveLasso;
  o.alpha = 0.01;
  ASSERT_TRUE(PenalizedRegressionReduced(o, R, 4, m, &gamma, &summary)) << summary.message;
  EXPECT_EQ(summary.status, PenalizedSummary::Status::kConverged) << summary.message;
  EXPECT_LT(summary.kkt_violation, 1e-10);
  for (int k = 0; k < 2; ++k) EXPECT_EQ(summary.active_terms[static_cast<size_t>(k)], (std::vector<int>{0, 1}));
  Eigen::MatrixXd truth(4, 2);
  truth << 1, 1, 1, -1, 0, 0, 0, 0;
  EXPECT_LT((gamma - truth).cwiseAbs().maxCoeff(), 0.05);
  // Coordinate descent on the same weights agrees.
  Eigen::MatrixXd gamma_cd;
  PenalizedSummary summary_cd;
  o.solver = PenalizedSolver::kCoordinateDescent;
  o.tolerance = 1e-11;
  ASSERT_TRUE(PenalizedRegressionReduced(o, R, 4, m, &gamma_cd, &summary_cd));
  EXPECT_NEAR(summary_cd.total_objective, summary.total_objective, 1e-8 * summary.total_objective);
  EXPECT_LT((gamma_cd - gamma).cwiseAbs().maxCoeff(), 1e-6);

  // Group lasso: some alpha on its path selects exactly rows x1, x2.
  o = PenalizedOptions{};
  o.method = PenalizedMethod::kGroupLasso;
  PenalizedPathSummary group;
  ASSERT_TRUE(PenalizedPath(o, R, 4, m, 30, &group)) << group.message;
  int exact = 0;
  for (const auto& point : group.points) {
    EXPECT_LT(point.kkt_violation, 1e-9) << point.alpha;
    const bool rows_true = point.gamma.row(0).norm() > 0 && point.gamma.row(1).norm() > 0;
    const bool rows_false = point.gamma.row(2).norm() > 0 || point.gamma.row(3).norm() > 0;
    if (rows_true && !rows_false) ++exact;
  }
  EXPECT_GT(exact, 3);
  // ... and the lasso never does for y1.
  for (const auto& point : lasso.points) {
    EXPECT_FALSE(point.gamma(0, 0) != 0 && point.gamma(1, 0) != 0 && point.gamma(2, 0) == 0 && point.gamma(3, 0) == 0);
  }
  // A group lasso fit in the exact-support range: Ceres and block coordinate descent agree.
  o.alpha = 0.05;
  ASSERT_TRUE(PenalizedRegressionReduced(o, R, 4, m, &gamma, &summary)) << summary.message;
  EXPECT_EQ(summary.status, PenalizedSummary::Status::kConverged) << summary.message;
  EXPECT_LT(summary.kkt_violation, 1e-10);
  EXPECT_EQ(summary.active_terms[0], (std::vector<int>{0, 1}));
  o.solver = PenalizedSolver::kCoordinateDescent;
  o.tolerance = 1e-11;
  ASSERT_TRUE(PenalizedRegressionReduced(o, R, 4, m, &gamma_cd, &summary_cd));
  EXPECT_NEAR(summary_cd.total_objective, summary.total_objective, 1e-8 * summary.total_objective);
  EXPECT_LT((gamma_cd - gamma).cwiseAbs().maxCoeff(), 1e-6);
  // The group objective from the data: (1/2m) sum_k ||y_k - Theta g_k||^2 + alpha sqrt(2) sum_j ||Gamma_j||.
  double direct = (s.Y - s.theta * gamma).squaredNorm() / (2.0 * static_cast<double>(m));
  for (int j = 0; j < 4; ++j) direct += o.alpha * std::sqrt(2.0) * gamma.row(j).norm();
  EXPECT_NEAR(summary.total_objective, direct, 1e-12 * direct);
}

TEST(PenalizedPath, AlphaMaxZeroesEverythingAndOneTermEntersBelowIt) {
  const Case& c = LoadCase("oscillator1");
  const Eigen::MatrixXd R = Reduce(c.X.values, c.y);
  const int p = static_cast<int>(c.X.values.cols());
  const Eigen::Index m = c.X.values.rows();
  for (auto method : {PenalizedMethod::kLasso, PenalizedMethod::kElasticNet, PenalizedMethod::kAdaptiveLasso}) {
    PenalizedOptions o;
    o.method = method;
    PenalizedPathSummary path;
    ASSERT_TRUE(PenalizedPath(o, R, p, m, 12, &path)) << path.message;
    ASSERT_EQ(path.points.size(), 12u);
    EXPECT_DOUBLE_EQ(path.points.front().alpha, path.alpha_max);
    EXPECT_NEAR(path.points.back().alpha, 1e-4 * path.alpha_max, 1e-12 * path.alpha_max);
    EXPECT_EQ(path.points.front().gamma.cwiseAbs().maxCoeff(), 0.0) << NameOf(method);
    EXPECT_EQ(path.points.front().total_active, 0);
    ASSERT_GE(path.best, 0);
    EXPECT_EQ(path.best_gamma, path.points[static_cast<size_t>(path.best)].gamma);
    for (const auto& point : path.points) {
      EXPECT_LE(path.points[static_cast<size_t>(path.best)].total_bic, point.total_bic);
      EXPECT_LT(point.kkt_violation, 1e-9) << NameOf(method) << " alpha " << point.alpha;
    }
    // The BIC pick holds the true model x1, x2, u of dx1/dt = -0.1 x1 + 2 x2 + u (the lasso and
    // adaptive lasso exactly; the elastic net's ridge part also keeps the correlated x2^3).
    const Eigen::MatrixXd& best = path.points[static_cast<size_t>(path.best)].gamma;
    for (int j : {1, 2, 3}) EXPECT_NE(best(j, 0), 0) << NameOf(method);
    if (method != PenalizedMethod::kElasticNet) {
      EXPECT_EQ((best.array() != 0).count(), 3) << NameOf(method);
    }
    // Just below alpha_max exactly one term is in.
    o.alpha = path.alpha_max * (1 - 1e-3);
    Eigen::MatrixXd gamma;
    PenalizedSummary summary;
    ASSERT_TRUE(PenalizedRegressionReduced(o, R, p, m, &gamma, &summary));
    EXPECT_EQ(summary.active_terms[0].size(), 1u) << NameOf(method);
    EXPECT_LT(summary.kkt_violation, 1e-10);
    o.alpha = path.alpha_max;
    ASSERT_TRUE(PenalizedRegressionReduced(o, R, p, m, &gamma, &summary));
    EXPECT_TRUE(summary.active_terms[0].empty());
    EXPECT_EQ(summary.kkt_violation, 0.0);
  }
}

TEST(PenalizedPath, GroupLassoAlphaMaxIsExact) {
  const Confounded s = MakeConfounded();
  const Eigen::MatrixXd R = Reduce(s.theta, s.Y);
  PenalizedOptions o;
  o.method = PenalizedMethod::kGroupLasso;
  const double alpha_max = PenalizedAlphaMax(o, R, 4, s.theta.rows());
  // max_j ||Theta_j^T Y|| / (m sqrt(n)) from the data.
  const Eigen::MatrixXd c = s.theta.transpose() * s.Y / static_cast<double>(s.theta.rows());
  EXPECT_NEAR(alpha_max, c.rowwise().norm().maxCoeff() / std::sqrt(2.0), 1e-12 * alpha_max);
  Eigen::MatrixXd gamma;
  PenalizedSummary summary;
  o.alpha = alpha_max * (1 - 1e-3);
  ASSERT_TRUE(PenalizedRegressionReduced(o, R, 4, s.theta.rows(), &gamma, &summary));
  int rows = 0;
  for (int j = 0; j < 4; ++j) rows += gamma.row(j).norm() > 0;
  EXPECT_EQ(rows, 1);
  EXPECT_LT(summary.kkt_violation, 1e-10);
}

TEST(PenalizedRegression, NormalizedColumnsEqualAFitOnScaledColumns) {
  const Case& c = LoadCase("oscillator1");
  const Eigen::MatrixXd& X = c.X.values;
  const Eigen::VectorXd rms = (X.colwise().squaredNorm() / static_cast<double>(X.rows())).cwiseSqrt().transpose();
  const Eigen::MatrixXd scaled = X * rms.cwiseInverse().asDiagonal();
  PenalizedOptions o;
  o.method = PenalizedMethod::kElasticNet;
  o.alpha = 1e-3;
  Eigen::MatrixXd g_scaled, g_normalized;
  PenalizedSummary s1, s2;
  ASSERT_TRUE(PenalizedRegression(o, scaled, c.y, &g_scaled, &s1));
  o.normalize_columns = true;
  ASSERT_TRUE(PenalizedRegression(o, X, c.y, &g_normalized, &s2));
  EXPECT_LT((rms.asDiagonal() * g_normalized - g_scaled).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_NEAR(s1.objective[0], s2.objective[0], 1e-12 * s1.objective[0]);
}

TEST(PenalizedRegression, RankDeficientLibraryRefusedUnlessStrictlyConvex) {
  const Confounded s = MakeConfounded();
  Eigen::MatrixXd theta(s.theta.rows(), 5);
  theta << s.theta, s.theta.col(0) * 2;  // a duplicate term
  PenalizedOptions o;
  Eigen::MatrixXd gamma;
  PenalizedSummary summary;
  EXPECT_FALSE(PenalizedRegression(o, theta, s.Y, &gamma, &summary, {"x1", "x2", "x3", "x4", "2x1"}));
  EXPECT_EQ(summary.status, PenalizedSummary::Status::kRankDeficient);
  EXPECT_NE(summary.message.find("x1"), std::string::npos) << summary.message;
  o.method = PenalizedMethod::kElasticNet;
  o.l1_ratio = 0.5;
  o.alpha = 0.01;
  ASSERT_TRUE(PenalizedRegression(o, theta, s.Y, &gamma, &summary));
  EXPECT_EQ(summary.status, PenalizedSummary::Status::kConverged) << summary.message;
  EXPECT_LT(summary.kkt_violation, 1e-10);
  // The objective is strictly convex, so the minimizer is unique: coordinate descent finds it too.
  Eigen::MatrixXd gamma_cd;
  PenalizedSummary summary_cd;
  o.solver = PenalizedSolver::kCoordinateDescent;
  o.tolerance = 1e-11;
  ASSERT_TRUE(PenalizedRegression(o, theta, s.Y, &gamma_cd, &summary_cd));
  EXPECT_LT((gamma_cd - gamma).cwiseAbs().maxCoeff(), 1e-6);
  // Of the two copies of x1 (scales 1 and 2) the l1 part prefers the larger column, which takes
  // x1's whole share: 2 g_4 + g_0 is the fitted x1 coefficient, close to the truth 1.
  EXPECT_NEAR(gamma(0, 0) + 2 * gamma(4, 0), 1.0, 0.05);
}

TEST(PenalizedOptions, BadOptionsAreRefusedNamingTheOption) {
  std::string error;
  PenalizedOptions o;
  EXPECT_TRUE(o.IsValid(&error));
  o.alpha = -1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_EQ(error, "PenalizedOptions::alpha = -1: expected >= 0");
  const Confounded s = MakeConfounded();
  Eigen::MatrixXd gamma;
  PenalizedSummary summary;
  EXPECT_THROW(PenalizedRegression(o, s.theta, s.Y, &gamma, &summary), InputError);
  o = PenalizedOptions{};
  o.l1_ratio = 1.5;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_EQ(error, "PenalizedOptions::l1_ratio = 1.5: expected a number in [0, 1]");
  o.l1_ratio = -0.1;
  EXPECT_FALSE(o.IsValid(&error));
  o = PenalizedOptions{};
  o.adaptive_gamma = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("PenalizedOptions::adaptive_gamma"), std::string::npos);
  try {
    ParseEnum<PenalizedMethod>("ridge", "--optimizer");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("--optimizer"), std::string::npos) << what;
    EXPECT_NE(what.find("ridge"), std::string::npos) << what;
    for (const char* name : {"lasso", "adaptive-lasso", "elastic-net", "group-lasso"}) {
      EXPECT_NE(what.find(name), std::string::npos) << what;
    }
  }
  for (auto m : {PenalizedMethod::kLasso, PenalizedMethod::kAdaptiveLasso, PenalizedMethod::kElasticNet,
                 PenalizedMethod::kGroupLasso}) {
    EXPECT_EQ(FindEnum<PenalizedMethod>(NameOf(m)), m);
  }
  o = PenalizedOptions{};
  o.method = PenalizedMethod::kElasticNet;
  o.l1_ratio = 0;
  const Eigen::MatrixXd R = Reduce(s.theta, s.Y);
  PenalizedPathSummary path;
  EXPECT_THROW(PenalizedPath(o, R, 4, s.theta.rows(), 10, &path), InputError);
  o.l1_ratio = 1;
  EXPECT_THROW(PenalizedPath(o, R, 4, s.theta.rows(), 1, &path), InputError);
}

}  // namespace
}  // namespace mfdc
