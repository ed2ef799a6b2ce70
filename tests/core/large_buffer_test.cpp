// LargeBuffer's staggered starts: where each stagger puts data() within its 4 KiB page, that the
// staggers a pass takes together keep their distance there, and that the whole buffer is usable
// from its staggered start (the sanitizer build checks the accesses and the free).
#include "core/large_buffer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>

namespace mfdc {
namespace {

std::uintptr_t PageOffset(const LargeBuffer& b) { return reinterpret_cast<std::uintptr_t>(b.data()) % 4096; }

TEST(LargeBuffer, EachStaggerStartsAtItsOffsetWithinThePage) {
  for (int stagger = 0; stagger < 12; ++stagger) {
    // 5 MiB: above the 4 MiB from which the buffer asks for huge pages.
    const LargeBuffer b(std::size_t{5} << 17, stagger);
    EXPECT_EQ(PageOffset(b), stagger * LargeBuffer::kStaggerBytes % 4096) << "stagger " << stagger;
    EXPECT_EQ(reinterpret_cast<std::uintptr_t>(b.data()) % 64, 0U) << "stagger " << stagger;
  }
}

TEST(LargeBuffer, StaggersTakenTogetherStayApartWithinThePage) {
  // Distance mod 4 KiB between every two of staggers 0..count-1, the smaller way round.
  auto closest = [](int count) {
    std::uintptr_t least = 4096;
    for (int a = 0; a < count; ++a) {
      for (int b = a + 1; b < count; ++b) {
        const LargeBuffer x(1024, a), y(1024, b);
        const std::uintptr_t d = (PageOffset(x) + 4096 - PageOffset(y)) % 4096;
        least = std::min(least, std::min(d, 4096 - d));
      }
    }
    return least;
  };
  EXPECT_GE(closest(4), 832U);   // RK4's y, ya, yb, acc; Taylor's y, sum, v0, v1
  EXPECT_GE(closest(10), 256U);  // dp45's y, k1..k7, ya, yb
}

TEST(LargeBuffer, TheWholeBufferIsUsableFromItsStart) {
  for (int stagger : {0, 3, 9}) {
    LargeBuffer b((std::size_t{4} << 17) + 3, stagger);  // a partial last page
    for (std::size_t i = 0; i < b.size(); ++i) b[i] = static_cast<double>(i);
    double sum = 0;
    for (std::size_t i = 0; i < b.size(); ++i) sum += b[i];
    const double n = static_cast<double>(b.size());
    EXPECT_EQ(sum, n * (n - 1) / 2) << "stagger " << stagger;
  }
  const LargeBuffer empty(0, 5);
  EXPECT_EQ(empty.data(), nullptr);
  EXPECT_EQ(empty.size(), 0U);
}

}  // namespace
}  // namespace mfdc
