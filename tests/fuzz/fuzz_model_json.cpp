// libFuzzer target: model files as every command loads them (SparseModel::Load is ReadJsonFile,
// that is ParseJson of the file's text, then SparseModel::FromJson; validate, design, show,
// predict and control differ only in what they do with the model), then its equations and its
// JSON form, which must read back to the same model.
#include <cstdio>
#include <cstdlib>

#include "core/json_input.h"
#include "core/sparse_model.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  using namespace mfdc;
  fuzz::Refusable("model.json", fuzz::AsText(data, size), [&] {
    const SparseModel model = SparseModel::FromJson(ParseJson(fuzz::AsText(data, size), "model.json"), "model.json");
    const std::string equations = model.Equations();
    const std::string text = model.ToJson().dump();
    const SparseModel again = SparseModel::FromJson(ParseJson(text, "again.json"), "again.json");
    if (again.Equations() != equations || again.ToJson().dump() != text) {
      std::fprintf(stderr, "a model does not read back as written:\n%s\n", text.c_str());
      std::abort();
    }
  });
  return 0;
}
