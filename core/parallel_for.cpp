#include "core/parallel_for.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <span>
#include <vector>

namespace mfdc {

namespace {
int g_threads = 0;  // 0: OpenMP's default

// One thread's share of a balanced loop (parallel_for_balanced): the iterations [next, last) not
// yet taken, one atomic word (next in the high 32 bits, last in the low 32, both relative to the
// loop's begin), so that its owner, taking from the front, and a thief, taking from the back,
// never take the same iterations. Both take `chunk` at a time (the last ones fewer): a 64th of a
// share, so that loops over single agents do not pay an atomic operation each.
struct alignas(64) Share {
  std::atomic<std::uint64_t> bounds;
};
constexpr std::uint64_t kLow = 0xffffffffU;
// Iterations not yet taken of a share whose bounds are b.
std::uint64_t Left(std::uint64_t b) { return (b >> 32) < (b & kLow) ? (b & kLow) - (b >> 32) : 0; }

// Takes the first min(chunk, left) iterations of share into [*lo, *hi); false when none are left.
bool TakeFront(Share& share, std::uint64_t chunk, std::int64_t* lo, std::int64_t* hi) {
  std::uint64_t b = share.bounds.load(std::memory_order_relaxed);
  while (Left(b) > 0) {
    const std::uint64_t take = std::min(chunk, Left(b));
    if (share.bounds.compare_exchange_weak(b, b + (take << 32), std::memory_order_relaxed)) {
      *lo = static_cast<std::int64_t>(b >> 32);
      *hi = *lo + static_cast<std::int64_t>(take);
      return true;
    }
  }
  return false;
}

// Takes the last min(chunk, left) iterations of the share with the most left; false when all
// shares are done.
bool TakeBack(std::span<Share> shares, std::uint64_t chunk, std::int64_t* lo, std::int64_t* hi) {
  for (;;) {
    Share* most = nullptr;
    std::uint64_t most_left = 0;
    for (Share& share : shares) {
      const std::uint64_t left = Left(share.bounds.load(std::memory_order_relaxed));
      if (left > most_left) most_left = left, most = &share;
    }
    if (most == nullptr) return false;
    std::uint64_t b = most->bounds.load(std::memory_order_relaxed);
    if (Left(b) == 0) continue;
    const std::uint64_t take = std::min(chunk, Left(b));
    if (most->bounds.compare_exchange_weak(b, b - take, std::memory_order_relaxed)) {
      *hi = static_cast<std::int64_t>(b & kLow);
      *lo = *hi - static_cast<std::int64_t>(take);
      return true;
    }
  }
}
}  // namespace

int ThreadCount() { return g_threads > 0 ? g_threads : omp_get_max_threads(); }
void SetThreadCount(int n) { g_threads = n > 0 ? n : 0; }

namespace detail {
void ParallelForImpl(std::int64_t begin, std::int64_t end, Schedule schedule, std::int64_t serial_below, void* ctx,
                      void (*call)(void*, std::int64_t)) {
  const int threads = ThreadCount();
  const std::int64_t n = end - begin;
  if (n < std::max<std::int64_t>(serial_below, 2) || threads == 1 || omp_in_parallel()) {
    for (std::int64_t i = begin; i < end; ++i) call(ctx, i);
    return;
  }
  if (schedule == Schedule::kDynamic) {
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
    for (std::int64_t i = begin; i < end; ++i) call(ctx, i);
    return;
  }
  if (schedule == Schedule::kStatic || n >= (std::int64_t{1} << 32)) {  // (the shares' bounds are 32 bits)
#pragma omp parallel for schedule(static) num_threads(threads)
    for (std::int64_t i = begin; i < end; ++i) call(ctx, i);
    return;
  }
  // The shares on the stack for up to kStackShares threads, so that a loop costs no allocation.
  constexpr int kStackShares = 16;
  std::array<Share, kStackShares> on_stack;
  std::vector<Share> on_heap(threads > kStackShares ? static_cast<size_t>(threads) : 0);
  const std::span<Share> shares(on_heap.empty() ? on_stack.data() : on_heap.data(), static_cast<size_t>(threads));
  for (int t = 0; t < threads; ++t) {
    const auto lo = static_cast<std::uint64_t>(n * t / threads), hi = static_cast<std::uint64_t>(n * (t + 1) / threads);
    shares[static_cast<size_t>(t)].bounds.store(lo << 32 | hi, std::memory_order_relaxed);
  }
  const std::uint64_t chunk = std::max<std::uint64_t>(1, static_cast<std::uint64_t>(n / threads / 64));
#pragma omp parallel num_threads(threads)
  {
    Share& mine = shares[static_cast<size_t>(omp_get_thread_num())];
    std::int64_t lo, hi;
    while (TakeFront(mine, chunk, &lo, &hi)) {
      for (std::int64_t i = lo; i < hi; ++i) call(ctx, begin + i);
    }
    while (TakeBack(shares, chunk, &lo, &hi)) {
      for (std::int64_t i = lo; i < hi; ++i) call(ctx, begin + i);
    }
  }
}
}  // namespace detail

}  // namespace mfdc
