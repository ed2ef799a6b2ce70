// The name tables of the solvers' enums (core/enum_names.h).
#include <gtest/gtest.h>

#include "solvers/ensemble.h"
#include "solvers/joint_regression.h"
#include "solvers/lmi.h"
#include "solvers/penalized_regression.h"
#include "solvers/riccati.h"
#include "solvers/sindy.h"
#include "solvers/stlsq.h"
#include "solvers/trajectory_refinement.h"
#include "tests/test_support.h"

namespace mfdc {
namespace {

TEST(EnumNames, SolverTablesRoundTrip) {
  test::ExpectNameTableRoundTrips<DerivativeMethod>();
  test::ExpectNameTableRoundTrips<Formulation>();
  test::ExpectNameTableRoundTrips<SparseOptimizer>();
  test::ExpectNameTableRoundTrips<RegressionTarget>();
  test::ExpectNameTableRoundTrips<LeastSquaresBackend>();
  test::ExpectNameTableRoundTrips<JointSolver>();
  test::ExpectNameTableRoundTrips<EnsembleCoefficients>();
  test::ExpectNameTableRoundTrips<PenalizedMethod>();
  test::ExpectNameTableRoundTrips<PenalizedSolver>();
  test::ExpectNameTableRoundTrips<RiccatiStatus>();
  test::ExpectNameTableRoundTrips<SdpTermination>();
  test::ExpectNameTableRoundTrips<TrajectoryRefinementSummary::Status>();
  test::ExpectNameTableRoundTrips<StlsqSummary::Status>();
  test::ExpectNameTableRoundTrips<PenalizedSummary::Status>();
}

// The sparse optimizers the identification takes by name include every penalized method, under
// the same name, so --optimizer and the penalized solver's own messages agree.
TEST(EnumNames, EveryPenalizedMethodIsAnOptimizerOfTheSameName) {
  for (const auto& entry : EnumNames<PenalizedMethod>::kTable) {
    EXPECT_TRUE(FindEnum<SparseOptimizer>(entry.name).has_value()) << entry.name;
  }
}

}  // namespace
}  // namespace mfdc
