// The robust certificate (graphs/robust_certificate.h) against sampled models: every model drawn
// inside a box it certifies gives a stable closed loop with the same gains, and a box past its
// largest certified size is refused.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <random>

#include "core/scenario.h"
#include "graphs/consensus_design.h"
#include "graphs/graph_generators.h"
#include "graphs/robust_certificate.h"

namespace mfdc {
namespace {

struct Case {
  std::vector<LinearAgent> agents;
  std::vector<std::string> names;
  std::vector<AgentUncertainty> sigma;
  Graph graph;
  Eigen::VectorXd pinning;
  ProtocolOptions protocol;
  GainDesign design;
};

// The paper's three oscillators, tracking on a ring with the leader at agent 0, and a standard
// error of 1 % of each linear coefficient's size (0 where a coefficient is absent).
Case PaperCase() {
  const Scenario sc = Scenario::Load(std::string(MFDC_DATA_DIR) + "/paper/scenario.json");
  Case c;
  for (const auto& a : sc.agents) {
    c.agents.push_back({a.dynamics.A, a.dynamics.B});
    c.names.push_back(a.name);
    c.sigma.push_back({0.01 * a.dynamics.A.cwiseAbs(), 0.01 * a.dynamics.B.cwiseAbs()});
  }
  c.graph = RingGraph(3);
  c.pinning = LeaderPinning(3, {0});
  c.protocol.protocol = Protocol::kTracking;
  c.protocol.leaders = {0};
  c.design = DesignGains(GainDesignOptions{}, c.protocol, c.graph, c.pinning, c.agents, c.names);
  return c;
}

RobustCertificate Certify(const Case& c, double confidence) {
  RobustCertificateOptions o;
  o.confidence = confidence;
  return CertifyRobustStability(o, ClosedLoopMatrix(c.graph, c.pinning, c.agents, c.design, c.protocol), c.graph, c.pinning,
                                c.design, c.protocol, c.sigma);
}

TEST(RobustCertificate, LargestConfidenceIsWhereTheMarginVanishes) {
  const Case c = PaperCase();
  const RobustCertificate r = Certify(c, 1);
  ASSERT_TRUE(r.computed) << r.message;
  ASSERT_TRUE(std::isfinite(r.largest_confidence));
  EXPECT_GT(r.largest_confidence, 0);
  EXPECT_TRUE(Certify(c, 0.99 * r.largest_confidence).holds);
  EXPECT_FALSE(Certify(c, 1.01 * r.largest_confidence).holds);
  EXPECT_NEAR(Certify(c, r.largest_confidence).margin, 0, 1e-12);
}

TEST(RobustCertificate, EveryModelInsideACertifiedBoxGivesAStableLoop) {
  const Case c = PaperCase();
  const double kappa = 0.99 * Certify(c, 1).largest_confidence;
  ASSERT_TRUE(Certify(c, kappa).holds);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(-1, 1);
  double worst = -std::numeric_limits<double>::infinity();
  for (int draw = 0; draw < 300; ++draw) {
    std::vector<LinearAgent> drawn = c.agents;
    for (size_t i = 0; i < drawn.size(); ++i) {
      // Half the draws at the box's corners, where a convex bound is tightest.
      const bool corner = draw % 2 == 0;
      auto perturb = [&](double s) { return kappa * s * (corner ? (unit(rng) < 0 ? -1.0 : 1.0) : unit(rng)); };
      drawn[i].A += c.sigma[i].A.unaryExpr(perturb);
      drawn[i].B += c.sigma[i].B.unaryExpr(perturb);
    }
    // The deployed gains on the drawn agents.
    const Eigen::MatrixXd A_cl(ClosedLoopMatrix(c.graph, c.pinning, drawn, c.design, c.protocol));
    worst = std::max(worst, Eigen::EigenSolver<Eigen::MatrixXd>(A_cl, false).eigenvalues().real().maxCoeff());
  }
  EXPECT_LT(worst, 0);
}

TEST(RobustCertificate, ABoxTooLargeFailsAndAnUnstableLoopIsNotCertified) {
  Case c = PaperCase();
  const double kappa_max = Certify(c, 1).largest_confidence;
  const RobustCertificate large = Certify(c, 10 * kappa_max);
  EXPECT_TRUE(large.computed);
  EXPECT_FALSE(large.holds);
  EXPECT_LT(large.margin, 0);
  // A gain of the wrong sign destabilizes the nominal loop: nothing to certify.
  for (auto& K : c.design.K) K = -K;
  const RobustCertificate unstable = Certify(c, 1);
  EXPECT_FALSE(unstable.computed);
  EXPECT_FALSE(unstable.holds);
}

}  // namespace
}  // namespace mfdc
