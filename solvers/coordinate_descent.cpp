#include "solvers/coordinate_descent.h"

#include <fmt/format.h>

#include <algorithm>
#include <cassert>
#include <cmath>

#include "core/error.h"

namespace mfdc {

bool CoordinateDescentOptions::IsValid(std::string* error) const {
  if (!(tolerance > 0 && std::isfinite(tolerance))) return Refuse(error, fmt::format("CoordinateDescentOptions::tolerance = {}: expected > 0", tolerance));
  if (!(kkt_scale > 0 && std::isfinite(kkt_scale))) return Refuse(error, fmt::format("CoordinateDescentOptions::kkt_scale = {}: expected > 0", kkt_scale));
  if (max_sweeps < 1) return Refuse(error, fmt::format("CoordinateDescentOptions::max_sweeps = {}: expected >= 1", max_sweeps));
  return true;
}

namespace {

void CheckOptions(const CoordinateDescentOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError("coordinate descent: " + error);
}

double SoftThreshold(double z, double t) {
  if (z > t) return z - t;
  if (z < -t) return z + t;
  return 0;
}

// Largest KKT violation of the weighted elastic net at g, q = G g - c.
double ElasticNetKkt(const Eigen::VectorXd& g, const Eigen::VectorXd& q, const Eigen::Ref<const Eigen::VectorXd>& l1,
                     double l2) {
  double worst = 0;
  for (Eigen::Index j = 0; j < g.size(); ++j) {
    const double grad = q[j] + l2 * g[j];
    const double v = g[j] != 0 ? std::abs(grad + (g[j] > 0 ? l1[j] : -l1[j])) : std::max(0.0, std::abs(grad) - l1[j]);
    worst = std::max(worst, v);
  }
  return worst;
}

double GroupKkt(const Eigen::MatrixXd& gamma, const Eigen::MatrixXd& Q, const Eigen::Ref<const Eigen::VectorXd>& w) {
  double worst = 0;
  for (Eigen::Index j = 0; j < gamma.rows(); ++j) {
    const double norm = gamma.row(j).norm();
    const double v = norm > 0 ? (Q.row(j) + w[j] / norm * gamma.row(j)).norm() : std::max(0.0, Q.row(j).norm() - w[j]);
    worst = std::max(worst, v);
  }
  return worst;
}

void Finish(const CoordinateDescentOptions& options, bool converged, int sweeps, double kkt, double objective,
            CoordinateDescentSummary* summary) {
  summary->status = converged ? CoordinateDescentSummary::Status::kConverged : CoordinateDescentSummary::Status::kMaxSweeps;
  summary->sweeps = sweeps;
  summary->kkt_violation = kkt;
  summary->objective = objective;
  summary->message = converged ? fmt::format("converged after {} sweeps (KKT violation {:.3g})", sweeps, kkt)
                               : fmt::format("KKT violation {:.3g} still above {:.3g} after {} sweeps", kkt,
                                             options.tolerance, sweeps);
}

}  // namespace

bool CoordinateDescentElasticNet(const CoordinateDescentOptions& options, const Eigen::Ref<const Eigen::MatrixXd>& G,
                                 const Eigen::Ref<const Eigen::VectorXd>& c, const Eigen::Ref<const Eigen::VectorXd>& l1,
                                 double l2, Eigen::VectorXd* g, CoordinateDescentSummary* summary) {
  CheckOptions(options);
  const Eigen::Index p = G.rows();
  assert(G.cols() == p && c.size() == p && l1.size() == p && l2 >= 0);
  if (g->size() != p) *g = Eigen::VectorXd::Zero(p);
  Eigen::VectorXd& x = *g;
  Eigen::VectorXd q = G * x - c;
  double kkt = ElasticNetKkt(x, q, l1, l2) / options.kkt_scale;
  int sweeps = 0;
  while (kkt > options.tolerance && sweeps < options.max_sweeps) {
    ++sweeps;
    for (Eigen::Index j = 0; j < p; ++j) {
      const double h = G(j, j) + l2;
      if (!(h > 0)) continue;
      // c_j - sum_{i != j} G_ji x_i = G_jj x_j - q_j.
      const double next = SoftThreshold(G(j, j) * x[j] - q[j], l1[j]) / h;
      const double delta = next - x[j];
      if (delta != 0) {
        q.noalias() += delta * G.col(j);
        x[j] = next;
      }
    }
    q.noalias() = G * x - c;  // exact again, no drift from the rank-one updates
    kkt = ElasticNetKkt(x, q, l1, l2) / options.kkt_scale;
  }
  const double objective = 0.5 * x.dot(G * x) - c.dot(x) + l1.dot(x.cwiseAbs()) + 0.5 * l2 * x.squaredNorm();
  Finish(options, kkt <= options.tolerance, sweeps, kkt, objective, summary);
  return summary->status == CoordinateDescentSummary::Status::kConverged;
}

bool BlockCoordinateDescentGroupLasso(const CoordinateDescentOptions& options,
                                      const Eigen::Ref<const Eigen::MatrixXd>& G,
                                      const Eigen::Ref<const Eigen::MatrixXd>& C,
                                      const Eigen::Ref<const Eigen::VectorXd>& w, Eigen::MatrixXd* gamma,
                                      CoordinateDescentSummary* summary) {
  CheckOptions(options);
  const Eigen::Index p = G.rows(), n = C.cols();
  assert(G.cols() == p && C.rows() == p && w.size() == p);
  if (gamma->rows() != p || gamma->cols() != n) *gamma = Eigen::MatrixXd::Zero(p, n);
  Eigen::MatrixXd& X = *gamma;
  Eigen::MatrixXd Q = G * X - C;
  double kkt = GroupKkt(X, Q, w) / options.kkt_scale;
  int sweeps = 0;
  Eigen::RowVectorXd z(n), delta(n);
  while (kkt > options.tolerance && sweeps < options.max_sweeps) {
    ++sweeps;
    for (Eigen::Index j = 0; j < p; ++j) {
      const double h = G(j, j);
      if (!(h > 0)) continue;
      z = X.row(j) - Q.row(j) / h;
      const double norm = z.norm();
      const double shrink = norm > 0 ? std::max(0.0, 1 - w[j] / (h * norm)) : 0.0;
      delta = shrink * z - X.row(j);
      if (delta.squaredNorm() > 0) {
        Q.noalias() += G.col(j) * delta;
        X.row(j) += delta;
      }
    }
    Q.noalias() = G * X - C;
    kkt = GroupKkt(X, Q, w) / options.kkt_scale;
  }
  double objective = 0;
  for (Eigen::Index k = 0; k < n; ++k) objective += 0.5 * X.col(k).dot(G * X.col(k)) - C.col(k).dot(X.col(k));
  for (Eigen::Index j = 0; j < p; ++j) objective += w[j] * X.row(j).norm();
  Finish(options, kkt <= options.tolerance, sweeps, kkt, objective, summary);
  return summary->status == CoordinateDescentSummary::Status::kConverged;
}

}  // namespace mfdc
