// libFuzzer target: gains files as `mfdc control --gains` reads them (cli/gains_file.h), for the
// agents a, b and c with 2 states and 1 input. A file that reads is written back with
// WriteGainsFile and must read again to the same controller: gains, feedforward, pinning and graph.
#include <cstdio>
#include <cstdlib>

#include "cli/gains_file.h"
#include "core/json_input.h"
#include "tests/fuzz/fuzz_common.h"

namespace {

bool SameController(const mfdc::cli::DeployedController& a, const mfdc::cli::DeployedController& b) {
  if (a.protocol != b.protocol || a.names != b.names || a.states != b.states || a.inputs != b.inputs ||
      a.controlled != b.controlled || a.reference != b.reference || a.design.coupling != b.design.coupling ||
      a.design.K.size() != b.design.K.size() || a.x_ref.size() != b.x_ref.size() || a.u_ff.size() != b.u_ff.size() ||
      a.pinning.size() != b.pinning.size() || a.pinning != b.pinning || a.design.integral_gain.size() != b.design.integral_gain.size() ||
      a.design.integral_gain != b.design.integral_gain) {
    return false;
  }
  for (size_t i = 0; i < a.design.K.size(); ++i)
    if (a.design.K[i] != b.design.K[i]) return false;
  for (size_t i = 0; i < a.x_ref.size(); ++i)
    if (a.x_ref[i] != b.x_ref[i] || a.u_ff[i] != b.u_ff[i]) return false;
  const Eigen::MatrixXd A = Eigen::MatrixXd(a.graph.adjacency()), B = Eigen::MatrixXd(b.graph.adjacency());
  return A == B;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  using namespace mfdc;
  const std::vector<std::string> names = {"a", "b", "c"};
  fuzz::Refusable("gains.json", fuzz::AsText(data, size), [&] {
    const cli::DeployedController read = cli::GainsFromJson(ParseJson(fuzz::AsText(data, size), "gains.json"), "gains.json", names, 2, 1);
    const std::string path = fuzz::ScratchPath() + ".gains.json";
    cli::WriteGainsFile(path, read);
    const cli::DeployedController again = cli::ReadGainsFile(path, names, 2, 1);
    std::remove(path.c_str());
    if (!SameController(read, again)) {
      std::fprintf(stderr, "a gains file does not read back as written\n");
      std::abort();
    }
  });
  return 0;
}
