// libFuzzer target: edge lists, on 8 numbered agents and on 3 named ones, directed and not.
#include "graphs/edge_list.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  using namespace mfdc;
  const std::string_view text = fuzz::AsText(data, size);
  for (const bool directed : {false, true}) {
    fuzz::Refusable("graph.csv", text, [&] { ParseEdgeList(text, "graph.csv", 8, {}, directed); });
    fuzz::Refusable("graph.csv", text, [&] { ParseEdgeList(text, "graph.csv", 3, {"a", "b", "7"}, directed); });
  }
  return 0;
}
