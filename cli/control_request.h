#pragma once
// What `mfdc control` was asked to do: its options as given on the command line, parsed once
// (cli/cmd_control.cpp) and handed whole to the single-process run or, under mpirun with more
// than one rank, to the distributed one (cli/control_distributed.h).

#include <cstdint>
#include <string>
#include <vector>

#include "graphs/network_simulation.h"

namespace mfdc::cli {

/// The options of `mfdc control`, with the command line's defaults.
struct ControlRequest {
  // What is controlled, and how
  std::string scenario, models, gains, graph = "ring", protocol = "consensus", design = "riccati", gain;
  long leader = 0;
  double reference = 1.0, coupling_factor = 1.0, integral_weight = 0;
  bool feedforward = false, integral = false, common_gain = false;
  // The simulation
  std::string dynamics = "both", integrator = "rk4", trajectories = "auto";
  double t_end = 60, step = 1e-3, rtol = 1e-6, atol = 1e-9, max_step = 0;
  long every = 0;
  std::uint64_t seed = 1;
  bool step_given = false;  // --step given (rk4 then keeps it on an unstable loop)
  // External input and identification logs
  double excitation = 0, log_noise = 0;
  int excitation_components = 8;
  std::string excitation_band = "0.2,6", logs;
  std::uint64_t excitation_seed = 1, log_noise_seed = 1;
  // Under MPI
  std::string partition = "auto", halo = "projected";
  // Output
  std::string out;
  /// The options that choose a controller (--graph, --protocol, ...) given with --gains, which
  /// brings its own: each is refused.
  std::vector<std::string> controller_options_with_gains;
};

/// The request's simulation settings (--t-end, --step, --integrator, --rtol, --atol, --max-step),
/// checked: InputError naming the option.
NetworkSimulationOptions SimulationOf(const ControlRequest& request);

}  // namespace mfdc::cli
