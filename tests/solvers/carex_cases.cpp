#include "tests/solvers/carex_cases.h"

#include <Eigen/LU>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace mfdc::test {
namespace {

using Eigen::MatrixXd;

MatrixXd Rows(int rows, int cols, std::initializer_list<double> values) {
  if (static_cast<int>(values.size()) != rows * cols) throw std::runtime_error("carex: wrong number of values");
  MatrixXd M(rows, cols);
  auto it = values.begin();
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) M(i, j) = *it++;
  return M;
}

MatrixXd Scalar(double v) { return MatrixXd::Constant(1, 1, v); }

// Reads the four matrices of tests/data/carex/carexNN.txt.
void ReadDataFile(int number, CarexCase* c) {
  const std::string path = std::string(MFDC_TEST_DATA_DIR) + "/carex/carex" + (number < 10 ? "0" : "") +
                           std::to_string(number) + ".txt";
  std::ifstream in(path);
  if (!in) throw std::runtime_error("carex: cannot open " + path);
  std::string line;
  MatrixXd* target = nullptr;
  long remaining = 0;
  int line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    if (remaining == 0) {
      std::string name;
      long rows = 0, cols = 0;
      fields >> name >> rows >> cols >> remaining;
      target = name == "A" ? &c->A : name == "B" ? &c->B : name == "Q" ? &c->Q : name == "R" ? &c->R : nullptr;
      if (!fields || target == nullptr || rows <= 0 || cols <= 0) {
        throw std::runtime_error(path + ":" + std::to_string(line_number) + ": expected 'NAME rows cols nonzeros'");
      }
      *target = MatrixXd::Zero(rows, cols);
      continue;
    }
    long i = -1, j = -1;
    double v = 0;
    fields >> i >> j >> v;
    if (!fields || i < 0 || j < 0 || i >= target->rows() || j >= target->cols()) {
      throw std::runtime_error(path + ":" + std::to_string(line_number) + ": expected 'row col value' in range");
    }
    (*target)(i, j) = v;
    --remaining;
  }
  if (remaining != 0 || c->A.size() == 0 || c->B.size() == 0 || c->Q.size() == 0 || c->R.size() == 0) {
    throw std::runtime_error(path + ": truncated");
  }
}

}  // namespace

