#pragma once
// The data of one identification: uniformly sampled states and inputs with their names, as the
// regression (solvers/sindy.h) and the output-error refinement (solvers/trajectory_refinement.h)
// both take it.

#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

namespace mfdc {

struct IdentificationData {
  std::string source;  // for messages (a file name)
  double h = 0;
  Eigen::MatrixXd X;   // m x n
  Eigen::MatrixXd U;   // m x k
  std::vector<std::string> states, inputs;
  /// First sample of each stretch after the first, increasing: a new log, or the samples after a
  /// gap (solvers/experiment_logs.h). The pipeline cuts the data there as at an input jump.
  std::vector<Eigen::Index> stretch_starts = {};

  /// The stretches as sample ranges [begin, end), in order: [0, m) alone without stretch_starts.
  std::vector<std::pair<Eigen::Index, Eigen::Index>> Stretches() const {
    std::vector<std::pair<Eigen::Index, Eigen::Index>> ranges;
    Eigen::Index begin = 0;
    for (const Eigen::Index start : stretch_starts) {
      ranges.emplace_back(begin, start);
      begin = start;
    }
    ranges.emplace_back(begin, X.rows());
    return ranges;
  }
};

}  // namespace mfdc
