#include "solvers/penalized_regression.h"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <algorithm>
#include <cassert>
#include <cfloat>
#include <cmath>
#include <limits>
#include <memory>

#include "core/error.h"
#include "solvers/coordinate_descent.h"
#include "solvers/least_squares.h"

namespace mfdc {

bool PenalizedOptions::IsValid(std::string* error) const {
  if (!(std::isfinite(alpha) && alpha >= 0)) return Refuse(error, fmt::format("PenalizedOptions::alpha = {}: expected >= 0", alpha));
  if (!(l1_ratio >= 0 && l1_ratio <= 1)) return Refuse(error, fmt::format("PenalizedOptions::l1_ratio = {}: expected a number in [0, 1]", l1_ratio));
  if (!(std::isfinite(adaptive_gamma) && adaptive_gamma > 0)) {
    return Refuse(error, fmt::format("PenalizedOptions::adaptive_gamma = {}: expected > 0", adaptive_gamma));
  }
  if (!(std::isfinite(adaptive_ridge) && adaptive_ridge >= 0)) {
    return Refuse(error, fmt::format("PenalizedOptions::adaptive_ridge = {}: expected >= 0", adaptive_ridge));
  }
  if (!(std::isfinite(tolerance) && tolerance > 0)) return Refuse(error, fmt::format("PenalizedOptions::tolerance = {}: expected > 0", tolerance));
  if (max_iterations < 1) return Refuse(error, fmt::format("PenalizedOptions::max_iterations = {}: expected >= 1", max_iterations));
  if (!(rank_tolerance > 0 && rank_tolerance < 1)) {
    return Refuse(error, fmt::format("PenalizedOptions::rank_tolerance = {}: expected a number in (0, 1)", rank_tolerance));
  }
  return true;
}

namespace {

void CheckOptions(const PenalizedOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
}

// The reduced problem, on scaled columns when normalize_columns, and the penalty per unit alpha:
// the weight of |g_jk| is alpha * l1 * base(j, k), the ridge weight alpha * l2; the group lasso's
// weight of ||Gamma_j|| is alpha * sqrt(n).
struct Reduced {
  int p = 0, n = 0;
  Eigen::Index m = 0;
  Eigen::MatrixXd R11;    // p x p upper triangular (columns scaled)
  Eigen::MatrixXd R12;    // p x n
  Eigen::VectorXd tail2;  // ||R(p:, p + k)||^2, the part of ||y_k||^2 no term can fit
  Eigen::VectorXd scale;  // rms of each column (1 unless normalize_columns)
  Eigen::MatrixXd G, C;   // Gram form: R11^T R11 / m, R11^T R12 / m
  bool group = false;
  double l1 = 1, l2 = 0;
  Eigen::MatrixXd base;  // p x n
  bool adaptive = false;
};

Reduced MakeReduced(const PenalizedOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& R, int p,
                    Eigen::Index rows) {
  Reduced red;
  const int c = static_cast<int>(R.cols());
  red.p = p;
  red.n = c - p;
  red.m = rows;
  const double md = static_cast<double>(rows);
  red.scale = Eigen::VectorXd::Ones(p);
  if (options.normalize_columns) {
    for (int j = 0; j < p; ++j) {
      const double s = R.col(j).norm() / std::sqrt(md);
      red.scale[j] = s > 0 ? s : 1.0;
    }
  }
  red.R11 = R.topLeftCorner(p, p).triangularView<Eigen::Upper>();
  red.R11 = red.R11 * red.scale.cwiseInverse().asDiagonal();
  red.R12 = R.topRightCorner(p, red.n);
  red.tail2 = R.bottomRightCorner(red.n, red.n).colwise().squaredNorm().transpose();
  red.G = red.R11.transpose() * red.R11 / md;
  red.C = red.R11.transpose() * red.R12 / md;
  red.base = Eigen::MatrixXd::Ones(p, red.n);
  switch (options.method) {
    case PenalizedMethod::kLasso: break;
    case PenalizedMethod::kElasticNet:
      red.l1 = options.l1_ratio;
      red.l2 = 1 - options.l1_ratio;
      break;
    case PenalizedMethod::kGroupLasso: red.group = true; break;
    case PenalizedMethod::kAdaptiveLasso: red.adaptive = true; break;
  }
  return red;
}

// Adaptive lasso weights from the least-squares (ridge) fit of every target on all terms.
void SetAdaptiveWeights(const PenalizedOptions& options, Reduced* red) {
  const int p = red->p;
  Eigen::MatrixXd b;
  if (options.adaptive_ridge > 0) {
    Eigen::MatrixXd A(2 * p, p);
    A << red->R11, std::sqrt(options.adaptive_ridge) * Eigen::MatrixXd::Identity(p, p);
    Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(2 * p, red->n);
    rhs.topRows(p) = red->R12;
    b = A.householderQr().solve(rhs);
  } else {
    b = red->R11.triangularView<Eigen::Upper>().solve(red->R12);
  }
  const double largest = b.cwiseAbs().maxCoeff();
  const double floor = largest > 0 ? 1e-12 * largest : 1.0;
  red->base = b.cwiseAbs().cwiseMax(floor).array().pow(-options.adaptive_gamma).matrix();
}

double AlphaMaxOf(const Reduced& red) {
  double best = 0;
  if (red.group) {
    for (int j = 0; j < red.p; ++j) best = std::max(best, red.C.row(j).norm() / std::sqrt(static_cast<double>(red.n)));
    return best;
  }
  for (int k = 0; k < red.n; ++k)
    for (int j = 0; j < red.p; ++j) best = std::max(best, std::abs(red.C(j, k)) / (red.l1 * red.base(j, k)));
  return best;
}

double KktScale(const Reduced& red, double alpha) {
  if (alpha > 0) return alpha;
  const double c = red.C.cwiseAbs().maxCoeff();
  return c > 0 ? c : 1.0;
}

// Data-term gradient Theta^T (Theta g - y) / m from the residual on R (accurate when the fit is good).
Eigen::VectorXd DataGradient(const Reduced& red, int k, const Eigen::VectorXd& g) {
  return red.R11.transpose() * (red.R11 * g - red.R12.col(k)) / static_cast<double>(red.m);
}

double DataTerm(const Reduced& red, int k, const Eigen::VectorXd& g) {
  return ((red.R11 * g - red.R12.col(k)).squaredNorm() + red.tail2[k]) / (2.0 * static_cast<double>(red.m));
}

// Objective of each target (group lasso: data term + 1/n of the penalty).
Eigen::VectorXd Objectives(const Reduced& red, double alpha, const Eigen::MatrixXd& X) {
  Eigen::VectorXd f(red.n);
  double group_penalty = 0;
  if (red.group) {
    for (int j = 0; j < red.p; ++j) group_penalty += X.row(j).norm();
    group_penalty *= alpha * std::sqrt(static_cast<double>(red.n)) / red.n;
  }
  for (int k = 0; k < red.n; ++k) {
    const Eigen::VectorXd g = X.col(k);
    f[k] = DataTerm(red, k, g);
    if (red.group) {
      f[k] += group_penalty;
    } else {
      f[k] += alpha * red.l1 * red.base.col(k).dot(g.cwiseAbs()) + 0.5 * alpha * red.l2 * g.squaredNorm();
    }
  }
  return f;
}

// Largest KKT violation (absolute).
double KktViolation(const Reduced& red, double alpha, const Eigen::MatrixXd& X) {
  Eigen::MatrixXd Q(red.p, red.n);
  for (int k = 0; k < red.n; ++k) Q.col(k) = DataGradient(red, k, X.col(k)) + alpha * red.l2 * X.col(k);
  double worst = 0;
  if (red.group) {
    const double w = alpha * std::sqrt(static_cast<double>(red.n));
    for (int j = 0; j < red.p; ++j) {
      const double norm = X.row(j).norm();
      worst = std::max(worst, norm > 0 ? (Q.row(j) + w / norm * X.row(j)).norm() : std::max(0.0, Q.row(j).norm() - w));
    }
    return worst;
  }
  for (int k = 0; k < red.n; ++k)
    for (int j = 0; j < red.p; ++j) {
      const double lam = alpha * red.l1 * red.base(j, k), x = X(j, k), q = Q(j, k);
      worst = std::max(worst, x != 0 ? std::abs(q + (x > 0 ? lam : -lam)) : std::max(0.0, std::abs(q) - lam));
    }
  return worst;
}

// ---------------------------------------------------------------------------------------------
// Stage 1: the smoothed problem with Ceres.

// (A x_k - b) for one parameter block x_k (size p): the data residuals, A = R11 / sqrt(m).
class DataCost final : public ceres::CostFunction {
 public:
  DataCost(const Eigen::MatrixXd& A, Eigen::VectorXd b) : A_(A), b_(std::move(b)) {
    set_num_residuals(static_cast<int>(A.rows()));
    mutable_parameter_block_sizes()->push_back(static_cast<int>(A.cols()));
  }
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const Eigen::Index p = A_.cols();
    Eigen::Map<const Eigen::VectorXd> x(parameters[0], p);
    Eigen::Map<Eigen::VectorXd>(residuals, A_.rows()) = A_ * x - b_;
    if (jacobians && jacobians[0]) {
      Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(jacobians[0], A_.rows(), p) = A_;
    }
    return true;
  }

