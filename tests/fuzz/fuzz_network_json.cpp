// libFuzzer target: network.json as network-identify reads it (ParseJson, then
// NetworkFileFromJson): the inner couplings and the true agents, each matrix written back as JSON
// and read again to the same values.
#include "core/json_input.h"
#include "core/json_matrix.h"
#include "core/network_file.h"
#include "tests/fuzz/fuzz_common.h"

namespace {

void CheckRoundTrip(const Eigen::MatrixXd& m) {
  if (m.size() == 0) return;
  if (!m.allFinite() || mfdc::MatrixFromJson(mfdc::MatrixToJson(m), "again") != m) {
    std::fprintf(stderr, "a matrix of network.json does not read back as written\n");
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  using namespace mfdc;
  fuzz::Refusable("network.json", fuzz::AsText(data, size), [&] {
    const NetworkFile file = NetworkFileFromJson(ParseJson(fuzz::AsText(data, size), "network.json"), "network.json");
    for (const auto& G : file.inner_coupling)
      if (G) CheckRoundTrip(*G);
    for (const auto& agent : file.true_dynamics) {
      if (!agent) continue;
      CheckRoundTrip(agent->A);
      CheckRoundTrip(agent->B);
    }
  });
  return 0;
}
