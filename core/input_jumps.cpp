#include "core/input_jumps.h"

#include <algorithm>
#include <cmath>

namespace mfdc {

std::vector<Eigen::Index> FindInputJumps(const Eigen::Ref<const Eigen::MatrixXd>& U, double ratio) {
  const Eigen::Index m = U.rows();
  std::vector<char> jump(static_cast<size_t>(std::max<Eigen::Index>(m, 1)), 0);
  for (Eigen::Index c = 0; c < U.cols(); ++c) {
    const auto u = U.col(c);
    const double floor = 1e-12 * (1.0 + (m > 0 ? u.cwiseAbs().maxCoeff() : 0.0));
    auto inc = [&](Eigen::Index j) { return (j >= 1 && j < m) ? std::abs(u[j] - u[j - 1]) : 0.0; };
    for (Eigen::Index j = 1; j < m; ++j) {
      const double d = inc(j);
      if (d <= floor) continue;
      const double neighbours = std::max({inc(j - 2), inc(j - 1), inc(j + 1), inc(j + 2)});
      if (d > ratio * neighbours) jump[static_cast<size_t>(j)] = 1;
    }
  }
  std::vector<Eigen::Index> out;
  for (Eigen::Index j = 1; j < m; ++j)
    if (jump[static_cast<size_t>(j)]) out.push_back(j);
  return out;
}

}  // namespace mfdc
