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

}  // namespace mfdc
