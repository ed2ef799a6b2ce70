#include "cli/option_names.h"

#include <array>
#include <cctype>
#include <utility>

namespace mfdc::cli {
namespace {

struct FieldFlag {
  std::string_view field, flag;
};

// Every field a flag sets and a layer's message can name. Fields with the same flag in several
// commands (the Savitzky-Golay window of identify and network-identify) are listed once per struct.
constexpr std::array kFieldFlags = {
    // identify (solvers/sindy.h and the options it holds)
    FieldFlag{"IdentifyOptions::sg_window", "--sg-window"},
    FieldFlag{"IdentifyOptions::sg_order", "--sg-order"},
    FieldFlag{"IdentifyOptions::derivative", "--derivative"},
    FieldFlag{"IdentifyOptions::formulation", "--formulation"},
    FieldFlag{"IdentifyOptions::optimizer", "--optimizer"},
    FieldFlag{"IdentifyOptions::alpha_path", "--alpha-path"},
    FieldFlag{"IdentifyOptions::target", "--target"},
    FieldFlag{"IdentifyOptions::refine", "--refine trajectory"},
    FieldFlag{"IdentifyOptions::use_ensemble", "--ensemble"},
    FieldFlag{"StlsqOptions::threshold", "--threshold"},
    FieldFlag{"StlsqOptions::max_sweeps", "--max-sweeps"},
    FieldFlag{"StlsqOptions::ridge", "--ridge"},
    FieldFlag{"StlsqOptions::backend", "--backend"},
    FieldFlag{"PenalizedOptions::alpha", "--alpha"},
    FieldFlag{"PenalizedOptions::l1_ratio", "--l1-ratio"},
    FieldFlag{"WeakFormOptions::window", "--weak-window"},
    FieldFlag{"WeakFormOptions::stride", "--weak-stride"},
    FieldFlag{"WeakFormOptions::test_order", "--weak-test-order"},
    FieldFlag{"EnsembleOptions::replicates", "--ensemble-replicates"},
    FieldFlag{"EnsembleOptions::blocks", "--ensemble-blocks"},
    FieldFlag{"EnsembleOptions::dropout", "--ensemble-dropout"},
    FieldFlag{"EnsembleOptions::inclusion_threshold", "--ensemble-inclusion"},
    FieldFlag{"TrajectoryRefinementOptions::segment_samples", "--refine-segment"},
    FieldFlag{"TrajectoryRefinementOptions::stride", "--refine-stride"},
    FieldFlag{"TrajectoryRefinementOptions::threshold", "--threshold"},
    // the logs (core/csv_log.h, core/csv_block_reader.h, solvers/streaming_identify.h)
    FieldFlag{"CsvReadOptions::time_column", "--time"},
    FieldFlag{"CsvReadOptions::time_step_tolerance", "--time-tolerance"},
    FieldFlag{"CsvBlockOptions::block_bytes", "--block-size"},
    FieldFlag{"LogSelection::states", "--states"},
    FieldFlag{"LogSelection::inputs", "--inputs"},
    // control, design and simulate (graphs/consensus_design.h, graphs/network_simulation.h, core/excitation.h)
    FieldFlag{"GainDesignOptions::coupling_factor", "--coupling-factor"},
    FieldFlag{"GainDesignOptions::given_gain", "--gain"},
    FieldFlag{"NetworkSimulationOptions::t_end", "--t-end"},
    FieldFlag{"NetworkSimulationOptions::step", "--step"},
    FieldFlag{"NetworkSimulationOptions::record_every", "--every"},
    FieldFlag{"NetworkSimulationOptions::rtol", "--rtol"},
    FieldFlag{"NetworkSimulationOptions::atol", "--atol"},
    FieldFlag{"NetworkSimulationOptions::max_step", "--max-step"},
    FieldFlag{"NetworkSimulationOptions::integrator", "--integrator"},
    FieldFlag{"MultisineExcitation::amplitude", "--excitation"},
    FieldFlag{"MultisineExcitation::components", "--excitation-components"},
    FieldFlag{"MultisineExcitation::min_frequency, max_frequency", "--excitation-band"},
    // network-identify (graphs/network_identification.h)
    FieldFlag{"NetworkIdentifyOptions::sg_window", "--sg-window"},
    FieldFlag{"NetworkIdentifyOptions::sg_order", "--sg-order"},
    FieldFlag{"NetworkIdentifyOptions::threshold", "--threshold"},
    FieldFlag{"NetworkIdentifyOptions::coupling_threshold", "--coupling-threshold"},
    FieldFlag{"NetworkIdentifyOptions::max_sweeps", "--max-sweeps"},
    FieldFlag{"NetworkIdentifyOptions::inner_coupling", "--coupling"},
    FieldFlag{"NetworkIdentifyOptions::shared", "--shared"},
    FieldFlag{"NetworkIdentifyOptions::candidates", "--candidates"},
};

bool IsWordCharacter(char c) { return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_'; }

// The table's entry whose field starts `text` as a whole word (the longest, should one field's
// name begin another's), or nullptr.
const FieldFlag* FieldAt(std::string_view text) {
  const FieldFlag* found = nullptr;
  for (const FieldFlag& entry : kFieldFlags) {
    if (text.substr(0, entry.field.size()) != entry.field) continue;
    if (entry.field.size() < text.size() && IsWordCharacter(text[entry.field.size()])) continue;
    if (found == nullptr || entry.field.size() > found->field.size()) found = &entry;
  }
  return found;
}

}  // namespace

std::string InCommandLineTerms(std::string_view message) {
  std::string out;
  out.reserve(message.size());
  std::size_t i = 0;
  while (i < message.size()) {
    // A field begins a word: at the start, or after a character that cannot end a C++ name.
    const FieldFlag* entry = i == 0 || !IsWordCharacter(message[i - 1]) ? FieldAt(message.substr(i)) : nullptr;
    if (entry == nullptr) {
      out += message[i++];
      continue;
    }
    out += entry->flag;
    i += entry->field.size();
    if (message.substr(i, 3) == " = ") i += 2;  // "--flag v", as it was typed
  }
  return out;
}

}  // namespace mfdc::cli
