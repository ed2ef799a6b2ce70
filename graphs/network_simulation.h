#pragma once
// Closed-loop simulation of a whole network under the protocols of consensus_design.h: every
// agent's own (true or learned, possibly nonlinear) dynamics dx_i/dt = f_i(x_i, u_i), with u_i
// from its neighbours' states through the graph's sparse adjacency (no dense N x N anywhere),
// integrated as one system by fixed-step RK4, adaptive Dormand-Prince 5(4) or, for linear agents
// without an external input, the adaptive Taylor series of core/taylor_integrator.h
// (linear_network.h states them). Linear agents take the compact LinearNetwork path; both paths
// share RK4 and Dormand-Prince.
//
// An optional external excitation (core/excitation.h) is added to every agent's input:
// dx_i/dt = f_i(x_i, u_i + e_i(t)), for linear agents A_i x_i + B_i (u_i + e_i(t)). The stage
// times reach the right-hand side (rk4: t, t + h/2, t + h/2, t + h; dp45: t + c_s h with
// c = 0, 1/5, 3/10, 4/5, 8/9, 1, 1), and an unexcited run does no per-agent work for it.

#include <Eigen/Core>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "core/dormand_prince.h"
#include "core/excitation.h"
#include "core/taylor_integrator.h"
#include "graphs/consensus_design.h"
#include "graphs/graph.h"
#include "graphs/linear_network.h"

namespace mfdc {

/// dx/dt = f(x, u) of one agent, on raw pointers (n states, k inputs).
using AgentRhs = std::function<void(const double* x, const double* u, double* dx)>;

struct NetworkSimulationOptions {
  double t_end = 60;              // seconds
  Integrator integrator = Integrator::kRk4;  // rk4 | dp45 | taylor (graphs/linear_network.h)
  double step = 1e-3;             // rk4: the step
  double rtol = 1e-6, atol = 1e-9;  // dp45, taylor: relative and absolute error tolerances
  double max_step = 0;            // dp45, taylor: the longest step (0: no bound); a finer record
                                  // (and for taylor a closer control effort)
  Eigen::Index record_every = 1;  // record every k-th (accepted) step (trajectories and disagreement)
  bool record_states = true;      // record every agent's states and inputs, else summary statistics only
  double divergence_bound = 1e8;  // |x| above this (or non-finite) stops the run as diverged
  bool IsValid(std::string* error) const;
};

/// The fused drivers' settings (core/dormand_prince.h, core/taylor_integrator.h) from these
/// options, for a system of `global_size` values over all processes (max_step 0: no bound); the
/// Taylor step from `norm_bound` >= ||A_cl||_inf. TaylorSettingsFor throws InputError when they
/// are invalid.
Dp45Settings Dp45SettingsFor(const NetworkSimulationOptions& o, double global_size);
TaylorSettings TaylorSettingsFor(const NetworkSimulationOptions& o, double global_size, double norm_bound);

struct NetworkTrajectory {
  Eigen::VectorXd t;  // recorded times
  Eigen::MatrixXd x;  // recorded samples x (N n), agent i's states in columns i n .. i n + n - 1
  Eigen::MatrixXd u;  // recorded samples x (N k)  (both empty unless record_states): the protocol's
                      // input u_i, without the excitation
  Eigen::MatrixXd summary;  // recorded samples x 3n: mean, min and max over agents of each state
  Eigen::VectorXd disagreement;  // consensus: ||eta(t)||_2, eta_i = x_i - sum_j r_j x_j (eqs.
                                 // 16-17); tracking: sqrt(sum_i |C x_i - x_0|^2)
  double control_effort = 0;  // integral of sum_i |u_i|^2 dt (the protocol's inputs): by the
                              // method's weights for dp45 and stage-form RK4, by the trapezoid
                              // rule over the steps for Horner RK4 and taylor (one evaluation
                              // more at the end, counted in evaluations); over the steps taken
                              // when a run diverges
  // Where the effort takes the trapezoid rule (Horner RK4, taylor): its error estimated from the
  // same step ends, |T_2h - T_h| / 3 over pairs of steps (core/trapezoid_error.h). NaN where the
  // method integrates it (dp45, stage-form RK4), for a run of one step and for one that stops
  // early.
  double control_effort_error = std::numeric_limits<double>::quiet_NaN();
  Eigen::Index steps = 0, rejected_steps = 0, evaluations = 0;  // evaluations: right-hand sides of the whole network
  bool diverged = false;
  std::string message;
};

/// The network's agents and protocol, everything SimulateNetwork needs.
struct NetworkSystem {
  const Graph* graph = nullptr;
  Eigen::VectorXd pinning;  // a_0 (tracking), else zeros
  Eigen::VectorXd r;        // left eigenvector of L for eta (sum 1)
  int n = 0, k = 0;
  std::vector<AgentRhs> f;  // per agent (unused when `linear` is set)
  const LinearNetwork* linear = nullptr;  // linear agents: the compact closed loop, else null
  GainDesign design;
  ProtocolOptions protocol;
  std::vector<int> controlled;                  // the controlled variables C
  std::vector<Eigen::VectorXd> x_star, u_star;  // feedforward steady states (empty when off)
  /// External input added to every agent's input, u_i + e_i(t) (default amplitude 0: none).
  /// Its frequencies and phases are drawn once per SimulateNetwork call (N k C pairs).
  MultisineExcitation excitation;
};

/// x0: the agents' initial states, agent after agent (N n).
NetworkTrajectory SimulateNetwork(const NetworkSimulationOptions& options, const NetworkSystem& system,
                                  const Eigen::Ref<const Eigen::VectorXd>& x0);
NetworkTrajectory SimulateNetwork(const NetworkSimulationOptions& options,
                                  const NetworkSystem& system,
                                  const std::vector<Eigen::VectorXd>& x0);

/// Summary figures of a trajectory.
struct TrajectoryMetrics {
  double disagreement_ratio = 0;  // final / initial disagreement
  double decay_rate_fit = 0;      // -slope of log ||eta|| over the second half (least squares)
  double settling_time =
      0;  // first time after which ||eta|| stays below 2 % of its start (inf if never)
  double tracking_error = 0;  // max_i |C x_i - x_0| at the end (tracking)
  double offset = 0;  // max_i |mean of C x_i - x_0| over the last 10 % (steady offset, tracking)
};
TrajectoryMetrics ComputeMetrics(const NetworkTrajectory& trajectory, const NetworkSystem& system);

}  // namespace mfdc
