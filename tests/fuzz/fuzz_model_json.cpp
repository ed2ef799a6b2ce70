// libFuzzer target: model files (ParseJson, then SparseModel::FromJson, then its equations).
#include "core/json_input.h"
#include "core/sparse_model.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  using namespace mfdc;
  fuzz::Refusable("model.json", fuzz::AsText(data, size), [&] {
    const SparseModel model = SparseModel::FromJson(ParseJson(fuzz::AsText(data, size), "model.json"), "model.json");
    static_cast<void>(model.Equations());
    static_cast<void>(model.ToJson().dump());
  });
  return 0;
}
