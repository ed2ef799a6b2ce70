// libFuzzer target: scenario files, explicit agents or a population (ParseJson, then
// Scenario::FromJson, then its JSON form, read back to the same agents). A population of more
// than 64 agents is made larger than Scenario::kExpandedPopulation, so that it stays compact (a
// valid population of 20,000 agents is expanded on purpose and would only slow the search), and
// its first and last agents are drawn as the commands that take populations draw them.
#include <cstdio>
#include <cstdlib>

#include "core/json_input.h"
#include "core/scenario.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  using namespace mfdc;
  fuzz::Refusable("scenario.json", fuzz::AsText(data, size), [&] {
    nlohmann::json j = ParseJson(fuzz::AsText(data, size), "scenario.json");
    if (j.is_object() && j.contains("population") && j["population"].is_object() && j["population"].contains("count") &&
        j["population"]["count"].is_number_integer() && j["population"]["count"].get<double>() > 64) {
      j["population"]["count"] = std::max<double>(j["population"]["count"].get<double>(), Scenario::kExpandedPopulation + 1);
      if (j["population"]["count"].get<double>() > 2147483647) j["population"]["count"] = 2147483647;
    }
    const Scenario sc = Scenario::FromJson(j, "scenario.json");
    const std::string text = sc.ToJson().dump();
    const Scenario again = Scenario::FromJson(ParseJson(text, "again.json"), "again.json");
    if (again.NumAgents() != sc.NumAgents() || again.agents.size() != sc.agents.size() || again.ToJson().dump() != text) {
      std::fprintf(stderr, "a scenario does not read back as written:\n%s\n", text.c_str());
      std::abort();
    }
    if (sc.population && sc.agents.empty()) {
      fuzz::Refusable("population agent", text, [&] {
        for (const Eigen::Index i : {Eigen::Index{0}, sc.population->count - 1}) {
          const ScenarioAgent a = sc.population->Agent(i, sc.state_names, sc.input_names);
          if (!a.dynamics.A.allFinite() || !a.x0.allFinite()) std::abort();
        }
      });
    }
  });
  return 0;
}
