#pragma once
// A persistently exciting external input for closed-loop identification: a seeded multisine per
// agent and input, added to the protocol's input so that the logged closed loop carries
// information about every agent and every link.
//
// Agent i, input r (C = components):
//   e_ir(t) = amplitude sqrt(2 / C) sum_{c < C} sin(w_irc t + phi_irc),
// w_irc log-uniform in [min_frequency, max_frequency] (rad/s) and phi_irc uniform in [0, 2 pi),
// both drawn by counter-based hashing (core/counter_random.h) of (seed, i, r, c): any agent's
// signal is a pure function of (seed, i, r), the same in any order, on any thread count, on any
// machine. With distinct frequencies each sine contributes 1/2 to the mean square, so the RMS of
// e_ir over a long window is `amplitude`.

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace mfdc {

struct MultisineExcitation {
  /// RMS of each input's signal. Default 0: no excitation.
  double amplitude = 0;
  /// Sines per agent and input. Default 8.
  int components = 8;
  /// The frequency band [rad/s]. Default 0.2 .. 6 (the paper's oscillators turn at 2 rad/s).
  double min_frequency = 0.2, max_frequency = 6;
  /// Seed of the frequencies and phases. Default 1.
  std::uint64_t seed = 1;

  bool enabled() const { return amplitude > 0; }
  bool IsValid(std::string* error) const;

  /// w_irc [rad/s] and phi_irc [rad] of component c of agent i's input r.
  double Frequency(Eigen::Index agent, int input, int component) const;
  double Phase(Eigen::Index agent, int input, int component) const;
  /// e_ir(t).
  double Value(Eigen::Index agent, int input, double t) const;
};

/// The frequencies and phases of num_agents agents with num_inputs inputs each, precomputed
/// (N k C pairs, filled in parallel) so that a simulator's inner loop evaluates e_i(t) with C
/// sines per input and no hashing. Values equal MultisineExcitation::Value to rounding.
class MultisineTable {
 public:
  MultisineTable(const MultisineExcitation& excitation, Eigen::Index num_agents, int num_inputs);

  /// e_i(t) of agent i: num_inputs() values into `out`.
  void Values(Eigen::Index agent, double t, double* out) const {
    const double* p = table_.data() + agent * k_ * 2 * C_;
    for (int r = 0; r < k_; ++r, p += 2 * C_) {
      double v = 0;
      for (int c = 0; c < C_; ++c) v += std::sin(p[2 * c] * t + p[2 * c + 1]);
      out[r] = scale_ * v;
    }
  }

  Eigen::Index num_agents() const { return N_; }
  int num_inputs() const { return k_; }

 private:
  Eigen::Index N_;
  int k_, C_;
  double scale_;                // amplitude sqrt(2 / C)
  std::vector<double> table_;  // agent-major, then input, then (w, phi) per component
};

}  // namespace mfdc
