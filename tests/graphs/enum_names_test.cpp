// The name tables of the graph layer's enums (core/enum_names.h).
#include <gtest/gtest.h>

#include "graphs/consensus_design.h"
#include "graphs/laplacian_spectrum.h"
#include "graphs/linear_network.h"
#include "tests/test_support.h"

namespace mfdc {
namespace {

TEST(EnumNames, GraphTablesRoundTrip) {
  test::ExpectNameTableRoundTrips<Protocol>();
  test::ExpectNameTableRoundTrips<GainDesignMethod>();
  test::ExpectNameTableRoundTrips<Integrator>();
  test::ExpectNameTableRoundTrips<SpectrumMethod>();
  // kGiven is chosen by giving gains, never by name.
  EXPECT_FALSE(FindEnum<GainDesignMethod>("given").has_value());
  EXPECT_EQ(ParseEnum<Integrator>("dp45", "--integrator"), Integrator::kDormandPrince45);
  EXPECT_THROW(ParseEnum<Integrator>("rk45", "--integrator"), InputError);
}

}  // namespace
}  // namespace mfdc