CarexCase LoadCarexCase(int number) {
  CarexCase c;
  c.number = number;
  // scipy_decimals: the per-case tolerance of scipy's TestSolveContinuousAre (0 = known failure there).
  static constexpr int kScipyDecimals[21] = {0, 14, 12, 13, 14, 11, 6, 0, 5, 7, 14, 14, 0, 9, 14, 13, 14, 0, 12, 0, 0};
  if (number < 1 || number > 20) throw std::runtime_error("carex: no example " + std::to_string(number));
  c.scipy_decimals = kScipyDecimals[number];
  switch (number) {
    case 1:  // 1.1: double integrator
      c.A = Rows(2, 2, {0, 1, 0, 0});
      c.B = Rows(2, 1, {0, 1});
      c.Q = Rows(2, 2, {1, 0, 0, 2});
      c.R = Scalar(1);
      break;
    case 2:  // 1.2: unstable, B not controlling the stable mode well
      c.A = Rows(2, 2, {4, 3, -4.5, -3.5});
      c.B = Rows(2, 1, {1, -1});
      c.Q = Rows(2, 2, {9, 6, 6, 4});
      c.R = Scalar(1);
      break;
    case 3:  // 1.3: VTOL helicopter
      c.A = Rows(4, 4, {0, 1, 0, 0, 0, -1.89, 0.39, -5.53, 0, -0.034, -2.98, 2.43, 0.034, -0.0011, -0.99, -0.21});
      c.B = Rows(4, 2, {0, 0, 0.36, -1.6, -0.95, -0.032, 0.03, 0});
      c.Q = Rows(4, 4, {2.313, 2.727, 0.688, 0.023, 2.727, 4.271, 1.148, 0.323, 0.688, 1.148, 0.313, 0.102, 0.023,
                        0.323, 0.102, 0.083});
      c.R = MatrixXd::Identity(2, 2);
      break;
    case 4: {  // 1.4: binary distillation column
      c.A = Rows(8, 8, {-0.991, 0.529, 0, 0, 0, 0, 0, 0,       0.522, -1.051, 0.596, 0, 0, 0, 0, 0,
                        0, 0.522, -1.118, 0.596, 0, 0, 0, 0,       0, 0, 0.522, -1.548, 0.718, 0, 0, 0,
                        0, 0, 0, 0.922, -1.64, 0.799, 0, 0,        0, 0, 0, 0, 0.922, -1.721, 0.901, 0,
                        0, 0, 0, 0, 0, 0.922, -1.823, 1.021,       0, 0, 0, 0, 0, 0, 0.922, -1.943});
      c.B = 0.001 * Rows(2, 8, {3.84, 4.00, 37.60, 3.08, 2.36, 2.88, 3.08, 3.00, -2.88, -3.04, -2.80, -2.32, -3.32,
                                -3.82, -4.12, -3.96})
                        .transpose();
      c.Q = Rows(8, 8, {1.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.1, 0.0, 1.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0,
                        0.0, 0.0, 1.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0,
                        0.5, 0.1, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.1, 0.0, 0.0,
                        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1});
      c.R = MatrixXd::Identity(2, 2);
      break;
    }
    case 5:  // 1.5: tubular ammonia reactor
      c.A = Rows(9, 9, {-4.019, 5.120, 0., 0., -2.082, 0., 0., 0., 0.870,  -0.346, 0.986, 0., 0., -2.340, 0., 0., 0.,
                        0.970,  -7.909, 15.407, -4.069, 0., -6.450, 0., 0., 0., 2.680,  -21.816, 35.606, -0.339,
                        -3.870, -17.800, 0., 0., 0., 7.390,  -60.196, 98.188, -7.907, 0.340, -53.008, 0., 0., 0.,
                        20.400, 0, 0, 0, 0, 94.000, -147.200, 0., 53.200, 0.,  0, 0, 0, 0, 0, 94.000, -147.200, 0,
                        0,  0, 0, 0, 0, 0, 12.800, 0.000, -31.600, 0,  0, 0, 0, 0, 12.800, 0.000, 0.000, 18.800,
                        -31.600});
      c.B = Rows(9, 3, {0.010, -0.011, -0.151, 0.003, -0.021, 0, 0.009, -0.059, 0, 0.024, -0.162, 0, 0.068, -0.445,
                        0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0});
      c.Q = MatrixXd::Identity(9, 9);
      c.R = MatrixXd::Identity(3, 3);
      break;
    case 7:  // 2.1: eps = 1e-6, B nearly zero
      c.A = Rows(2, 2, {1, 0, 0, -2});
      c.B = Rows(2, 1, {1e-6, 0});
      c.Q = MatrixXd::Ones(2, 2);
      c.R = Scalar(1);
      break;
    case 8:  // 2.2: eps = 1e-6, R nearly singular
      c.A = Rows(2, 2, {-0.1, 0, 0, -0.02});
      c.B = Rows(2, 2, {0.100, 0.000, 0.001, 0.010});
      c.Q = Rows(2, 2, {100, 1000, 1000, 10000});
      c.R = Rows(2, 2, {1 + 1e-6, 1, 1, 1});
      c.scipy_relative_residual = 1.9e-13;
      break;
    case 9:  // 2.3: eps = 1e6, A far from normal
      c.A = Rows(2, 2, {0, 1e6, 0, 0});
      c.B = Rows(2, 1, {0, 1});
      c.Q = MatrixXd::Identity(2, 2);
      c.R = Scalar(1);
      break;
    case 10:  // 2.4: eps = 1e-7, nearly coinciding unstable eigenvalues
      c.A = Rows(2, 2, {1.0000001, 1, 1, 1.0000001});
      c.B = MatrixXd::Identity(2, 2);
      c.Q = MatrixXd::Identity(2, 2);
      c.R = MatrixXd::Identity(2, 2);
      break;
    case 11:  // 2.5: indefinite Q, Hamiltonian eigenvalues on the imaginary axis
      c.A = Rows(2, 2, {3, 1, 4, 2});
      c.B = Rows(2, 1, {1, 1});
      c.Q = Rows(2, 2, {-11, -5, -5, -2});
      c.R = Scalar(1);
      break;
    case 12: {  // 2.6: eps = 1e6, badly scaled
      c.A = Rows(3, 3, {7000000., 2000000., -0., 2000000., 6000000., -2000000., 0., -2000000., 5000000.}) / 3;
      c.B = MatrixXd::Identity(3, 3);
      const MatrixXd V = Rows(3, 3, {1, -2, -2, -2, 1, -2, -2, -2, 1});
      c.Q = V * Eigen::Vector3d(1e-6, 1, 1e6).asDiagonal() * V / 9;
      c.R = 1e6 * MatrixXd::Identity(3, 3);
      break;
    }
    case 13:  // 2.7: eps = 1e6, stiff
      c.A = Rows(4, 4, {0, 0.4, 0, 0, 0, 0, 0.345, 0, 0, -0.524e6, -0.465e6, 0.262e6, 0, 0, 0, -1e6});
      c.B = Rows(4, 1, {0, 0, 0, 1e6});
      c.Q = Eigen::Vector4d(1, 0, 1, 0).asDiagonal();
      c.R = Scalar(1);
      c.scipy_relative_residual = 2.3e-11;
      break;
    case 14:  // 2.8: eps = 1e-6, eigenvalues of A close to the imaginary axis
      c.A = Rows(4, 4, {-1e-6, 1, 0, 0, -1, -1e-6, 0, 0, 0, 0, 1e-6, 1, 0, 0, -1, 1e-6});
      c.B = MatrixXd::Ones(4, 1);
      c.Q = MatrixXd::Ones(4, 4);
      c.R = Scalar(1);
      break;
    case 16: {  // 3.1 (n = 64): periodic second-difference operator
      const int n = 64;
      c.A = -2.0 * MatrixXd::Identity(n, n);
      for (int i = 0; i + 1 < n; ++i) c.A(i, i + 1) = c.A(i + 1, i) = 1;
      c.A(0, n - 1) = c.A(n - 1, 0) = 1;
      c.B = c.Q = c.R = MatrixXd::Identity(n, n);
      break;
    }
    case 17: {  // 3.2 (n = 21): chain of integrators observed at one end, driven at the other
      const int n = 21;
      c.A = MatrixXd::Zero(n, n);
      for (int i = 0; i + 1 < n; ++i) c.A(i, i + 1) = 1;
      c.B = MatrixXd::Zero(n, 1);
      c.B(n - 1, 0) = 1;
      c.Q = MatrixXd::Zero(n, n);
      c.Q(0, 0) = 1;
      c.R = Scalar(1);
      break;
    }
    default:  // 6, 15, 18, 19, 20: fixed matrices
      ReadDataFile(number, &c);
      if (number == 6) c.scipy_relative_residual = 3.5e-13;
      break;
  }
  return c;
}

namespace {

MatrixXd ResidualMatrix(const CarexCase& c, const MatrixXd& X) {
  const MatrixXd XB = X * c.B;
  MatrixXd residual = X * c.A + c.A.transpose() * X + c.Q;
  residual -= XB * c.R.partialPivLu().solve(XB.transpose());
  return residual;
}

}  // namespace

double CarexResidual(const CarexCase& c, const MatrixXd& X) { return ResidualMatrix(c, X).cwiseAbs().maxCoeff(); }

double CarexRelativeResidual(const CarexCase& c, const MatrixXd& X) { return ResidualMatrix(c, X).norm() / X.norm(); }

}  // namespace mfdc::test