 private:
  const Eigen::MatrixXd& A_;
  Eigen::VectorXd b_;
};

// sqrt(mu) x for one block: the ridge part of the elastic net.
class RidgeCost final : public ceres::CostFunction {
 public:
  RidgeCost(int p, double mu) : root_(std::sqrt(mu)) {
    set_num_residuals(p);
    mutable_parameter_block_sizes()->push_back(p);
  }
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const int p = num_residuals();
    for (int i = 0; i < p; ++i) residuals[i] = root_ * parameters[0][i];
    if (jacobians && jacobians[0]) {
      std::fill(jacobians[0], jacobians[0] + p * p, 0.0);
      for (int i = 0; i < p; ++i) jacobians[0][i * p + i] = root_;
    }
    return true;
  }

 private:
  double root_;
};

// Residual i = coefficient j of block i, for blocks of size p: one coefficient (one block) or one
// row of Gamma (n blocks).
class SelectCost final : public ceres::CostFunction {
 public:
  SelectCost(int j, int p, int blocks) : j_(j), p_(p) {
    set_num_residuals(blocks);
    for (int i = 0; i < blocks; ++i) mutable_parameter_block_sizes()->push_back(p);
  }
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const int blocks = num_residuals();
    for (int i = 0; i < blocks; ++i) residuals[i] = parameters[i][j_];
    if (jacobians) {
      for (int i = 0; i < blocks; ++i) {
        if (!jacobians[i]) continue;
        std::fill(jacobians[i], jacobians[i] + blocks * p_, 0.0);
        jacobians[i][i * p_ + j_] = 1.0;
      }
    }
    return true;
  }

 private:
  int j_, p_;
};

