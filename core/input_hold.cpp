#include "core/input_hold.h"

#include <fmt/format.h>

#include "core/echo.h"
#include "core/error.h"

namespace mfdc {

Eigen::VectorXd ZeroIncrementFraction(const Eigen::Ref<const Eigen::MatrixXd>& U) {
  const Eigen::Index m = U.rows(), k = U.cols();
  Eigen::VectorXd fraction = Eigen::VectorXd::Ones(k);
  if (m < 2) return fraction;
  for (Eigen::Index c = 0; c < k; ++c) {
    Eigen::Index zeros = 0;
    for (Eigen::Index i = 1; i < m; ++i) zeros += U(i, c) == U(i - 1, c) ? 1 : 0;
    fraction[c] = static_cast<double>(zeros) / static_cast<double>(m - 1);
  }
  return fraction;
}

InputHold ResolveInputHold(InputHold requested, const Eigen::Ref<const Eigen::MatrixXd>& U) {
  if (requested != InputHold::kAuto) return requested;
  const Eigen::VectorXd fraction = ZeroIncrementFraction(U);
  return (fraction.array() >= kPiecewiseConstantFraction).all() ? InputHold::kZeroOrderHold : InputHold::kCubic;
}

}  // namespace mfdc
