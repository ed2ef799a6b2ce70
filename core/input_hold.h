#pragma once
// How a logged input was applied between its samples. A digital controller holds each value until
// the next sample (zero-order hold); a physical or analog input (a multisine) varies smoothly and
// is best interpolated between samples. The weak form and the trajectory refinement integrate over
// the interval between samples, so the wrong choice is a bias of order h: holding a smooth input
// shifts it by half a sample, interpolating a held one smears each switch over a sample. Between
// the interpolations the difference is of higher order: the refinement's RK4 midpoint stages see
// the input at t_i + h/2, where the line through u_i, u_{i+1} is off by h^2 |u''| / 8 and the
// cubic through u_{i-1} .. u_{i+2} by 3 h^4 |u''''| / 128; on a clean log with a smooth input the
// line's error is the refinement's error (1e-5 on the systems study, bench/results).

#include <Eigen/Core>
#include <string>

#include "core/enum_names.h"

namespace mfdc {

enum class InputHold {
  kZeroOrderHold,  // u(t) = u_i on [t_i, t_{i+1})
  kLinear,         // u(t) = u_i + (t - t_i) (u_{i+1} - u_i) / h on [t_i, t_{i+1}]
  kCubic,          // on [t_i, t_{i+1}] the cubic through u_{i-1} .. u_{i+2} (the quadratic through
                   // the three nearest samples at the ends of a stretch)
  kAuto,           // kZeroOrderHold when every input is piecewise constant (DetectInputHold), else kCubic
};

template <>
struct EnumNames<InputHold> {
  static constexpr EnumName<InputHold> kTable[] = {
      {InputHold::kZeroOrderHold, "zoh"}, {InputHold::kLinear, "linear"}, {InputHold::kCubic, "cubic"},
      {InputHold::kAuto, "auto"}};
};

/// An input column counts as piecewise constant when at least this fraction of its increments
/// u_{i+1} - u_i are exactly zero: a held input sampled faster than it switches repeats its value,
/// a sampled smooth signal almost never does.
constexpr double kPiecewiseConstantFraction = 0.5;

/// Fraction of exactly zero increments of each input (U is m x k; k values, 1 for m < 2).
Eigen::VectorXd ZeroIncrementFraction(const Eigen::Ref<const Eigen::MatrixXd>& U);

/// The hold of `requested`, kAuto resolved: kZeroOrderHold when every input has a zero-increment
/// fraction >= kPiecewiseConstantFraction (or there is no input), else kCubic.
InputHold ResolveInputHold(InputHold requested, const Eigen::Ref<const Eigen::MatrixXd>& U);

}  // namespace mfdc