// rho(s) = 2 lambda (sqrt(s + eps^2) - eps): the cost 0.5 rho(||r||^2) is lambda times a smoothed
// norm of r. eps is shared by all blocks and lowered between stages.
class SmoothNormLoss final : public ceres::LossFunction {
 public:
  SmoothNormLoss(double lambda, const double* eps) : lambda_(lambda), eps_(eps) {}
  void Evaluate(double s, double rho[3]) const override {
    const double e2 = (*eps_) * (*eps_);
    const double root = std::sqrt(s + e2);
    rho[0] = 2 * lambda_ * (root - *eps_);
    rho[1] = lambda_ / root;
    rho[2] = -0.5 * lambda_ / (root * (s + e2));
  }

 private:
  double lambda_;
  const double* eps_;
};

ceres::Solver::Options SmoothingSolverOptions() {
  ceres::Solver::Options o;
  o.linear_solver_type = ceres::DENSE_QR;
  o.max_num_iterations = 50;
  o.function_tolerance = 1e-14;
  o.gradient_tolerance = 1e-16;
  o.parameter_tolerance = 1e-14;
  o.logging_type = ceres::SILENT;
  o.minimizer_progress_to_stdout = false;
  o.num_threads = 1;
  return o;
}

// Coefficient scale for the smoothing: the largest warm-start coefficient or one-term fit.
double CoefficientScale(const Reduced& red, const Eigen::MatrixXd& X) {
  double s = X.size() ? X.cwiseAbs().maxCoeff() : 0.0;
  for (int j = 0; j < red.p; ++j)
    if (red.G(j, j) > 0) s = std::max(s, red.C.row(j).cwiseAbs().maxCoeff() / red.G(j, j));
  return s > 0 ? s : 1.0;
}

constexpr int kSmoothingStages = 7;  // eps = 0.1 ... 1e-7 times the coefficient scale

// Minimizes the smoothed objective for the columns `targets` of X (all columns for the group
// lasso) from X; returns the final eps and adds the Ceres iterations.
double SmoothStage(const Reduced& red, double alpha, const std::vector<int>& targets, Eigen::MatrixXd* X,
                   int* iterations) {
  const int p = red.p;
  const Eigen::MatrixXd A = red.R11 / std::sqrt(static_cast<double>(red.m));
  const double inv_root_m = 1.0 / std::sqrt(static_cast<double>(red.m));
  const double scale = CoefficientScale(red, *X);
  double eps = 0.1 * scale;
  std::vector<Eigen::VectorXd> blocks;
  for (int k : targets) blocks.push_back(X->col(k));
  ceres::Problem problem;
  for (size_t i = 0; i < targets.size(); ++i) {
    const int k = targets[i];
    problem.AddResidualBlock(new DataCost(A, red.R12.col(k) * inv_root_m), nullptr, blocks[i].data());
    if (!red.group && alpha * red.l2 > 0) problem.AddResidualBlock(new RidgeCost(p, alpha * red.l2), nullptr, blocks[i].data());
    if (!red.group) {
      for (int j = 0; j < p; ++j) {
        const double lam = alpha * red.l1 * red.base(j, k);
        if (lam > 0) problem.AddResidualBlock(new SelectCost(j, p, 1), new SmoothNormLoss(lam, &eps), blocks[i].data());
      }
    }
  }
  if (red.group && alpha > 0) {
    std::vector<double*> all;
    for (auto& b : blocks) all.push_back(b.data());
    const double w = alpha * std::sqrt(static_cast<double>(red.n));
    for (int j = 0; j < p; ++j) {
      problem.AddResidualBlock(new SelectCost(j, p, static_cast<int>(all.size())), new SmoothNormLoss(w, &eps), all);
    }
  }
  const ceres::Solver::Options options = SmoothingSolverOptions();
  for (int stage = 0; stage < kSmoothingStages; ++stage) {
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    *iterations += std::max(0, summary.num_successful_steps) + std::max(0, summary.num_unsuccessful_steps);
    if (stage + 1 < kSmoothingStages) eps *= 0.1;
  }
  for (size_t i = 0; i < targets.size(); ++i) X->col(targets[i]) = blocks[i];
  return eps;
}

