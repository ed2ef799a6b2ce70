#pragma once
// The one place where mfdc threads: a parallel loop over [begin, end) on OpenMP. Everything else
// calls this, so the threading policy (and a future non-OpenMP backend) lives here.

#include <atomic>
#include <cstdint>
#include <type_traits>

namespace mfdc {

/// Number of threads parallel_for uses (OpenMP's default unless SetThreadCount was called).
int ThreadCount();
/// Sets the thread count for later parallel_for calls; n <= 0 restores the default.
void SetThreadCount(int n);

namespace detail {
void ParallelForImpl(std::int64_t begin, std::int64_t end, bool dynamic, std::int64_t serial_below, void* ctx,
                      void (*call)(void*, std::int64_t));
}

/// Calls body(i) for every i in [begin, end), in parallel. `dynamic` schedules iterations one at a
/// time (for uneven work such as logs of different sizes); otherwise contiguous blocks are used.
/// Loops shorter than `serial_below` run on the calling thread: starting a parallel region costs
/// microseconds, more than a few thousand cheap iterations. Exceptions must not escape body
/// (catch and record them per index).
template <typename Body>
void parallel_for(std::int64_t begin, std::int64_t end, Body&& body, bool dynamic = false, std::int64_t serial_below = 2) {
  auto call = [](void* ctx, std::int64_t i) { (*static_cast<std::remove_reference_t<Body>*>(ctx))(i); };
  detail::ParallelForImpl(begin, end, dynamic, serial_below, const_cast<void*>(static_cast<const void*>(&body)), call);
}

/// parallel_for over a body that may throw: every i runs; when some throw, the lowest such i is run
/// again on the calling thread afterwards, so its exception (and message) reaches the caller
/// whatever the thread count, and no two threads write one error slot. The body must give the
/// same result when run twice for an index that throws.
template <typename Body>
void parallel_for_rethrowing(std::int64_t begin, std::int64_t end, Body&& body, bool dynamic = false,
                             std::int64_t serial_below = 2) {
  std::atomic<std::int64_t> first_failed(end);
  parallel_for(begin, end, [&](std::int64_t i) {
    try {
      body(i);
    } catch (...) {
      std::int64_t seen = first_failed.load();
      while (i < seen && !first_failed.compare_exchange_weak(seen, i)) {
      }
    }
  }, dynamic, serial_below);
  if (first_failed.load() < end) body(first_failed.load());
}

}  // namespace mfdc
