#include "cli/control_request.h"

#include "core/enum_names.h"
#include "core/error.h"

namespace mfdc::cli {

NetworkSimulationOptions SimulationOf(const ControlRequest& r) {
  NetworkSimulationOptions s;
  s.t_end = r.t_end;
  s.step = r.step;
  s.integrator = ParseEnum<Integrator>(r.integrator, "--integrator");
  s.rtol = r.rtol;
  s.atol = r.atol;
  s.max_step = r.max_step;
  std::string error;
  if (!s.IsValid(&error)) throw InputError(error);
  return s;
}

}  // namespace mfdc::cli