// ---------------------------------------------------------------------------------------------
// Stage 2: exact finish.

// Weighted elastic net of target k (weights lam, ridge mu) by the active-set (feature-sign)
// search from x. Returns the number of iterations; *converged when every KKT condition holds to
// tol (absolute).
int FeatureSignSearch(const Reduced& red, int k, const Eigen::VectorXd& lam, double mu, double tol, int max_iterations,
                      Eigen::VectorXd* x_io, bool* converged) {
  const int p = red.p;
  const double md = static_cast<double>(red.m);
  Eigen::VectorXd& x = *x_io;
  *converged = false;
  int iteration = 0;
  for (; iteration < max_iterations; ++iteration) {
    Eigen::VectorXd q = DataGradient(red, k, x) + mu * x;
    double nonzero_violation = 0;
    for (int j = 0; j < p; ++j)
      if (x[j] != 0) nonzero_violation = std::max(nonzero_violation, std::abs(q[j] + (x[j] > 0 ? lam[j] : -lam[j])));
    if (nonzero_violation <= tol) {
      int worst = -1;
      double worst_violation = tol;
      for (int j = 0; j < p; ++j) {
        if (x[j] != 0) continue;
        const double v = std::abs(q[j]) - lam[j];
        if (v > worst_violation) worst_violation = v, worst = j;
      }
      if (worst < 0) {
        *converged = true;
        break;
      }
      // Bring the worst violator in by its exact one-coordinate minimization, so every active
      // coefficient has the sign of its KKT equation and the step below is a descent direction.
      const double h = red.G(worst, worst) + mu;
      const double z = h * x[worst] - q[worst];
      x[worst] = (z > 0 ? z - lam[worst] : z + lam[worst]) / h;
    }
    std::vector<int> active;
    for (int j = 0; j < p; ++j)
      if (x[j] != 0) active.push_back(j);
    const Eigen::Index s = static_cast<Eigen::Index>(active.size());
    // Minimize 0.5 ||M z - b||^2 + d^T z, M = [R11_A; sqrt(m mu) I] / sqrt(m), d = lam_A sign(x_A):
    // with M = Q T, z = T^-1 (Q^T b - T^-T d).
    const Eigen::Index extra = mu > 0 ? s : 0;
    Eigen::MatrixXd M = Eigen::MatrixXd::Zero(p + extra, s);
    Eigen::VectorXd b = Eigen::VectorXd::Zero(p + extra), d(s);
    for (Eigen::Index i = 0; i < s; ++i) {
      const int j = active[static_cast<size_t>(i)];
      M.col(i).head(p) = red.R11.col(j) / std::sqrt(md);
      if (mu > 0) M(p + i, i) = std::sqrt(mu);
      d[i] = x[j] > 0 ? lam[j] : -lam[j];
    }
    b.head(p) = red.R12.col(k) / std::sqrt(md);
    Eigen::HouseholderQR<Eigen::MatrixXd> qr(M);
    const Eigen::MatrixXd T = qr.matrixQR().topRows(s).triangularView<Eigen::Upper>();
    const Eigen::VectorXd qtb = (qr.householderQ().transpose() * b).head(s);
    const Eigen::VectorXd w = T.triangularView<Eigen::Upper>().transpose().solve(d);
    const Eigen::VectorXd z = T.triangularView<Eigen::Upper>().solve(qtb - w);
    if (!z.allFinite()) break;
    // Exact line search of the convex piecewise quadratic phi(t) = f(x + t (z - x)) on [0, 1].
    Eigen::VectorXd dir = Eigen::VectorXd::Zero(p);
    for (Eigen::Index i = 0; i < s; ++i) dir[active[static_cast<size_t>(i)]] = z[i] - x[active[static_cast<size_t>(i)]];
    const double a = (red.R11 * dir).squaredNorm() / md + mu * dir.squaredNorm();
    double slope = q.dot(dir);  // of the smooth part at t = 0
    std::vector<std::pair<double, int>> breaks;
    for (int j : active) {
      slope += (x[j] > 0 ? lam[j] : -lam[j]) * dir[j];
      if (x[j] * dir[j] < 0) {
        const double t = -x[j] / dir[j];
        if (t <= 1) breaks.emplace_back(t, j);
      }
    }
    std::sort(breaks.begin(), breaks.end());
    double t = 1;
    int zeroed = -1;
    double start = 0;
    for (size_t b_i = 0; b_i <= breaks.size(); ++b_i) {
      const double end = b_i < breaks.size() ? breaks[b_i].first : 1.0;
      // phi'(t) = a t + slope on [start, end]
      if (a * start + slope >= 0) {
        t = start;
        zeroed = b_i > 0 ? breaks[b_i - 1].second : -1;
        break;
      }
      if (a * end + slope >= 0) {
        t = a > 0 ? -slope / a : end;
        zeroed = -1;
        break;
      }
      if (b_i == breaks.size()) break;  // t = 1
      const int j = breaks[b_i].second;
      slope += 2 * lam[j] * std::abs(dir[j]);  // |x_j + t d_j| turns from decreasing to increasing
      start = end;
    }
    if (t <= 0) break;  // no descent: at the optimum up to rounding
    const Eigen::VectorXd before = x;
    x += t * dir;
    if (zeroed >= 0) x[zeroed] = 0;
    for (const auto& [tb, j] : breaks)
      if (tb == t) x[j] = 0;
    if (x == before) break;
  }
  if (!*converged) {
    const Eigen::VectorXd q = DataGradient(red, k, x) + mu * x;
    double v = 0;
    for (int j = 0; j < p; ++j)
      v = std::max(v, x[j] != 0 ? std::abs(q[j] + (x[j] > 0 ? lam[j] : -lam[j])) : std::abs(q[j]) - lam[j]);
    *converged = v <= tol;
  }
  return iteration;
}

