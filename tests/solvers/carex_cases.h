#pragma once
// The CAREX collection of continuous-time algebraic Riccati equations,
//
//     A^T X + X A - X B R^-1 B^T X + Q = 0,
//
// P. Benner, A. J. Laub, V. Mehrmann, "A collection of benchmark examples for the numerical solution
// of algebraic Riccati equations I: continuous-time case", TU Chemnitz-Zwickau, SPC 95_22, 1995:
// its 20 examples at their default parameters. Examples 6, 15, 18, 19 and 20 are read from
// tests/data/carex/carexNN.txt (sparse triplets); the others are built here from their definitions.

#include <Eigen/Core>
#include <string>
#include <vector>

namespace mfdc::test {

struct CarexCase {
  int number = 0;  // 1..20 as in the collection
  Eigen::MatrixXd A, B, Q, R;
  /// scipy's test_solvers.py asserts max |residual| < 1.5 * 10^-scipy_decimals for this case; 0 when
  /// scipy marks the case as a known failure.
  int scipy_decimals = 0;
  /// scipy's relative residual ||Res||_F / ||X||_F where it was measured (examples 6, 8, 13: 3.5e-13,
  /// 1.9e-13, 2.3e-11); 0 otherwise.
  double scipy_relative_residual = 0;
};

/// CAREX example `number` (1..20). Throws std::runtime_error on a missing or malformed data file.
CarexCase LoadCarexCase(int number);

/// max |A^T X + X A - X B R^-1 B^T X + Q| with R^-1 applied by an LU solve (as LAPACK gesv), the measure
/// scipy's test applies.
double CarexResidual(const CarexCase& c, const Eigen::MatrixXd& X);

/// ||A^T X + X A - X B R^-1 B^T X + Q||_F / ||X||_F, R^-1 as in CarexResidual.
double CarexRelativeResidual(const CarexCase& c, const Eigen::MatrixXd& X);

}  // namespace mfdc::test
