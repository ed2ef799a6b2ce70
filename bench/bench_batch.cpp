// Batch identification from memory, the work of `mfdc batch` without the files: paper-size agents
// (500,001 samples, the paper's 25 s identification window at h = 5e-5, library eq. (23), SG 11 +
// central differences + STLSQ) identified in parallel over agents by a dynamically scheduled
// parallel_for, each agent serially inside. The three agents of data/paper/scenario.json are
// simulated once and identified in turn, so memory stays at three logs plus one working set per
// thread. Arg: the thread count. One iteration identifies kAgentsPerIteration agents;
// items_per_second is agents per second.
#include <benchmark/benchmark.h>

#include <cmath>
#include <string>
#include <vector>

#include "core/parallel_for.h"
#include "core/scenario.h"
#include "solvers/sindy.h"

namespace {

constexpr std::int64_t kAgentsPerIteration = 24;

const std::vector<mfdc::IdentificationData>& PaperAgents() {
  static const std::vector<mfdc::IdentificationData> agents = [] {
    const mfdc::Scenario sc = mfdc::Scenario::Load(std::string(MFDC_DATA_DIR) + "/paper/scenario.json");
    const Eigen::Index m = std::llround(sc.identification_t_end / sc.sample_time) + 1;
    std::vector<mfdc::IdentificationData> out;
    for (int a = 0; a < static_cast<int>(sc.agents.size()); ++a) {
      const auto& agent = sc.agents[static_cast<size_t>(a)];
      const Eigen::MatrixXd log = mfdc::SimulateAgent(sc, a, m);
      const Eigen::Index n = agent.dynamics.num_states(), k = agent.dynamics.num_inputs();
      out.push_back({agent.name, sc.sample_time, log.block(0, 1, m, n), log.block(0, 1 + n, m, k), agent.states, agent.inputs});
    }
    return out;
  }();
  return agents;
}

void BM_BatchIdentify(benchmark::State& state) {
  const auto& agents = PaperAgents();
  const auto num_agents = static_cast<std::int64_t>(agents.size());
  const int saved_threads = mfdc::ThreadCount();
  mfdc::SetThreadCount(static_cast<int>(state.range(0)));
  const mfdc::IdentifyOptions options;
  std::vector<std::string> errors(static_cast<size_t>(kAgentsPerIteration));
  for (auto _ : state) {
    mfdc::parallel_for(0, kAgentsPerIteration, [&](std::int64_t i) {
      try {
        mfdc::SparseModel model;
        mfdc::IdentifySummary summary;
        if (!mfdc::Identify(options, agents[static_cast<size_t>(i % num_agents)], &model, &summary)) {
          errors[static_cast<size_t>(i)] = summary.message;
        }
        benchmark::DoNotOptimize(model);
      } catch (const std::exception& e) {
        errors[static_cast<size_t>(i)] = e.what();
      }
    }, /*dynamic=*/true);
    for (const auto& e : errors) {
      if (!e.empty()) {
        state.SkipWithError(e.c_str());
        break;
      }
    }
  }
  mfdc::SetThreadCount(saved_threads);
  state.SetItemsProcessed(state.iterations() * kAgentsPerIteration);
  state.SetLabel(std::to_string(kAgentsPerIteration) + " agents of " + std::to_string(agents.front().X.rows()) + " samples");
}
BENCHMARK(BM_BatchIdentify)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
