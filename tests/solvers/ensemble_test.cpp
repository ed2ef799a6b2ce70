#include "solvers/ensemble.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "core/error.h"
#include "core/parallel_for.h"
#include "solvers/least_squares.h"
#include "solvers/stlsq.h"

namespace mfdc {
namespace {

constexpr int kTerms = 12;

// Theta (m x 12): independent standard normal columns, except column 5 = 0.9 column 0 + noise
// (a null term correlated with a true one).
Eigen::MatrixXd MakeTheta(int m, std::mt19937_64& rng) {
  std::normal_distribution<double> g(0, 1);
  Eigen::MatrixXd theta(m, kTerms);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < kTerms; ++j) theta(i, j) = g(rng);
  theta.col(5) = 0.9 * theta.col(0) + std::sqrt(1 - 0.81) * theta.col(5);
  return theta;
}

Eigen::MatrixXd TrueGamma() {
  Eigen::MatrixXd gamma = Eigen::MatrixXd::Zero(kTerms, 2);
  gamma(0, 0) = 1.0;
  gamma(2, 0) = -0.8;
  gamma(7, 0) = 0.5;
  gamma(1, 1) = 0.7;
  gamma(4, 1) = -1.2;
  return gamma;
}

// [Theta | Y] with Y = Theta Gamma + E. E is sigma times a standard normal draw projected off
// Theta's columns, plus `spurious` times the part of column spurious_term[k] orthogonal to the
// other columns: the full-data least-squares estimate is then exactly Gamma except for
// gamma(spurious_term[k], k) = spurious, a noise realization that happens to lean on that term.
Eigen::MatrixXd MakeData(int m, double sigma, double spurious, const int spurious_term[2], unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  const Eigen::MatrixXd theta = MakeTheta(m, rng);
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(theta);
  const Eigen::MatrixXd gamma = TrueGamma();
  Eigen::MatrixXd data(m, kTerms + 2);
  data.leftCols(kTerms) = theta;
  for (int k = 0; k < 2; ++k) {
    Eigen::VectorXd z(m);
    for (int i = 0; i < m; ++i) z[i] = g(rng);
    Eigen::VectorXd e = sigma * (z - theta * qr.solve(z));
    const int j = spurious_term[k];
    Eigen::MatrixXd others(m, kTerms - 1);
    for (int c = 0, o = 0; c < kTerms; ++c)
      if (c != j) others.col(o++) = theta.col(c);
    const Eigen::VectorXd w = theta.col(j) - others * others.householderQr().solve(theta.col(j));
    e += spurious * w;
    data.col(kTerms + k) = theta * gamma.col(k) + e;
  }
  return data;
}

// Theta and Y = Theta Gamma + sigma * iid normal noise.
Eigen::MatrixXd MakePlainData(int m, double sigma, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  Eigen::MatrixXd data(m, kTerms + 2);
  data.leftCols(kTerms) = MakeTheta(m, rng);
  data.rightCols(2) = data.leftCols(kTerms) * TrueGamma();
  for (int i = 0; i < m; ++i)
    for (int k = 0; k < 2; ++k) data(i, kTerms + k) += sigma * g(rng);
  return data;
}

double RelativeGramError(const Eigen::MatrixXd& R, const Eigen::MatrixXd& A) {
  const Eigen::MatrixXd gram = A.transpose() * A;
  return (R.transpose() * R - gram).norm() / gram.norm();
}

TEST(RowBlockFactors, BlocksAndTheirMergeAreTheFactorsOfTheRows) {
  const int m = 20000;
  const Eigen::MatrixXd data = MakePlainData(m, 0.1, 1);
  RowBlockFactors blocks(kTerms + 2, 20, m);
  for (int r = 0; r < m; r += 777) blocks.AddRows(data.middleRows(r, std::min(777, m - r)));
  ASSERT_EQ(blocks.blocks(), 20);
  EXPECT_EQ(blocks.rows(), m);
  for (int b = 0; b < 20; ++b) {  // block b holds rows [b m / 20, (b + 1) m / 20)
    EXPECT_EQ(blocks.block(b).rows(), 1000);
    EXPECT_LT(RelativeGramError(blocks.block(b).R(), data.middleRows(b * 1000, 1000)), 1e-12) << b;
  }
  const StreamingQr full = blocks.Full();
  EXPECT_EQ(full.rows(), m);
  EXPECT_LT(RelativeGramError(full.R(), data), 1e-10);
  EXPECT_EQ(full.R().triangularView<Eigen::StrictlyLower>().toDenseMatrix().norm(), 0.0);
  EXPECT_THROW(blocks.AddRows(data.topRows(1)), InputError);  // more rows than announced

  // The parallel constructor cuts at the same rows (R is unique up to the signs of its rows).
  const RowBlockFactors parallel = MakeRowBlockFactors(data, 20);
  ASSERT_EQ(parallel.blocks(), 20);
  for (int b = 0; b < 20; ++b) {
    EXPECT_EQ(parallel.block(b).rows(), 1000);
    EXPECT_LT(RelativeGramError(parallel.block(b).R(), data.middleRows(b * 1000, 1000)), 1e-12) << b;
  }
  // Unequal m / B: sizes differ by at most one and add up.
  const RowBlockFactors uneven = MakeRowBlockFactors(data.topRows(1003), 10);
  std::int64_t total = 0;
  for (int b = 0; b < uneven.blocks(); ++b) {
    EXPECT_GE(uneven.block(b).rows(), 100);
    EXPECT_LE(uneven.block(b).rows(), 101);
    total += uneven.block(b).rows();
  }
  EXPECT_EQ(total, 1003);
  // Fixed block size: the last block holds the remainder.
  RowBlockFactors fixed = RowBlockFactors::WithBlockRows(kTerms + 2, 3000);
  fixed.AddRows(data.topRows(5000));
  fixed.AddRows(data.bottomRows(m - 5000));
  ASSERT_EQ(fixed.blocks(), 7);
  EXPECT_EQ(fixed.block(6).rows(), 2000);
  EXPECT_LT(RelativeGramError(fixed.block(1).R(), data.middleRows(3000, 3000)), 1e-12);
  EXPECT_LT(RelativeGramError(fixed.Full().R(), data), 1e-10);
}

TEST(Ensemble, BaggingDropsTheSpuriousTermThatSingleStlsqKeeps) {
  const int m = 20000;
  const double sigma = 4.2;  // standard error of an independent column's coefficient ~ 0.03
  const int spurious[2] = {9, 11};
  const Eigen::MatrixXd data = MakeData(m, sigma, 0.065, spurious, 2);
  const RowBlockFactors blocks = MakeRowBlockFactors(data, 20);
  StlsqOptions stlsq;
  stlsq.threshold = 0.05;

  // One STLSQ on all the data keeps the spurious terms (their estimate 0.065 > 0.05).
  Eigen::MatrixXd single;
  StlsqSummary single_summary;
  ASSERT_TRUE(StlsqReduced(stlsq, blocks.Full().R(), kTerms, m, &single, &single_summary));
  EXPECT_NE(single(9, 0), 0.0);
  EXPECT_NE(single(11, 1), 0.0);

  EnsembleOptions options;  // 100 replicates over 20 blocks, inclusion >= 0.9, refit
  options.seed = 7;
  Eigen::MatrixXd gamma;
  EnsembleSummary summary;
  ASSERT_TRUE(FitEnsemble(options, blocks, kTerms, MakeStlsqOptimizer(stlsq), &gamma, &summary)) << summary.message;
  EXPECT_EQ(summary.replicates_ok, 100);
  EXPECT_EQ(summary.replicates_failed, 0);
  const Eigen::MatrixXd truth = TrueGamma();
  for (int k = 0; k < 2; ++k) {
    double weakest_true = 1;
    for (int j = 0; j < kTerms; ++j) {
      const double pi = summary.inclusion_probability(j, k);
      if (truth(j, k) != 0) {
        EXPECT_GE(pi, 0.99) << "term " << j << " target " << k;
        weakest_true = std::min(weakest_true, pi);
      } else {
        EXPECT_LT(pi, 0.9) << "term " << j << " target " << k;
      }
    }
    const double pi_spurious = summary.inclusion_probability(spurious[k], k);
    EXPECT_GT(pi_spurious, 0.3) << "the planted term should be spurious-prone";
    EXPECT_LT(pi_spurious, 0.85);
    EXPECT_LT(pi_spurious, weakest_true);
  }
  // The final model has exactly the true support, and its refit is the full-data least squares on
  // it: within 4 standard errors (~0.03, ~0.07 for the correlated column 0) of the truth.
  EXPECT_TRUE(((gamma.array() != 0) == (truth.array() != 0)).all()) << gamma;
  EXPECT_LT((gamma - truth).cwiseAbs().maxCoeff(), 0.28);
  EXPECT_EQ(summary.gamma, gamma);
  // The median variant keeps the same support, with the bagged medians as coefficients.
  options.coefficients = EnsembleCoefficients::kMedian;
  Eigen::MatrixXd median;
  ASSERT_TRUE(FitEnsemble(options, blocks, kTerms, MakeStlsqOptimizer(stlsq), &median, &summary));
  EXPECT_TRUE(((median.array() != 0) == (truth.array() != 0)).all());
  for (int k = 0; k < 2; ++k) {
    for (int j = 0; j < kTerms; ++j) {
      if (truth(j, k) != 0) {
        EXPECT_EQ(median(j, k), summary.coefficient_median(j, k));
      }
    }
  }
}

TEST(Ensemble, BootstrapSpreadMatchesTheLeastSquaresStandardError) {
  const int m = 20000;
  const double sigma = 0.5;
  const Eigen::MatrixXd data = MakePlainData(m, sigma, 3);
  StlsqOptions ls;
  ls.threshold = 0;  // plain least squares: every term selected in every replicate
  EnsembleOptions options;
  options.replicates = 300;
  options.blocks = 150;
  options.seed = 11;
  Eigen::MatrixXd gamma;
  EnsembleSummary summary;
  ASSERT_TRUE(FitEnsemble(options, MakeRowBlockFactors(data, options.blocks), kTerms, MakeStlsqOptimizer(ls), &gamma,
                          &summary))
      << summary.message;
  const Eigen::MatrixXd theta = data.leftCols(kTerms);
  const Eigen::VectorXd var = (theta.transpose() * theta).inverse().diagonal();
  double mean_ratio = 0;
  for (int k = 0; k < 2; ++k) {
    for (int j = 0; j < kTerms; ++j) {
      EXPECT_EQ(summary.inclusion_probability(j, k), 1.0);
      const double se = sigma * std::sqrt(var[j]);
      const double ratio = summary.coefficient_std(j, k) / se;
      EXPECT_GT(ratio, 0.7) << "term " << j << " target " << k;
      EXPECT_LT(ratio, 1.3) << "term " << j << " target " << k;
      mean_ratio += ratio / (2 * kTerms);
    }
  }
  EXPECT_NEAR(mean_ratio, 1.0, 0.1);
  // The correlated pair (0, 5) has a standard error ~2.3 times an independent column's; the
  // bootstrap sees it too.
  EXPECT_GT(summary.coefficient_std(0, 0), 1.8 * summary.coefficient_std(3, 0));
  // Threshold 0 with everything kept: the refit is the full least squares.
  const Eigen::MatrixXd full_ls = theta.colPivHouseholderQr().solve(data.rightCols(2));
  EXPECT_LT((gamma - full_ls).cwiseAbs().maxCoeff(), 1e-10);
  // Its residual is the noise level, and equals the residual computed on the rows.
  for (int k = 0; k < 2; ++k) {
    const double rms = (theta * gamma.col(k) - data.col(kTerms + k)).norm() / std::sqrt(double(m));
    EXPECT_NEAR(summary.residual_rms[k], rms, 1e-9 * rms);
    EXPECT_NEAR(summary.residual_rms[k], sigma, 0.02 * sigma);
  }
}

TEST(Ensemble, DropoutFitsAreExactOnTheColumnSubset) {
  const int m = 3000;
  const Eigen::MatrixXd data = MakePlainData(m, 0.3, 4);
  const Eigen::MatrixXd theta = data.leftCols(kTerms);
  StlsqOptions ls;
  ls.threshold = 0;
  EnsembleOptions options;
  options.replicates = 200;
  options.blocks = 0;  // no bagging: only the library varies
  options.dropout = 0.3;
  options.inclusion_threshold = 0.5;
  Eigen::MatrixXd gamma;
  EnsembleSummary summary;
  const RowBlockFactors one = MakeRowBlockFactors(data, 1);
  ASSERT_TRUE(FitEnsemble(options, one, kTerms, MakeStlsqOptimizer(ls), &gamma, &summary)) << summary.message;
  for (int j = 0; j < kTerms; ++j) {  // Binomial(200, 0.7): 140 +- 6.5
    EXPECT_GT(summary.offered[j], 140 - 33) << j;
    EXPECT_LT(summary.offered[j], 140 + 33) << j;
  }
  int checked = 0;
  for (const auto& rep : summary.replicates) {
    ASSERT_TRUE(rep.fitted);
    EXPECT_EQ(rep.rows, m);
    std::vector<int> S;
    for (int j = 0; j < kTerms; ++j) {
      if (rep.offered[static_cast<size_t>(j)]) {
        S.push_back(j);
      } else {
        EXPECT_EQ(rep.gamma.row(j).cwiseAbs().maxCoeff(), 0.0);
      }
    }
    if (S.empty() || checked >= 20) continue;
    Eigen::MatrixXd A(m, static_cast<Eigen::Index>(S.size()));
    for (size_t i = 0; i < S.size(); ++i) A.col(static_cast<Eigen::Index>(i)) = theta.col(S[i]);
    const Eigen::MatrixXd direct = A.colPivHouseholderQr().solve(data.rightCols(2));
    for (size_t i = 0; i < S.size(); ++i)
      EXPECT_LT((rep.gamma.row(S[i]) - direct.row(static_cast<Eigen::Index>(i))).cwiseAbs().maxCoeff(), 1e-10);
    ++checked;
  }
  EXPECT_EQ(checked, 20);

  // A fixed number of dropped terms.
  options.dropout = 0;
  options.dropout_terms = 3;
  ASSERT_TRUE(FitEnsemble(options, one, kTerms, MakeStlsqOptimizer(ls), &gamma, &summary));
  for (const auto& rep : summary.replicates) EXPECT_EQ(std::count(rep.offered.begin(), rep.offered.end(), false), 3);
  EXPECT_EQ(summary.offered.sum(), 200 * (kTerms - 3));
}

TEST(Ensemble, ReplicatesAreTheSameForOneAndTwoThreads) {
  const Eigen::MatrixXd data = MakePlainData(4000, 2.0, 5);
  const RowBlockFactors blocks = MakeRowBlockFactors(data, 16);
  StlsqOptions stlsq;
  stlsq.threshold = 0.05;
  EnsembleOptions options;
  options.replicates = 40;
  options.blocks = 16;
  options.dropout = 0.2;
  options.seed = 123;
  auto run = [&](int threads) {
    SetThreadCount(threads);
    Eigen::MatrixXd gamma;
    EnsembleSummary summary;
    EXPECT_TRUE(FitEnsemble(options, blocks, kTerms, MakeStlsqOptimizer(stlsq), &gamma, &summary)) << summary.message;
    SetThreadCount(0);
    return summary;
  };
  const EnsembleSummary one = run(1), two = run(2);
  ASSERT_EQ(one.replicates.size(), two.replicates.size());
  for (size_t r = 0; r < one.replicates.size(); ++r) {
    EXPECT_EQ(one.replicates[r].block_counts, two.replicates[r].block_counts) << r;
    EXPECT_EQ(one.replicates[r].offered, two.replicates[r].offered) << r;
    EXPECT_EQ(one.replicates[r].gamma, two.replicates[r].gamma) << r;
  }
  EXPECT_EQ(one.inclusion_probability, two.inclusion_probability);
  EXPECT_EQ(one.coefficient_std, two.coefficient_std);
  EXPECT_EQ(one.gamma, two.gamma);
  // A block drawn twice counts twice in the replicate's rows.
  for (const auto& rep : one.replicates) {
    std::int64_t rows = 0, draws = 0;
    for (int b = 0; b < 16; ++b) {
      rows += rep.block_counts[static_cast<size_t>(b)] * blocks.block(b).rows();
      draws += rep.block_counts[static_cast<size_t>(b)];
    }
    EXPECT_EQ(draws, 16);
    EXPECT_EQ(rep.rows, rows);
  }
  // Another seed draws other replicates.
  options.seed = 124;
  const EnsembleSummary other = run(2);
  EXPECT_NE(other.replicates[0].block_counts, one.replicates[0].block_counts);
}

TEST(Ensemble, FailedReplicatesAreCountedAndThrownErrorsPropagate) {
  // 2005 rows in 10 blocks of 200 or 201: a replicate's row count depends on its draws.
  const Eigen::MatrixXd data = MakePlainData(2005, 0.1, 6);
  const RowBlockFactors blocks = MakeRowBlockFactors(data, 10);
  const ReducedOptimizer base = MakeStlsqOptimizer({});
  const ReducedOptimizer picky = [&](const Eigen::Ref<const Eigen::MatrixXd>& R, int p, Eigen::Index rows,
                                     Eigen::MatrixXd* gamma, std::string* message) {
    if (rows % 2 == 1) {
      *message = fmt::format("odd rows ({})", rows);
      return false;
    }
    return base(R, p, rows, gamma, message);
  };
  EnsembleOptions options;
  options.replicates = 50;
  options.blocks = 10;
  options.min_success_fraction = 0.01;
  Eigen::MatrixXd gamma;
  EnsembleSummary summary;
  EXPECT_TRUE(FitEnsemble(options, blocks, kTerms, picky, &gamma, &summary)) << summary.message;
  int odd = 0;
  std::string first;
  for (const auto& rep : summary.replicates) {
    EXPECT_EQ(rep.fitted, rep.rows % 2 == 0);
    if (rep.rows % 2 == 1) {
      if (odd++ == 0) first = fmt::format("odd rows ({})", rep.rows);
    }
  }
  EXPECT_GT(odd, 0);
  EXPECT_LT(odd, 50);
  EXPECT_EQ(summary.replicates_failed, odd);
  EXPECT_EQ(summary.replicates_ok, 50 - odd);
  EXPECT_EQ(summary.first_failure, first);
  EXPECT_EQ(summary.offered.maxCoeff(), 50 - odd);

  const ReducedOptimizer never = [](const Eigen::Ref<const Eigen::MatrixXd>&, int, Eigen::Index, Eigen::MatrixXd*,
                                    std::string* message) {
    *message = "rank deficient";
    return false;
  };
  options.min_success_fraction = 0.5;
  gamma.resize(0, 0);
  EXPECT_FALSE(FitEnsemble(options, blocks, kTerms, never, &gamma, &summary));
  EXPECT_EQ(summary.status, EnsembleSummary::Status::kTooFewReplicates);
  EXPECT_EQ(summary.replicates_failed, 50);
  EXPECT_NE(summary.message.find("rank deficient"), std::string::npos) << summary.message;
  EXPECT_EQ(gamma.size(), 0);

  const ReducedOptimizer throws = [](const Eigen::Ref<const Eigen::MatrixXd>&, int, Eigen::Index, Eigen::MatrixXd*,
                                     std::string*) -> bool { throw InputError("bad optimizer option"); };
  EXPECT_THROW(FitEnsemble(options, blocks, kTerms, throws, &gamma, &summary), InputError);
  const ReducedOptimizer wrong_shape = [](const Eigen::Ref<const Eigen::MatrixXd>&, int p, Eigen::Index,
                                          Eigen::MatrixXd* gamma, std::string*) {
    *gamma = Eigen::MatrixXd::Zero(p + 1, 2);
    return true;
  };
  EXPECT_FALSE(FitEnsemble(options, blocks, kTerms, wrong_shape, &gamma, &summary));
  EXPECT_NE(summary.first_failure.find("13 x 2"), std::string::npos) << summary.first_failure;
}

TEST(Ensemble, BadOptionsAreRefusedByName) {
  auto refused = [](EnsembleOptions o, const std::string& name) {
    std::string error;
    EXPECT_FALSE(o.IsValid(&error)) << name;
    EXPECT_NE(error.find(name), std::string::npos) << error;
  };
  EnsembleOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.replicates = 0;
  refused(o, "EnsembleOptions::replicates = 0");
  o = {};
  o.blocks = -1;
  refused(o, "EnsembleOptions::blocks = -1");
  o = {};
  o.dropout = 1;
  refused(o, "EnsembleOptions::dropout = 1");
  o = {};
  o.dropout_terms = -2;
  refused(o, "EnsembleOptions::dropout_terms = -2");
  o = {};
  o.dropout_terms = 2;
  o.dropout = 0.1;
  refused(o, "EnsembleOptions::dropout_terms = 2 and EnsembleOptions::dropout = 0.1");
  o = {};
  o.inclusion_threshold = 0;
  refused(o, "EnsembleOptions::inclusion_threshold = 0");
  o = {};
  o.inclusion_threshold = 1.5;
  refused(o, "EnsembleOptions::inclusion_threshold = 1.5");
  o = {};
  o.min_success_fraction = 0;
  refused(o, "EnsembleOptions::min_success_fraction = 0");
  EXPECT_THROW(ParseEnum<EnsembleCoefficients>("mean", "--ensemble-coefficients"), InputError);
  EXPECT_EQ(ParseEnum<EnsembleCoefficients>("median", "--ensemble-coefficients"), EnsembleCoefficients::kMedian);

  // Options that depend on the data are refused by FitEnsemble, naming the option.
  const Eigen::MatrixXd data = MakePlainData(500, 0.1, 7);
  const ReducedOptimizer stlsq = MakeStlsqOptimizer({});
  Eigen::MatrixXd gamma;
  EnsembleSummary summary;
  auto throws_naming = [&](const EnsembleOptions& options, const RowBlockFactors& blocks, const std::string& name) {
    try {
      FitEnsemble(options, blocks, kTerms, stlsq, &gamma, &summary);
      ADD_FAILURE() << "expected InputError naming " << name;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  };
  o = {};
  throws_naming(o, MakeRowBlockFactors(data, 1), "EnsembleOptions::blocks = 20");
  o.dropout_terms = kTerms;
  throws_naming(o, MakeRowBlockFactors(data, 5), "EnsembleOptions::dropout_terms = 12");
  o = {};
  o.replicates = -3;
  throws_naming(o, MakeRowBlockFactors(data, 5), "EnsembleOptions::replicates = -3");
  StlsqOptions bad;
  bad.threshold = -1;
  EXPECT_THROW(MakeStlsqOptimizer(bad), InputError);
}

}  // namespace
}  // namespace mfdc
