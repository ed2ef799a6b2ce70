// libFuzzer target: scenario files, explicit agents or a population (ParseJson, then
// Scenario::FromJson, then its JSON form). Populations of more than 64 agents are left out: a
// valid population of 20,000 agents is expanded on purpose and would only slow the search.
#include "core/json_input.h"
#include "core/scenario.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  using namespace mfdc;
  fuzz::Refusable("scenario.json", fuzz::AsText(data, size), [&] {
    const nlohmann::json j = ParseJson(fuzz::AsText(data, size), "scenario.json");
    if (j.is_object() && j.contains("population") && j["population"].is_object() && j["population"].contains("count") &&
        j["population"]["count"].is_number() && j["population"]["count"].get<double>() > 64) {
      return;
    }
    const Scenario sc = Scenario::FromJson(j, "scenario.json");
    static_cast<void>(sc.ToJson().dump());
  });
  return 0;
}
