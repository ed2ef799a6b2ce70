#pragma once
// Where a logged input jumps. A piecewise-constant input makes dx/dt jump at the switching
// sample, so any derivative stencil (and smoothing window) that straddles a jump sees a kink and
// returns a value that belongs to neither side. Identification therefore treats the log as
// separate smooth segments between jumps.

#include <Eigen/Core>
#include <vector>

namespace mfdc {

/// Indices j (1 <= j < m) such that some input is discontinuous between samples j-1 and j: its
/// increment |u[j] - u[j-1]| exceeds `ratio` times the largest of the (up to four) neighbouring
/// increments and an absolute floor of 1e-12 (1 + max |u|). A smooth input (a sampled sinusoid)
/// has no jumps; a held random input has one at every switch. U is m x k.
std::vector<Eigen::Index> FindInputJumps(const Eigen::Ref<const Eigen::MatrixXd>& U, double ratio = 20.0);

/// FindInputJumps' absolute floor for an input whose largest magnitude over the data is max_abs.
inline double InputJumpFloor(double max_abs) { return 1e-12 * (1.0 + max_abs); }

/// FindInputJumps on data that arrives a block of samples at a time (and need not be held): the
/// decision at j needs the increments up to j + 2, so it is made once sample j + 2 has arrived,
/// or at the end of the data. The floor uses max |u| over the whole data, so it is given up front
/// (a first pass over a log finds it). The same jumps as FindInputJumps on the concatenated
/// blocks, whatever the blocks.
class InputJumpDetector {
 public:
  /// floors (k): InputJumpFloor of each input's max |u|; ratio > 1.
  InputJumpDetector(Eigen::VectorXd floors, double ratio);
  /// Appends the next samples (rows x k) and appends the jumps now decided to *jumps, in
  /// increasing order.
  void Append(const Eigen::Ref<const Eigen::MatrixXd>& U, std::vector<Eigen::Index>* jumps);
  /// Ends the data: decides the last samples.
  void Finish(std::vector<Eigen::Index>* jumps);
  /// Every j < decided() has been decided (and a jump there reported).
  Eigen::Index decided() const { return decided_; }
  Eigen::Index samples() const { return samples_; }

 private:
  void Decide(Eigen::Index until, std::vector<Eigen::Index>* jumps);

  Eigen::VectorXd floors_;
  double ratio_;
  Eigen::MatrixXd window_;     // samples [window_begin_, samples_): the history a decision needs
  Eigen::Index window_begin_ = 0;
  Eigen::Index samples_ = 0;
  Eigen::Index decided_ = 1;   // sample 0 never starts a jump
  bool finished_ = false;
};

}  // namespace mfdc
