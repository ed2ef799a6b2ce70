#include "graphs/graph_spec.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cstdio>
#include <string>

#include "core/atomic_file.h"
#include "core/error.h"
#include "graphs/graph_generators.h"

namespace mfdc {
namespace {

std::string SpecError(const std::string& spec, Eigen::Index n, bool directed = false) {
  try {
    MakeGraph(spec, n, 1, {}, directed);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected InputError for spec " << spec;
  return {};
}

bool SameAdjacency(const Graph& a, const Graph& b) {
  return a.num_nodes() == b.num_nodes() &&
         Eigen::MatrixXd(a.adjacency()) == Eigen::MatrixXd(b.adjacency());
}

TEST(GraphSpec, NamedShapes) {
  EXPECT_TRUE(SameAdjacency(MakeGraph("path", 6, 0), PathGraph(6)));
  EXPECT_TRUE(SameAdjacency(MakeGraph("ring", 6, 0), RingGraph(6)));
  EXPECT_TRUE(SameAdjacency(MakeGraph("star", 6, 0), StarGraph(6)));
  EXPECT_TRUE(SameAdjacency(MakeGraph("complete", 6, 0), CompleteGraph(6)));
  EXPECT_TRUE(SameAdjacency(MakeGraph("grid:3x4", 12, 0), GridGraph(3, 4)));
}

TEST(GraphSpec, RandomGeneratorsUseSeedAndParameters) {
  EXPECT_TRUE(SameAdjacency(MakeGraph("er:p=0.1", 100, 4), ErdosRenyiGraph(100, 0.1, 4)));
  EXPECT_TRUE(SameAdjacency(MakeGraph("ws:k=4,p=0.3", 100, 4), WattsStrogatzGraph(100, 4, 0.3, 4)));
  EXPECT_TRUE(SameAdjacency(MakeGraph("ws:p=0.3,k=4", 100, 4), WattsStrogatzGraph(100, 4, 0.3, 4)));
  EXPECT_TRUE(SameAdjacency(MakeGraph("ba:m=2", 100, 4), BarabasiAlbertGraph(100, 2, 4)));
}

TEST(GraphSpec, NamesApplyToGenerators) {
  const Graph g = MakeGraph("path", 3, 0, {"a", "b", "c"});
  EXPECT_EQ(g.NodeName(2), "c");
  EXPECT_TRUE(SameAdjacency(g, PathGraph(3)));
}

TEST(GraphSpec, InvalidSpecsNameSpecAndExpectation) {
  const std::string grid = SpecError("grid:3x4", 10);
  EXPECT_NE(grid.find("'grid:3x4'"), std::string::npos) << grid;
  EXPECT_NE(grid.find("R * C"), std::string::npos) << grid;
  EXPECT_NE(SpecError("grid:3by4", 12).find("grid:RxC"), std::string::npos);
  EXPECT_NE(SpecError("er:p=abc", 10).find("not a number"), std::string::npos);
  EXPECT_NE(SpecError("er:q=0.1", 10).find("unknown parameter 'q'"), std::string::npos);
  EXPECT_NE(SpecError("ws:k=4", 10).find("missing parameter 'p'"), std::string::npos);
  EXPECT_NE(SpecError("ws:k=4,p=0.1,k=6", 10).find("given twice"), std::string::npos);
  EXPECT_NE(SpecError("ring:5", 10).find("takes no parameters"), std::string::npos);
  const std::string ws = SpecError("ws:k=5,p=0.1", 10);
  EXPECT_NE(ws.find("'ws:k=5,p=0.1'"), std::string::npos) << ws;
  EXPECT_NE(ws.find("even"), std::string::npos) << ws;
  const std::string unknown = SpecError("no_such_graph.csv", 10);
  EXPECT_NE(unknown.find("'no_such_graph.csv'"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("ws:k=K,p=P"), std::string::npos) << unknown;
  EXPECT_NE(SpecError("ring", 10, true).find("undirected"), std::string::npos);
}

TEST(GraphSpec, OtherwiseAnEdgeListFile) {
  const std::string path = ::testing::TempDir() + "/mfdc_graph_spec_test.csv";
  WriteFileAtomically(path, "from,to\n0,1\n1,2\n2,0\n");
  const Graph g = MakeGraph(path, 3, 0, {}, true);
  EXPECT_TRUE(g.directed());
  EXPECT_EQ(g.NumEdges(), 3);
  EXPECT_EQ(Eigen::MatrixXd(g.adjacency())(1, 0), 1.0);
  std::remove(path.c_str());
}

}  // namespace
}  // namespace mfdc
