#pragma once
// The data of one identification: uniformly sampled states and inputs with their names, as the
// regression (solvers/sindy.h) and the output-error refinement (solvers/trajectory_refinement.h)
// both take it.

#include <Eigen/Core>
#include <string>
#include <vector>

namespace mfdc {

struct IdentificationData {
  std::string source;  // for messages (a file name)
  double h = 0;
  Eigen::MatrixXd X;   // m x n
  Eigen::MatrixXd U;   // m x k
  std::vector<std::string> states, inputs;
};

}  // namespace mfdc
