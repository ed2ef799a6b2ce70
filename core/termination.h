#pragma once
// How a solver stopped, in one vocabulary for every solver (after Ceres's TerminationType).
//
// Each solver's *Summary has the same shape:
//   status         the solver's own detail: which test held, which limit was hit, what failed
//   termination()  that status as one of the three kinds below
//   ok()           termination() != kFailure: there is a result to use
//   message        what happened, in words (empty or a one-line account on success)
// and the solver's figures beside them. A caller that only needs to know whether to go on reads
// ok(); one that reports reads termination() and message; one that acts on the reason reads status.


#include "core/enum_names.h"

namespace mfdc {

enum class Termination {
  kSuccess,        // the solver's own test held (converged, solved, assembled)
  kNoConvergence,  // an iteration limit stopped it; the result is its last iterate, usable with care
  kFailure,        // no usable result (rank deficient, not stabilizable, diverged, ...)
};
template <>
struct EnumNames<Termination> {
  static constexpr EnumName<Termination> kTable[] = {{Termination::kSuccess, "success"},
                                                     {Termination::kNoConvergence, "no-convergence"},
                                                     {Termination::kFailure, "failure"}};
};

/// The worse of two terminations: kFailure over kNoConvergence over kSuccess (what a run of
/// several solves reports for the whole).
constexpr Termination Worse(Termination a, Termination b) {
  const auto rank = [](Termination t) { return t == Termination::kFailure ? 2 : t == Termination::kNoConvergence ? 1 : 0; };
  return rank(a) >= rank(b) ? a : b;
}

}  // namespace mfdc
