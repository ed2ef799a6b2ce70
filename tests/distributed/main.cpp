// GoogleTest under MPI: every rank runs every test; a test's collective calls pair up across ranks.
#include <gtest/gtest.h>

#include "distributed/mpi_context.h"

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  mfdc::MpiContext::Initialize(&argc, &argv);
  const int failed = RUN_ALL_TESTS();
  // A failure on any rank fails the run on every rank.
  const int any = static_cast<int>(mfdc::MpiContext::AllreduceMax(static_cast<std::int64_t>(failed != 0)));
  mfdc::MpiContext::Finalize();
  return any;
}
