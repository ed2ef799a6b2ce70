#include "core/termination.h"

#include <gtest/gtest.h>

#include "tests/test_support.h"

namespace mfdc {
namespace {

TEST(Termination, WorseRanksFailureOverNoConvergenceOverSuccess) {
  constexpr Termination kAll[] = {Termination::kSuccess, Termination::kNoConvergence, Termination::kFailure};
  // The expected worse of (row, column), in kAll's order.
  constexpr Termination kWorse[3][3] = {
      {Termination::kSuccess, Termination::kNoConvergence, Termination::kFailure},
      {Termination::kNoConvergence, Termination::kNoConvergence, Termination::kFailure},
      {Termination::kFailure, Termination::kFailure, Termination::kFailure}};
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      EXPECT_EQ(Worse(kAll[a], kAll[b]), kWorse[a][b]) << NameOf(kAll[a]) << " vs " << NameOf(kAll[b]);
  test::ExpectNameTableRoundTrips<Termination>();
}

}  // namespace
}  // namespace mfdc
