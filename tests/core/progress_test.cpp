#include "core/progress.h"

#include <gtest/gtest.h>

#include "core/parallel_for.h"

namespace mfdc {
namespace {

TEST(Progress, StageResetsTheFractionAndCountsStages) {
  BeginProgressStage("reading");
  const ProgressSnapshot first = CurrentProgress();
  EXPECT_EQ(first.stage, "reading");
  EXPECT_LT(first.fraction, 0);
  ReportProgress(0.25);
  EXPECT_DOUBLE_EQ(CurrentProgress().fraction, 0.25);
  ReportProgress(7);  // clamped
  EXPECT_DOUBLE_EQ(CurrentProgress().fraction, 1.0);
  BeginProgressStage("smoothing");
  const ProgressSnapshot second = CurrentProgress();
  EXPECT_EQ(second.stage, "smoothing");
  EXPECT_LT(second.fraction, 0);
  EXPECT_EQ(second.stage_serial, first.stage_serial + 1);
}

TEST(Progress, CounterReachesOneFromManyThreads) {
  constexpr std::int64_t kItems = 1000;
  ProgressCounter counter("items", kItems);
  parallel_for(0, kItems - 1, [&](std::int64_t) { counter.Done(); });
  // Threads race to report, so the fraction shown may lag; it never runs ahead.
  const double shown = CurrentProgress().fraction;
  EXPECT_GT(shown, 0);
  EXPECT_LE(shown, static_cast<double>(kItems - 1) / kItems);
  counter.Done();
  EXPECT_DOUBLE_EQ(CurrentProgress().fraction, 1.0);
}

}  // namespace
}  // namespace mfdc