// Group lasso objective on the reduced problem (constants dropped).
double GroupObjective(const Reduced& red, double w, const Eigen::MatrixXd& X) {
  const double md = static_cast<double>(red.m);
  double f = 0.5 * (red.R11 * X - red.R12).squaredNorm() / md;
  for (int j = 0; j < red.p; ++j) f += w * X.row(j).norm();
  return f;
}

// Group lasso: Newton's method on the active rows with add/remove of groups. Returns iterations.
int GroupActiveSet(const Reduced& red, double alpha, double tol, int max_iterations, Eigen::MatrixXd* X_io,
                   bool* converged) {
  const int p = red.p, n = red.n;
  const double md = static_cast<double>(red.m);
  const double w = alpha * std::sqrt(static_cast<double>(n));
  Eigen::MatrixXd& X = *X_io;
  *converged = false;
  int iterations = 0;
  auto gradient = [&]() -> Eigen::MatrixXd { return red.R11.transpose() * (red.R11 * X - red.R12) / md; };
  // Largest norm of the objective's gradient over the non-zero rows of M.
  auto ActiveViolation = [&](const Eigen::MatrixXd& M) {
    const Eigen::MatrixXd Q = red.R11.transpose() * (red.R11 * M - red.R12) / md;
    double v = 0;
    for (int j = 0; j < p; ++j) {
      const double norm = M.row(j).norm();
      if (norm > 0) v = std::max(v, (Q.row(j) + w / norm * M.row(j)).norm());
    }
    return v;
  };
  while (iterations < max_iterations) {
    // Newton on the active rows.
    double active_violation = 0;
    for (int newton = 0; newton < 100 && iterations < max_iterations; ++newton) {
      std::vector<int> active;
      for (int j = 0; j < p; ++j)
        if (X.row(j).squaredNorm() > 0) active.push_back(j);
      const int s = static_cast<int>(active.size());
      active_violation = 0;
      if (s == 0) break;
      const Eigen::MatrixXd Q = gradient();
      Eigen::VectorXd grad(s * n);
      for (int a = 0; a < s; ++a) {
        const int j = active[static_cast<size_t>(a)];
        const Eigen::RowVectorXd row = Q.row(j) + w / X.row(j).norm() * X.row(j);
        active_violation = std::max(active_violation, row.norm());
        for (int k = 0; k < n; ++k) grad[k * s + a] = row[k];
      }
      if (active_violation <= 1e-3 * tol) break;
      Eigen::MatrixXd H = Eigen::MatrixXd::Zero(s * n, s * n);
      for (int k = 0; k < n; ++k)
        for (int a = 0; a < s; ++a)
          for (int b = 0; b < s; ++b) H(k * s + a, k * s + b) = red.G(active[static_cast<size_t>(a)], active[static_cast<size_t>(b)]);
      for (int a = 0; a < s; ++a) {
        const int j = active[static_cast<size_t>(a)];
        const double norm = X.row(j).norm();
        const Eigen::RowVectorXd u = X.row(j) / norm;
        for (int k = 0; k < n; ++k)
          for (int l = 0; l < n; ++l) H(k * s + a, l * s + a) += w / norm * ((k == l ? 1.0 : 0.0) - u[k] * u[l]);
      }
      const Eigen::VectorXd step = H.ldlt().solve(-grad);
      if (!step.allFinite()) break;
      Eigen::MatrixXd D = Eigen::MatrixXd::Zero(p, n);
      for (int a = 0; a < s; ++a)
        for (int k = 0; k < n; ++k) D(active[static_cast<size_t>(a)], k) = step[k * s + a];
      ++iterations;
      // Candidates: the full step, and for every group the step takes past zero, its closest
      // approach to zero with that group removed.
      const double f0 = GroupObjective(red, w, X);
      Eigen::MatrixXd best = X + D;
      double f_best = GroupObjective(red, w, best);
      for (int j : active) {
        const double dd = D.row(j).squaredNorm();
        const double cross = X.row(j).dot(D.row(j));
        if (dd == 0 || X.row(j).dot(X.row(j) + D.row(j)) >= 0) continue;
        const double t = std::clamp(-cross / dd, 0.0, 1.0);
        Eigen::MatrixXd candidate = X + t * D;
        candidate.row(j).setZero();
        const double f = GroupObjective(red, w, candidate);
        if (f < f_best) f_best = f, best = candidate;
      }
      for (double t = 0.5; f_best >= f0 && t > 1e-10; t *= 0.5) {
        const Eigen::MatrixXd candidate = X + t * D;
        const double f = GroupObjective(red, w, candidate);
        if (f < f_best) f_best = f, best = candidate;
      }
      if (!(f_best < f0)) {
        // Within rounding of the optimum the objective stops decreasing measurably before the
        // gradient is small (how soon depends on the arithmetic, e.g. with or without FMA); a
        // full Newton step that does not raise the objective beyond rounding and halves the
        // active rows' gradient is still progress.
        const Eigen::MatrixXd full = X + D;
        const double f_full = GroupObjective(red, w, full);
        if (f_full <= f0 + 1e-13 * std::abs(f0) && ActiveViolation(full) < 0.5 * active_violation) {
          X = full;
          continue;
        }
        break;  // at the optimum up to rounding
      }
      X = best;
    }
    // Zero rows: add the worst violator by its exact block step.
    const Eigen::MatrixXd Q = gradient();
    int worst = -1;
    double worst_violation = tol;
    for (int j = 0; j < p; ++j) {
      if (X.row(j).squaredNorm() > 0) continue;
      const double v = Q.row(j).norm() - w;
      if (v > worst_violation) worst_violation = v, worst = j;
    }
    if (worst < 0) {
      *converged = active_violation <= tol;
      break;
    }
    const double qn = Q.row(worst).norm();
    X.row(worst) = -(qn - w) / (red.G(worst, worst) * qn) * Q.row(worst);
    ++iterations;
  }
  return iterations;
}

