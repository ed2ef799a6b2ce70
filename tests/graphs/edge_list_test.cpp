#include "graphs/edge_list.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cstdio>
#include <string>

#include "core/atomic_file.h"
#include "core/error.h"

namespace mfdc {
namespace {

std::string ParseError(const std::string& text, Eigen::Index n,
                       const std::vector<std::string>& names = {}, bool directed = false) {
  try {
    ParseEdgeList(text, "net.csv", n, names, directed);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected InputError for:\n" << text;
  return {};
}

TEST(EdgeList, ReadsIdsWithHeaderAndWeights) {
  const Graph g =
      ParseEdgeList("from,to,weight\n0,1,2.5\n1 , 2\n\n# comment\n2,3,1e-1\n", "net.csv", 4);
  EXPECT_FALSE(g.directed());
  EXPECT_EQ(g.NumEdges(), 3);
  const Eigen::MatrixXd a(g.adjacency());
  EXPECT_EQ(a(0, 1), 2.5);
  EXPECT_EQ(a(1, 0), 2.5);
  EXPECT_EQ(a(2, 1), 1.0);
  EXPECT_EQ(a(3, 2), 0.1);
}

TEST(EdgeList, HeaderIsOptionalAndCrlfAccepted) {
  const Graph g = ParseEdgeList("0,1\r\n1,2\r\n", "net.csv", 3);
  EXPECT_EQ(g.NumEdges(), 2);
  const Graph h = ParseEdgeList("FROM,To\r\n0,1\r\n", "net.csv", 3);
  EXPECT_EQ(h.NumEdges(), 1);
}

TEST(EdgeList, DirectedRowMeansToListensToFrom) {
  const Graph g = ParseEdgeList("from,to,weight\n0,1,3\n", "net.csv", 2, {}, true);
  const Eigen::MatrixXd a(g.adjacency());
  EXPECT_EQ(a(1, 0), 3.0);
  EXPECT_EQ(a(0, 1), 0.0);
}

TEST(EdgeList, ReadsNamesAndIds) {
  const std::vector<std::string> names = {"osc1", "osc2", "osc3"};
  const Graph g = ParseEdgeList("from,to\nosc1,osc2\nosc3,1\n", "net.csv", 3, names, true);
  const Eigen::MatrixXd a(g.adjacency());
  EXPECT_EQ(a(1, 0), 1.0);  // osc1 -> osc2
  EXPECT_EQ(a(1, 2), 1.0);  // osc3 -> 1 (= osc2)
  EXPECT_EQ(g.NumEdges(), 2);
  EXPECT_EQ(g.NodeName(2), "osc3");
}

TEST(EdgeList, NameTakesPrecedenceOverId) {
  // The agent named "0" is node 1.
  const Graph g = ParseEdgeList("0,2\n", "net.csv", 3, {"a", "0", "b"}, true);
  EXPECT_EQ(Eigen::MatrixXd(g.adjacency())(2, 1), 1.0);
}

TEST(EdgeList, UnknownNodeNamesLineAndValidRange) {
  const std::string id = ParseError("from,to\n0,1\n1,4\n", 4);
  EXPECT_NE(id.find("net.csv:3:"), std::string::npos) << id;
  EXPECT_NE(id.find("unknown node '4'"), std::string::npos) << id;
  EXPECT_NE(id.find("0..3"), std::string::npos) << id;
  const std::string name = ParseError("a,b\nb,zed\n", 2, {"a", "b"});
  EXPECT_NE(name.find("net.csv:2:"), std::string::npos) << name;
  EXPECT_NE(name.find("'zed'"), std::string::npos) << name;
  EXPECT_NE(name.find("a, b"), std::string::npos) << name;
  EXPECT_NE(ParseError("-1,0\n", 2).find("unknown node '-1'"), std::string::npos);
}

TEST(EdgeList, MalformedLines) {
  for (const char* text : {"0\n", "0,1,2,3\n", "0,,1\n", "0,1,heavy\n", "0,1,2x\n"}) {
    const std::string msg = ParseError(std::string("0,2\n") + text, 3);
    EXPECT_NE(msg.find("net.csv:2:"), std::string::npos) << msg;
    EXPECT_NE(msg.find("malformed line"), std::string::npos) << msg;
  }
}

TEST(EdgeList, NonPositiveOrNonFiniteWeight) {
  for (const char* w : {"0", "-2", "inf", "nan"}) {
    const std::string msg = ParseError(std::string("0,1,") + w + "\n", 2);
    EXPECT_NE(msg.find("net.csv:1:"), std::string::npos) << msg;
    EXPECT_NE(msg.find("must be finite and > 0"), std::string::npos) << msg;
  }
}

TEST(EdgeList, DuplicateEdgeNamesBothLines) {
  const std::string msg = ParseError("from,to\n0,1\n1,2\n0,1\n", 3);
  EXPECT_NE(msg.find("net.csv:4:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("duplicate edge"), std::string::npos) << msg;
  EXPECT_NE(msg.find("net.csv:2"), std::string::npos) << msg;
  // In a directed graph the reverse arc is a different edge.
  EXPECT_EQ(ParseEdgeList("0,1\n1,0\n", "net.csv", 2, {}, true).NumEdges(), 2);
}

// One rule for directed and undirected files (edge_list.h): an undirected edge may be listed both
// ways with one weight, which is how graph.csv lists an adjacency; `# directed` before the first
// edge makes the file directed.
TEST(EdgeList, AdjacencyListedBothWaysReadsBackAsTheSameGraph) {
  const Graph ring = Graph::FromEdges(4, {{0, 1, 1.0}, {1, 2, 2.0}, {2, 3, 1.0}, {3, 0, 0.5}}, false);
  std::string arcs = "from,to,weight\n";  // one line per a_ij != 0, as control --logs writes it
  const auto& adj = ring.adjacency();
  for (Eigen::Index i = 0; i < adj.outerSize(); ++i)
    for (Graph::Adjacency::InnerIterator it(adj, i); it; ++it) arcs += fmt::format("{},{},{:.17g}\n", it.col(), i, it.value());
  const Graph back = ParseEdgeList(arcs, "graph.csv", 4);
  EXPECT_FALSE(back.directed());
  EXPECT_EQ(back.NumEdges(), 4);
  EXPECT_EQ(Eigen::MatrixXd(back.adjacency()), Eigen::MatrixXd(ring.adjacency()));
  // Two weights for one undirected edge: refused, saying how to read it as directed.
  const std::string msg = ParseError("0,1,1\n1,0,2\n", 2);
  EXPECT_NE(msg.find("net.csv:2:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("# directed"), std::string::npos) << msg;
  // The marker, after the header or before it: a directed graph with both arcs and their weights.
  for (const char* text : {"from,to,weight\n# directed\n0,1,1\n1,0,2\n", "# directed\n0,1,1\n1,0,2\n"}) {
    const Graph d = ParseEdgeList(text, "net.csv", 2);
    EXPECT_TRUE(d.directed());
    EXPECT_EQ(d.adjacency().coeff(1, 0), 1.0);
    EXPECT_EQ(d.adjacency().coeff(0, 1), 2.0);
  }
  // A "# directed" after the first edge is a comment.
  EXPECT_FALSE(ParseEdgeList("0,1\n# directed\n1,2\n", "net.csv", 3).directed());
}

TEST(EdgeList, SelfLoopRefused) {
  const std::string msg = ParseError("0,1\n2,2\n", 3);
  EXPECT_NE(msg.find("net.csv:2:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("self loop"), std::string::npos) << msg;
}

TEST(EdgeList, ReadsFileAndReportsMissingOne) {
  const std::string path = ::testing::TempDir() + "/mfdc_edge_list_test.csv";
  WriteFileAtomically(path, "from,to,weight\n0,1,1\n1,2,4\n");
  const Graph g = ReadEdgeList(path, 3);
  EXPECT_EQ(g.NumEdges(), 2);
  EXPECT_EQ(g.InDegrees()[1], 5.0);
  std::remove(path.c_str());
  EXPECT_THROW(ReadEdgeList(path, 3), InputError);
}

TEST(EdgeList, NamesMustMatchNodeCount) {
  EXPECT_THROW(ParseEdgeList("0,1\n", "net.csv", 3, {"a", "b"}), InputError);
}

}  // namespace
}  // namespace mfdc
