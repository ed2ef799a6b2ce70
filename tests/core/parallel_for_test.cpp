// parallel_for's schedules: every iteration exactly once, and the balanced schedule's hand-over of
// a held-up thread's iterations.
#include "core/parallel_for.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <set>
#include <thread>
#include <vector>

namespace mfdc {
namespace {

TEST(ParallelFor, EveryScheduleRunsEachIterationOnce) {
  // 20 threads: more than the balanced schedule keeps on the stack (its shares then on the heap).
  for (int threads : {1, 2, 3, 5, 20}) {
    const ThreadCountScope scope(threads);
    for (std::int64_t n : {0, 1, 2, 3, 7, 64, 129, 1000, 100003}) {
      const std::int64_t begin = 11;
      for (int schedule = 0; schedule < 3; ++schedule) {
        std::vector<std::atomic<int>> runs(static_cast<size_t>(n));
        auto body = [&](std::int64_t i) {
          ASSERT_GE(i, begin);
          ASSERT_LT(i, begin + n);
          runs[static_cast<size_t>(i - begin)].fetch_add(1);
        };
        if (schedule == 2) {
          parallel_for_balanced(begin, begin + n, body);
        } else {
          parallel_for(begin, begin + n, body, schedule == 1);
        }
        std::int64_t wrong = 0;
        for (const auto& r : runs) wrong += r.load() != 1;
        EXPECT_EQ(wrong, 0) << "threads " << threads << ", n " << n << ", schedule " << schedule;
      }
    }
  }
}

// The first iteration holds its thread up far longer than the rest of the loop takes: on the
// balanced schedule the other thread takes over the rest of that thread's share (from its back);
// on the static one they would all wait for it. The other iterations take a millisecond each, so
// the first thread has begun (with iteration 0, the front of its share) before the other is done
// with its own share.
TEST(ParallelFor, BalancedScheduleHandsOverTheIterationsOfAHeldUpThread) {
  const ThreadCountScope scope(2);
  const std::int64_t n = 64;
  std::vector<std::thread::id> ran_on(static_cast<size_t>(n));
  parallel_for_balanced(0, n, [&](std::int64_t i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(i == 0 ? 500 : 1));
    ran_on[static_cast<size_t>(i)] = std::this_thread::get_id();
  });
  // Iterations 0 .. 31 are the first thread's share, taken one at a time (a 64th of 32 rounds up
  // to 1): all but iteration 0 ran on the other thread.
  std::int64_t elsewhere = 0;
  for (std::int64_t i = 1; i < n / 2; ++i) elsewhere += ran_on[static_cast<size_t>(i)] != ran_on[0];
  EXPECT_EQ(elsewhere, n / 2 - 1);
  EXPECT_EQ(std::set<std::thread::id>(ran_on.begin(), ran_on.end()).size(), 2U);
}

}  // namespace
}  // namespace mfdc