// Minimizes the objective at alpha from the warm start X (p x n, zero when empty).
struct FitStats {
  int iterations = 0;
  int smoothing_iterations = 0;
};

void Fit(const PenalizedOptions& options, const Reduced& red, double alpha, Eigen::MatrixXd* X, FitStats* stats) {
  const int p = red.p, n = red.n;
  if (X->rows() != p || X->cols() != n) *X = Eigen::MatrixXd::Zero(p, n);
  // At or above alpha_max the zero model satisfies every KKT condition exactly.
  if (!(red.l1 == 0 && !red.group) && alpha >= AlphaMaxOf(red)) {
    X->setZero();
    return;
  }
  const double kkt_scale = KktScale(red, alpha);
  const double tol_abs = 1e-3 * options.tolerance * kkt_scale;
  if (options.solver == PenalizedSolver::kCoordinateDescent) {
    CoordinateDescentOptions cd;
    cd.tolerance = options.tolerance;
    cd.kkt_scale = kkt_scale;
    cd.max_sweeps = options.max_iterations;
    CoordinateDescentSummary summary;
    if (red.group) {
      const Eigen::VectorXd w = Eigen::VectorXd::Constant(p, alpha * std::sqrt(static_cast<double>(n)));
      BlockCoordinateDescentGroupLasso(cd, red.G, red.C, w, X, &summary);
      stats->iterations += summary.sweeps;
    } else {
      for (int k = 0; k < n; ++k) {
        Eigen::VectorXd g = X->col(k);
        const Eigen::VectorXd lam = alpha * red.l1 * red.base.col(k);
        CoordinateDescentElasticNet(cd, red.G, red.C.col(k), lam, alpha * red.l2, &g, &summary);
        X->col(k) = g;
        stats->iterations += summary.sweeps;
      }
    }
    return;
  }
  if (red.group) {
    std::vector<int> all(static_cast<size_t>(n));
    for (int k = 0; k < n; ++k) all[static_cast<size_t>(k)] = k;
    const double eps = SmoothStage(red, alpha, all, X, &stats->smoothing_iterations);
    for (int j = 0; j < p; ++j)
      if (X->row(j).norm() <= 10 * eps) X->row(j).setZero();
    bool converged = false;
    stats->iterations += GroupActiveSet(red, alpha, tol_abs, options.max_iterations, X, &converged);
    return;
  }
  for (int k = 0; k < n; ++k) {
    const double eps = SmoothStage(red, alpha, {k}, X, &stats->smoothing_iterations);
    Eigen::VectorXd g = X->col(k);
    for (int j = 0; j < p; ++j)
      if (std::abs(g[j]) <= 10 * eps) g[j] = 0;
    const Eigen::VectorXd lam = alpha * red.l1 * red.base.col(k);
    bool converged = false;
    stats->iterations += FeatureSignSearch(red, k, lam, alpha * red.l2, tol_abs, options.max_iterations, &g, &converged);
    X->col(k) = g;
  }
}

