#pragma once
// `mfdc control` over MPI ranks (mpirun -n P mfdc control ..., P > 1): the closed loop of a seeded
// population (core/scenario.h) under consensus, each rank simulating its block of agents
// (distributed/distributed_network.h). Rank 0 alone prints and writes DIR/metrics.json
// (the keys of the single-process run, where they make sense, plus "mpi" and "verify") and
// DIR/trajectories.csv in summary form (mean, min, max of each state over all agents).
//
// Supported: --dynamics true, --gain K1,K2,.. (one k x n gain, row-major) or --design riccati
// (lambda_2 on rank 0, each agent's gain on its owning rank; --common-gain, --coupling-factor),
// --protocol consensus or none, --integrator rk4, dp45 or taylor (--rtol, --atol, --max-step), undirected graphs,
// --partition contiguous, metis or auto, --halo projected or states. Anything else (explicit
// agents, learned dynamics, the LMI design, tracking, feedforward, integral action, excitation,
// logs, per-agent trajectories) is refused on every rank alike before any collective: one line on rank 0's
// stderr, exit code 1 on every rank.

#include "cli/control_request.h"

namespace mfdc::cli {

/// Runs the request on every rank (collective); returns the exit code (0 or 1, the same on every
/// rank). Errors are reported on rank 0's stderr, never thrown.
int RunDistributedControl(const ControlRequest& request);

}  // namespace mfdc::cli
