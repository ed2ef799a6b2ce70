#include "cli/help_groups.h"

#include <map>
#include <string>

namespace mfdc::cli {

namespace {

// "--name" for every command, or "command --name" for one command, to its heading.
const std::map<std::string, std::string>& GroupTable() {
  static const std::map<std::string, std::string> table = [] {
    std::map<std::string, std::string> t;
    auto put = [&t](const char* group, std::initializer_list<const char*> names) {
      for (const char* name : names) t[name] = group;
    };
    put("Input", {"--scenario", "--models", "--time", "--states", "--inputs", "--t-end", "--time-tolerance", "--no-split",
                  "--glob", "--table", "--noise", "--x0", "--input", "--input-const", "network-identify --logs", "--truth",
                  "control --gains"});
    put("Population", {"scenario --agents", "scenario --spread", "scenario --seed", "--base"});
    put("Library", {"--library", "--target", "--candidates", "--shared", "--coupling"});
    put("Smoothing and derivatives", {"--sg-window", "--sg-order", "--derivative"});
    put("Formulation", {"--formulation", "--weak-window", "--weak-stride", "--weak-test-order", "--input-hold"});
    put("Optimizer", {"--threshold", "--normalize-columns", "--max-sweeps", "--ridge", "--optimizer", "--alpha", "--l1-ratio",
                      "--alpha-path", "--ensemble", "--ensemble-replicates", "--ensemble-blocks", "--ensemble-dropout",
                      "--ensemble-inclusion", "--ensemble-seed", "--backend", "--coupling-threshold", "--solver",
                      "--symmetric"});
    put("Refinement", {"--refine", "--refine-segment", "--refine-stride", "--refine-no-prune"});
    put("Design", {"--protocol", "--design", "--gain", "--coupling-factor", "--common-gain", "--leader", "--reference",
                   "--feedforward", "--integral", "--integral-weight", "--confidence"});
    put("Graph", {"--graph", "control --seed", "design --seed"});
    put("Simulation", {"--dynamics", "control --t-end", "predict --t-end", "--integrator", "--step", "--rtol", "--atol",
                       "--max-step", "--substeps", "--t-control"});
    put("Excitation and logs", {"--excitation", "--excitation-seed", "--excitation-components", "--excitation-band",
                                "control --logs", "--log-noise", "--log-noise-seed"});
    put("Output", {"--out", "--plot", "--trajectories", "--every", "--force", "--no-logs"});
    put("Parallel and memory", {"--jobs", "--stream", "--memory-budget", "--block-size"});
    return t;
  }();
  return table;
}

}  // namespace

void GroupOptionsByPurpose(CLI::App& app) {
  const auto& table = GroupTable();
  for (CLI::App* sub : app.get_subcommands({})) {
    for (CLI::Option* option : sub->get_options()) {
      if (option->get_group() != "Options" || option->get_lnames().empty()) continue;  // placed already, or positional
      const std::string name = "--" + option->get_lnames()[0];
      if (name == "--help") continue;
      auto it = table.find(sub->get_name() + " " + name);
      if (it == table.end()) it = table.find(name);
      option->group(it == table.end() ? "Other" : it->second);
    }
  }
}

}  // namespace mfdc::cli