// Fills the summary for the fit X (scaled problem) and returns the unscaled Gamma.
Eigen::MatrixXd Report(const PenalizedOptions& options, const Reduced& red, double alpha, const Eigen::MatrixXd& X,
                       const FitStats& stats, PenalizedSummary* summary) {
  summary->objective = Objectives(red, alpha, X);
  summary->total_objective = summary->objective.sum();
  summary->iterations = stats.iterations;
  summary->smoothing_iterations = stats.smoothing_iterations;
  summary->kkt_violation = KktViolation(red, alpha, X) / KktScale(red, alpha);
  summary->active_terms.assign(static_cast<size_t>(red.n), {});
  summary->residual_rms.resize(red.n);
  for (int k = 0; k < red.n; ++k) {
    for (int j = 0; j < red.p; ++j)
      if (X(j, k) != 0) summary->active_terms[static_cast<size_t>(k)].push_back(j);
    const double rss = (red.R11 * X.col(k) - red.R12.col(k)).squaredNorm() + red.tail2[k];
    summary->residual_rms[k] = std::sqrt(std::max(rss, 0.0) / static_cast<double>(red.m));
  }
  if (red.adaptive) summary->weights = red.base;
  summary->rows = red.m;
  const bool converged = summary->kkt_violation <= options.tolerance;
  summary->status = converged ? PenalizedSummary::Status::kConverged : PenalizedSummary::Status::kMaxIterations;
  summary->message =
      converged ? fmt::format("{} converged: KKT violation {:.3g} (relative to alpha), {} iterations", NameOf(options.method),
                              summary->kkt_violation, summary->iterations)
                : fmt::format("{}: KKT violation {:.3g} still above PenalizedOptions::tolerance {:.3g} after {} iterations",
                              NameOf(options.method), summary->kkt_violation, options.tolerance, summary->iterations);
  return red.scale.cwiseInverse().asDiagonal() * X;
}

// Refuses too few rows or a rank-deficient library when the objective is not strictly convex.
// `strictly_convex`: the elastic net with a ridge part.
bool Refuse(const PenalizedOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& R, int p, Eigen::Index rows,
            bool strictly_convex, PenalizedSummary* summary, const std::vector<std::string>& names) {
  if (rows < p && !strictly_convex) {
    summary->status = PenalizedSummary::Status::kRankDeficient;
    summary->message = fmt::format("only {} usable samples for {} library terms", rows, p);
    return true;
  }
  const RankCheck check = CheckRank(R.topLeftCorner(p, p), options.rank_tolerance, names);
  summary->rank = check.rank;
  summary->condition_number = check.condition_number;
  if (check.full_rank || strictly_convex) return false;
  summary->status = PenalizedSummary::Status::kRankDeficient;
  summary->message = check.message;
  summary->dependent_terms = check.dependent;
  return true;
}

bool StrictlyConvex(const PenalizedOptions& options, bool path) {
  return options.method == PenalizedMethod::kElasticNet && options.l1_ratio < 1 && (path || options.alpha > 0);
}

void CheckReduced(const Eigen::Ref<const Eigen::MatrixXd>& R, int p) {
  if (R.rows() != R.cols() || p < 1 || R.cols() <= p) {
    throw InputError(fmt::format("penalized regression: R is {} x {} for {} terms; expected (p + n) x (p + n) with n >= 1",
                                 R.rows(), R.cols(), p));
  }
}

}  // namespace

bool PenalizedRegressionReduced(const PenalizedOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& R, int p,
                                Eigen::Index rows, Eigen::MatrixXd* gamma, PenalizedSummary* summary,
                                const std::vector<std::string>& names) {
  CheckOptions(options);
  CheckReduced(R, p);
  *summary = PenalizedSummary{};
  summary->rows = rows;
  if (Refuse(options, R, p, rows, StrictlyConvex(options, false), summary, names)) return false;
  Reduced red = MakeReduced(options, R, p, rows);
  if (red.adaptive) SetAdaptiveWeights(options, &red);
  Eigen::MatrixXd X;
  FitStats stats;
  Fit(options, red, options.alpha, &X, &stats);
  const int rank = summary->rank;
  const double cond = summary->condition_number;
  *gamma = Report(options, red, options.alpha, X, stats, summary);
  summary->rank = rank;
  summary->condition_number = cond;
  return true;
}

