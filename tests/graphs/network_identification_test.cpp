#include "graphs/network_identification.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/csv_log.h"
#include "core/error.h"
#include "tests/test_support.h"

namespace mfdc {
namespace {

// A small diffusively coupled network, simulated here by RK4 on the dense closed loop
//   dx_i = A_i x_i + B e_i(t) + sum_j a_ij G (x_j - x_i),
// e_i a sum of three sines of agent-specific frequencies and phases.
struct TestNetwork {
  int N = 0;
  std::vector<Eigen::Matrix2d> A;
  Eigen::Vector2d B{1, 0};
  Eigen::Matrix2d G;
  Eigen::MatrixXd adjacency;  // a_ij
  std::vector<Edge> edges;    // j -> i with a_ij

  double Excitation(int i, double t) const {
    double e = 0;
    for (int c = 0; c < 3; ++c) e += std::sin((0.7 + 0.9 * c + 0.31 * i) * t + 1.3 * i + 2.1 * c);
    return e;
  }
  Eigen::VectorXd Rhs(double t, const Eigen::VectorXd& x) const {
    Eigen::VectorXd dx(2 * N);
    for (int i = 0; i < N; ++i) {
      Eigen::Vector2d d = A[static_cast<size_t>(i)] * x.segment<2>(2 * i) + B * Excitation(i, t);
      for (int j = 0; j < N; ++j) d += adjacency(i, j) * G * (x.segment<2>(2 * j) - x.segment<2>(2 * i));
      dx.segment<2>(2 * i) = d;
    }
    return dx;
  }
  NetworkLogs Simulate(double h, int samples) const {
    Eigen::MatrixXd X(samples, 2 * N);
    Eigen::VectorXd x(2 * N);
    for (int i = 0; i < N; ++i) x.segment<2>(2 * i) << std::cos(i), std::sin(2.0 * i);
    for (int s = 0; s < samples; ++s) {
      X.row(s) = x.transpose();
      const double t = s * h;
      const Eigen::VectorXd k1 = Rhs(t, x), k2 = Rhs(t + h / 2, x + h / 2 * k1), k3 = Rhs(t + h / 2, x + h / 2 * k2),
                            k4 = Rhs(t + h, x + h * k3);
      x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    NetworkLogs logs;
    logs.t = Eigen::VectorXd::LinSpaced(samples, 0, h * (samples - 1));
    for (int i = 0; i < N; ++i) {
      IdentificationData d;
      d.source = "agent_" + std::to_string(i) + ".csv";
      d.h = h;
      d.X = X.middleCols(2 * i, 2);
      d.U.resize(samples, 1);
      for (int s = 0; s < samples; ++s) d.U(s, 0) = Excitation(i, logs.t[s]);
      d.states = {"x1", "x2"};
      d.inputs = {"e"};
      logs.agents.push_back(std::move(d));
    }
    return logs;
  }
};

// A ring of N with one chord, weights between 0.6 and 1.4, undirected.
TestNetwork MakeNetwork(int N) {
  TestNetwork net;
  net.N = N;
  net.G << 0.5, 0.2, 0, 0;  // B K with K = [0.5 0.2]
  net.adjacency = Eigen::MatrixXd::Zero(N, N);
  auto connect = [&](int i, int j, double w) {
    net.adjacency(i, j) = net.adjacency(j, i) = w;
  };
  for (int i = 0; i < N; ++i) connect(i, (i + 1) % N, 0.6 + 0.8 * ((i * 37) % 11) / 10.0);
  connect(0, N / 2, 1.1);
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j)
      if (net.adjacency(i, j) != 0) net.edges.push_back({j, i, net.adjacency(i, j)});
  for (int i = 0; i < N; ++i) {
    const double s = 1 + 0.3 * std::sin(3.0 * i + 1);
    Eigen::Matrix2d A;
    A << -0.1 * s, 2 * s, -2 / s, -0.1 / s;
    net.A.push_back(A);
  }
  return net;
}

NetworkIdentifyOptions Options(const TestNetwork& net) {
  NetworkIdentifyOptions o;
  o.sg_window = 11;
  o.sg_order = 3;
  o.inner_coupling = {net.G};
  return o;
}

double CoefficientError(const NetworkIdentification& r, const TestNetwork& net) {
  double worst = 0;
  for (int i = 0; i < net.N; ++i) {
    const SparseModel& m = r.models[static_cast<size_t>(i)];
    for (int k = 0; k < m.library().size(); ++k) {
      const std::string& name = m.library().term(k).name;
      for (int row = 0; row < 2; ++row) {
        double expected = 0;
        if (name == "x1") expected = net.A[static_cast<size_t>(i)](row, 0);
        if (name == "x2") expected = net.A[static_cast<size_t>(i)](row, 1);
        if (name == "e") expected = net.B[row];
        worst = std::max(worst, std::abs(m.coefficients()(k, row) - expected));
      }
    }
  }
  return worst;
}

TEST(NetworkIdentification, RecoversASmallNetworkAndItsAgents) {
  const TestNetwork net = MakeNetwork(6);
  const NetworkLogs logs = net.Simulate(2e-3, 4001);
  NetworkIdentification r;
  ASSERT_TRUE(IdentifyNetwork(Options(net), logs, &r)) << r.message;
  const EdgeRecovery e = CompareEdges(r.edges, net.edges);
  EXPECT_EQ(e.true_edges, 14);
  EXPECT_EQ(e.precision, 1.0);
  EXPECT_EQ(e.recall, 1.0);
  EXPECT_LT(e.weight_max_error, 1e-3);
  EXPECT_LT(CoefficientError(r, net), 1e-3);
  // Every agent's model holds exactly its own linear terms.
  for (const auto& m : r.models) EXPECT_EQ(m.NumActiveTerms(), 5) << m.Equations();
}

TEST(NetworkIdentification, SymmetricAndSharedTiesGiveOneValuePerTie) {
  const TestNetwork net = MakeNetwork(6);
  const NetworkLogs logs = net.Simulate(2e-3, 4001);
  NetworkIdentifyOptions o = Options(net);
  o.symmetric = true;
  o.shared = {"e"};
  const NetworkRegression problem(o, logs);
  // 12 own terms x 2 equations per agent, e's two coefficients once, 15 undirected pairs.
  EXPECT_EQ(problem.unknowns(), 6 * 12 * 2 + 2 + 15);
  EXPECT_EQ(problem.CoefficientUnknown(0, 3, 1), problem.CoefficientUnknown(5, 3, 1));  // term 3 is e
  EXPECT_EQ(problem.library().term(3).name, "e");
  NetworkIdentification r;
  ASSERT_TRUE(IdentifyNetwork(o, logs, &r)) << r.message;
  for (const Edge& e : r.edges) {
    const auto back = std::find_if(r.edges.begin(), r.edges.end(), [&](const Edge& f) { return f.from == e.to && f.to == e.from; });
    ASSERT_NE(back, r.edges.end());
    EXPECT_EQ(back->weight, e.weight);  // one unknown, not two close values
  }
  for (const auto& m : r.models) {
    EXPECT_EQ(m.Coefficient("x1", "e"), r.models[0].Coefficient("x1", "e"));
    EXPECT_NEAR(m.Coefficient("x1", "e"), 1.0, 1e-3);
    EXPECT_EQ(m.Coefficient("x2", "e"), 0.0);
  }
  const EdgeRecovery e = CompareEdges(r.edges, net.edges);
  EXPECT_EQ(e.precision, 1.0);
  EXPECT_EQ(e.recall, 1.0);
  EXPECT_LT(e.weight_max_error, 1e-3);
}

TEST(NetworkIdentification, SparseSystemEqualsDenseConstructionAndItsCompression) {
  const TestNetwork net = MakeNetwork(4);
  const NetworkLogs logs = net.Simulate(5e-3, 400);
  for (bool symmetric : {false, true}) {
    NetworkIdentifyOptions o = Options(net);
    o.symmetric = symmetric;
    o.library = "const,poly:1,input,poly:2";  // well conditioned on 400 samples, so both solves agree to rounding
    o.shared = {"x1*x2"};
    const NetworkRegression problem(o, logs);
    Eigen::SparseMatrix<double> A;
    Eigen::VectorXd b;
    problem.FullSystem(&A, &b);
    // The dense construction, straight from the model's formula.
    const int p = problem.library().size();
    const Eigen::Index T = 400;
    Eigen::MatrixXd D = Eigen::MatrixXd::Zero(4 * 2 * T, problem.unknowns());
    Eigen::VectorXd y(4 * 2 * T);
    for (int i = 0; i < 4; ++i) {
      ASSERT_EQ(static_cast<Eigen::Index>(problem.Samples(i).size()), T);
      const Eigen::MatrixXd theta = problem.library().EvaluateDense(problem.Smoothed(i), logs.agents[static_cast<size_t>(i)].U);
      for (int r = 0; r < 2; ++r)
        for (Eigen::Index t = 0; t < T; ++t) {
          const Eigen::Index row = (i * 2 + r) * T + t;
          y[row] = problem.Derivatives(i)(t, r);
          for (int k = 0; k < p; ++k) D(row, problem.CoefficientUnknown(i, k, r)) += theta(t, k);
          const auto& cand = problem.Candidates(i);
          for (size_t q = 0; q < cand.size(); ++q) {
            double v = 0;
            for (int c = 0; c < 2; ++c) v += net.G(r, c) * (problem.Smoothed(cand[q])(t, c) - problem.Smoothed(i)(t, c));
            D(row, problem.WeightUnknown(i, q)) += v;
          }
        }
    }
    ASSERT_EQ(A.rows(), D.rows());
    ASSERT_EQ(A.cols(), D.cols());
    EXPECT_LT((Eigen::MatrixXd(A) - D).cwiseAbs().maxCoeff(), 1e-13);
    EXPECT_EQ((b - y).cwiseAbs().maxCoeff(), 0.0);
    // Least squares on the compressed system equals least squares on the full one.
    Eigen::SparseMatrix<double> Ac;
    Eigen::VectorXd bc;
    AssembleJointSystem(problem.CompressedBlocks(), problem.unknowns(), {}, &Ac, &bc);
    EXPECT_EQ(Ac.rows(), 4 * (2 * p + 3));  // per agent: every term in both equations, 3 weights
    const Eigen::VectorXd full = SolveJointLeastSquares(JointSolver::kSparseQr, A, b);
    const Eigen::VectorXd compressed = SolveJointLeastSquares(JointSolver::kSparseQr, Ac, bc);
    EXPECT_LT((full - compressed).cwiseAbs().maxCoeff(), 1e-9 * full.cwiseAbs().maxCoeff()) << "symmetric " << symmetric;
  }
}

TEST(NetworkIdentification, CandidateSets) {
  const auto knn = NetworkCandidates("knn:3", 8);
  EXPECT_EQ(knn[0], (std::vector<Eigen::Index>{1, 6, 7}));
  EXPECT_EQ(knn[4], (std::vector<Eigen::Index>{2, 3, 5}));
  EXPECT_EQ(NetworkCandidates("knn:2", 8)[4], (std::vector<Eigen::Index>{3, 5}));
  EXPECT_EQ(NetworkCandidates("all", 3)[1], (std::vector<Eigen::Index>{0, 2}));
  EXPECT_EQ(NetworkCandidates("knn:50", 4)[2], (std::vector<Eigen::Index>{0, 1, 3}));
  test::TempDir dir;
  const std::string file = dir.Write("cand.csv", "from,to\n1,0\n2,0\n0,3\n");
  const auto c = NetworkCandidates(file, 4);
  EXPECT_EQ(c[0], (std::vector<Eigen::Index>{1, 2}));
  EXPECT_EQ(c[3], (std::vector<Eigen::Index>{0}));
  EXPECT_TRUE(c[1].empty());
  const std::string unknown = dir.Write("bad.csv", "from,to\n1,0\n9,2\n");
  try {
    NetworkCandidates(unknown, 4);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.csv:3"), std::string::npos) << e.what();
  }
  EXPECT_THROW(NetworkCandidates("knn:0", 4), InputError);
  EXPECT_THROW(NetworkCandidates("knn:x", 4), InputError);
}

TEST(NetworkIdentification, LogsOnDifferentTimeBasesAreRefused) {
  test::TempDir dir;
  auto write = [&](int i, int rows, double h) {
    Eigen::MatrixXd v(rows, 4);
    for (int r = 0; r < rows; ++r) v.row(r) << r * h, std::sin(r * h + i), std::cos(r * h), std::sin(3 * r * h);
    WriteCsvLog(dir.File("agent_" + std::to_string(i) + ".csv"), {"t", "x1", "x2", "e"}, v);
  };
  write(0, 50, 0.01);
  write(1, 50, 0.01);
  const NetworkLogs ok = ReadNetworkLogs(dir.File(""));
  ASSERT_EQ(ok.agents.size(), 2u);
  EXPECT_EQ(ok.agents[1].inputs, (std::vector<std::string>{"e"}));
  EXPECT_EQ(ok.agents[1].states, (std::vector<std::string>{"x1", "x2"}));
  auto refused = [&](const std::string& needle) {
    try {
      ReadNetworkLogs(dir.File(""));
      ADD_FAILURE() << "accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  write(1, 49, 0.01);
  refused("agent_1.csv: 49 samples");
  write(1, 50, 0.0101);
  refused("agent_1.csv: sample 2");
  write(1, 50, 0.01);
  write(3, 50, 0.01);
  refused("no log agent_2.csv");
}

TEST(NetworkIdentification, ACandidateThatNeverDiffersIsReportedRankDeficient) {
  const TestNetwork net = MakeNetwork(4);
  NetworkLogs logs = net.Simulate(5e-3, 400);
  logs.agents[1].X = logs.agents[0].X;  // agent 1's states equal agent 0's: x_1 - x_0 = 0
  NetworkIdentifyOptions o = Options(net);
  o.candidates = "knn:2";
  NetworkIdentification r;
  EXPECT_FALSE(IdentifyNetwork(o, logs, &r));
  EXPECT_FALSE(r.ok());
  EXPECT_TRUE(r.models.empty());
  EXPECT_NE(r.message.find("rank deficient"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("weight 1 -> 0"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("weight 0 -> 1"), std::string::npos) << r.message;
}

TEST(NetworkIdentification, BadOptionsAreNamed) {
  const TestNetwork net = MakeNetwork(4);
  const NetworkLogs logs = net.Simulate(5e-3, 100);
  NetworkIdentifyOptions o = Options(net);
  o.shared = {"x7"};
  try {
    NetworkRegression problem(o, logs);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("NetworkIdentifyOptions::shared x7"), std::string::npos) << e.what();
  }
  o = Options(net);
  o.inner_coupling = {Eigen::Matrix3d::Identity()};
  EXPECT_THROW(NetworkRegression(o, logs), InputError);
  o.inner_coupling = {net.G, net.G};
  EXPECT_THROW(NetworkRegression(o, logs), InputError);
  o.inner_coupling.clear();
  EXPECT_THROW(NetworkRegression(o, logs), InputError);
}

}  // namespace
}  // namespace mfdc
