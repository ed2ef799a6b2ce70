#include "solvers/joint_regression.h"

#include <gtest/gtest.h>

#include <Eigen/QR>
#include <random>

#include "core/error.h"
#include "solvers/least_squares.h"

namespace mfdc {
namespace {

// Blocks over random subsets of q unknowns (each unknown in at least one block), with their full
// rows kept for an independent dense solve of the stacked problem.
struct RandomProblem {
  Eigen::Index q = 0;
  std::vector<JointBlock> blocks;
  Eigen::MatrixXd full;  // stacked uncompressed system, dense
  Eigen::VectorXd y;
};

RandomProblem MakeProblem(const Eigen::VectorXd& truth, int num_blocks, int per_block, int rows, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  RandomProblem p;
  p.q = truth.size();
  std::vector<Eigen::MatrixXd> Ls;
  std::vector<Eigen::VectorXd> ys;
  std::vector<std::vector<Eigen::Index>> cols;
  for (int b = 0; b < num_blocks; ++b) {
    std::vector<Eigen::Index> c;
    // Unknowns b, b+1, ... cyclically (neighbouring blocks share), so every unknown is covered.
    for (int k = 0; k < per_block; ++k) c.push_back((b * (per_block / 2) + k) % p.q);
    Eigen::MatrixXd L(rows, per_block);
    for (Eigen::Index i = 0; i < L.size(); ++i) L.data()[i] = normal(rng);
    Eigen::VectorXd xb(per_block);
    for (int k = 0; k < per_block; ++k) xb[k] = truth[c[static_cast<size_t>(k)]];
    Eigen::VectorXd y = L * xb;
    for (Eigen::Index i = 0; i < y.size(); ++i) y[i] += noise * normal(rng);
    Eigen::MatrixXd Ly(rows, per_block + 1);
    Ly << L, y;
    StreamingQr qr(per_block + 1);
    qr.AddRows(Ly);
    p.blocks.push_back({c, qr.R(), rows});
    Ls.push_back(L);
    ys.push_back(y);
    cols.push_back(c);
  }
  p.full = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(num_blocks) * rows, p.q);
  p.y.resize(static_cast<Eigen::Index>(num_blocks) * rows);
  for (int b = 0; b < num_blocks; ++b) {
    for (int k = 0; k < per_block; ++k) p.full.block(b * rows, cols[static_cast<size_t>(b)][static_cast<size_t>(k)], rows, 1) += Ls[static_cast<size_t>(b)].col(k);
    p.y.segment(b * rows, rows) = ys[static_cast<size_t>(b)];
  }
  return p;
}

TEST(JointRegression, CompressedSolveEqualsDenseLeastSquaresOfTheFullSystem) {
  Eigen::VectorXd truth = Eigen::VectorXd::LinSpaced(24, -1.5, 2.0);
  const RandomProblem p = MakeProblem(truth, 8, 6, 40, 0.1, 7);
  const Eigen::VectorXd reference = p.full.colPivHouseholderQr().solve(p.y);
  for (JointSolver solver : {JointSolver::kSparseQr, JointSolver::kDenseQr}) {
    JointStlsqOptions o;
    o.threshold.assign(static_cast<size_t>(p.q), 0.0);
    o.solver = solver;
    Eigen::VectorXd x;
    JointStlsqSummary s;
    ASSERT_TRUE(JointStlsq(o, p.blocks, p.q, &x, &s)) << s.message;
    EXPECT_LT((x - reference).cwiseAbs().maxCoeff(), 1e-10 * reference.cwiseAbs().maxCoeff());
    EXPECT_EQ(s.rank, p.q);
    EXPECT_EQ(s.rows, 8 * 6);
    EXPECT_EQ(s.data_rows, 8 * 40);
    // The residual on the compressed system plus the blocks' constants is the full residual.
    EXPECT_NEAR(s.residual_sum_of_squares, (p.full * x - p.y).squaredNorm(), 1e-9 * (p.full * x - p.y).squaredNorm());
  }
}

TEST(JointRegression, ThresholdingRecoversASparseTruthExactly) {
  Eigen::VectorXd truth = Eigen::VectorXd::Zero(30);
  for (Eigen::Index j = 0; j < truth.size(); j += 3) truth[j] = 0.5 + 0.1 * static_cast<double>(j);
  const RandomProblem p = MakeProblem(truth, 10, 6, 30, 0.0, 11);
  JointStlsqOptions o;
  o.threshold.assign(static_cast<size_t>(p.q), 0.1);
  Eigen::VectorXd x;
  JointStlsqSummary s;
  ASSERT_TRUE(JointStlsq(o, p.blocks, p.q, &x, &s)) << s.message;
  EXPECT_EQ(s.status, JointStlsqSummary::Status::kConverged);
  EXPECT_EQ(s.active, 10);
  EXPECT_LT((x - truth).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(JointRegression, AssembledSystemHasTheBlocksFactorsInPlace) {
  const RandomProblem p = MakeProblem(Eigen::VectorXd::Ones(12), 4, 6, 20, 0.0, 3);
  Eigen::SparseMatrix<double> A;
  Eigen::VectorXd b;
  AssembleJointSystem(p.blocks, p.q, {}, &A, &b);
  ASSERT_EQ(A.rows(), 24);
  ASSERT_EQ(A.cols(), 12);
  const Eigen::MatrixXd dense = A;
  // Row block 2 holds block 2's factor in its unknowns' columns, zero elsewhere.
  const JointBlock& blk = p.blocks[2];
  for (int r = 0; r < 6; ++r) {
    for (Eigen::Index g = 0; g < 12; ++g) {
      const auto it = std::find(blk.columns.begin(), blk.columns.end(), g);
      const double expected = it == blk.columns.end() ? 0.0 : blk.R(r, it - blk.columns.begin());
      EXPECT_EQ(dense(12 + r, g), expected);
    }
    EXPECT_EQ(b[12 + r], blk.R(r, 6));
  }
}

TEST(JointRegression, RankDeficiencyNamesTheUndeterminedUnknown) {
  RandomProblem p = MakeProblem(Eigen::VectorXd::Ones(12), 4, 6, 20, 0.0, 5);
  // A 13th unknown that appears in one block with an all-zero column.
  JointBlock& blk = p.blocks[1];
  const auto c = static_cast<Eigen::Index>(blk.columns.size());
  Eigen::MatrixXd R = Eigen::MatrixXd::Zero(c + 2, c + 2);
  R.topLeftCorner(c, c) = blk.R.topLeftCorner(c, c);
  R.block(0, c + 1, c, 1) = blk.R.block(0, c, c, 1);
  R(c + 1, c + 1) = blk.R(c, c);
  blk.columns.push_back(12);
  blk.R = R;
  JointStlsqOptions o;
  o.threshold.assign(13, 0.05);
  Eigen::VectorXd x;
  JointStlsqSummary s;
  EXPECT_FALSE(JointStlsq(o, p.blocks, 13, &x, &s, [](Eigen::Index g) { return "unknown#" + std::to_string(g); }));
  EXPECT_EQ(s.status, JointStlsqSummary::Status::kRankDeficient);
  EXPECT_EQ(s.rank, 12);
  ASSERT_EQ(s.dependent.size(), 1u);
  EXPECT_EQ(s.dependent[0], 12);
  EXPECT_NE(s.message.find("unknown#12"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("rank 12 of 13"), std::string::npos) << s.message;
}

TEST(JointRegression, MalformedBlocksAndOptionsAreRefused) {
  RandomProblem p = MakeProblem(Eigen::VectorXd::Ones(12), 4, 6, 20, 0.0, 5);
  JointStlsqOptions o;
  o.threshold.assign(12, 0.05);
  Eigen::VectorXd x;
  JointStlsqSummary s;
  auto bad = p.blocks;
  bad[0].columns[0] = 40;
  EXPECT_THROW(JointStlsq(o, bad, 12, &x, &s), InputError);
  bad = p.blocks;
  bad[0].R = Eigen::MatrixXd::Identity(3, 3);
  EXPECT_THROW(JointStlsq(o, bad, 12, &x, &s), InputError);
  o.threshold.assign(11, 0.05);
  try {
    JointStlsq(o, p.blocks, 12, &x, &s);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("11 values for 12 unknowns"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ParseEnum<JointSolver>("cholesky", "--solver"), InputError);
}

}  // namespace
}  // namespace mfdc