bool PenalizedRegression(const PenalizedOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& theta,
                         const Eigen::Ref<const Eigen::MatrixXd>& Y, Eigen::MatrixXd* gamma,
                         PenalizedSummary* summary, const std::vector<std::string>& names) {
  CheckOptions(options);
  if (theta.rows() != Y.rows()) {
    throw InputError(fmt::format("penalized regression: Theta has {} rows but the targets have {}", theta.rows(), Y.rows()));
  }
  const int p = static_cast<int>(theta.cols()), n = static_cast<int>(Y.cols());
  StreamingQr qr(p + n);
  Eigen::MatrixXd block(theta.rows(), p + n);
  block << theta, Y;
  qr.AddRowsInPlace(block);
  return PenalizedRegressionReduced(options, qr.R(), p, theta.rows(), gamma, summary, names);
}

double PenalizedAlphaMax(const PenalizedOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& R, int p,
                         Eigen::Index rows) {
  CheckOptions(options);
  CheckReduced(R, p);
  if (options.method == PenalizedMethod::kElasticNet && options.l1_ratio == 0) {
    throw InputError("PenalizedOptions::l1_ratio = 0: expected > 0 for a regularization path (no alpha zeroes a ridge fit)");
  }
  Reduced red = MakeReduced(options, R, p, rows);
  if (red.adaptive) SetAdaptiveWeights(options, &red);
  return AlphaMaxOf(red);
}

bool PenalizedPath(const PenalizedOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& R, int p,
                   Eigen::Index rows, int num_alphas, PenalizedPathSummary* result,
                   const std::vector<std::string>& names) {
  CheckOptions(options);
  CheckReduced(R, p);
  if (num_alphas < 2) throw InputError(fmt::format("PenalizedPath: num_alphas = {}: expected >= 2", num_alphas));
  *result = PenalizedPathSummary{};
  PenalizedSummary check;
  if (Refuse(options, R, p, rows, StrictlyConvex(options, true), &check, names)) {
    result->status = check.status;
    result->message = check.message;
    return false;
  }
  result->alpha_max = PenalizedAlphaMax(options, R, p, rows);
  Reduced red = MakeReduced(options, R, p, rows);
  if (red.adaptive) SetAdaptiveWeights(options, &red);
  const double md = static_cast<double>(rows);
  Eigen::MatrixXd X;
  double best_bic = std::numeric_limits<double>::infinity();
  PenalizedSummary::Status worst_status = PenalizedSummary::Status::kConverged;
  for (int i = 0; i < num_alphas; ++i) {
    const double alpha = result->alpha_max * std::pow(1e-4, static_cast<double>(i) / (num_alphas - 1));
    FitStats stats;
    Fit(options, red, alpha, &X, &stats);
    PenalizedSummary summary;
    PenalizedPathPoint point;
    point.alpha = alpha;
    point.gamma = Report(options, red, alpha, X, stats, &summary);
    point.residual_rms = summary.residual_rms;
    point.active_terms.resize(red.n);
    point.aic.resize(red.n);
    point.bic.resize(red.n);
    for (int k = 0; k < red.n; ++k) {
      const int active = static_cast<int>(summary.active_terms[static_cast<size_t>(k)].size());
      point.active_terms[k] = active;
      const double rss_per_row = summary.residual_rms[k] * summary.residual_rms[k];
      const double fit = md * std::log(std::max(rss_per_row, DBL_MIN));
      point.aic[k] = fit + 2.0 * active;
      point.bic[k] = fit + active * std::log(md);
    }
    point.total_active = point.active_terms.sum();
    point.total_aic = point.aic.sum();
    point.total_bic = point.bic.sum();
    point.status = summary.status;
    point.kkt_violation = summary.kkt_violation;
    point.iterations = summary.iterations;
    if (Worse(summary.termination(), TerminationOf(worst_status)) != TerminationOf(worst_status)) worst_status = summary.status;
    if (point.total_bic < best_bic) {
      best_bic = point.total_bic;
      result->best = i;
    }
    result->points.push_back(std::move(point));
  }
  result->best_gamma = result->points[static_cast<size_t>(result->best)].gamma;
  result->status = worst_status;
  const auto& best = result->points[static_cast<size_t>(result->best)];
  result->message = fmt::format("{} path of {} alphas from {:.6g}: minimal BIC {:.6g} at alpha {:.6g} ({} active terms){}",
                                NameOf(options.method), num_alphas, result->alpha_max, best.total_bic, best.alpha,
                                best.total_active,
                                worst_status == PenalizedSummary::Status::kMaxIterations ? "; some fits did not reach the tolerance"
                                : worst_status == PenalizedSummary::Status::kRankDeficient
                                    ? "; some fits had no unique minimizer (rank-deficient library)"
                                    : "");
  return true;
}

}  // namespace mfdc
