#pragma once
// The one place where mfdc threads: a parallel loop over [begin, end) on OpenMP. Everything else
// calls this, so the threading policy (and a future non-OpenMP backend) lives here.

#include <atomic>
#include <cstdint>

namespace mfdc {

/// Number of threads parallel_for uses (OpenMP's default unless SetThreadCount was called).
int ThreadCount();
/// Sets the thread count for later parallel_for calls; n <= 0 restores the default.
void SetThreadCount(int n);

/// Sets the thread count for one scope and restores the default after (tests and benchmarks).
class ThreadCountScope {
 public:
  explicit ThreadCountScope(int threads) { SetThreadCount(threads); }
  ~ThreadCountScope() { SetThreadCount(0); }
  ThreadCountScope(const ThreadCountScope&) = delete;
  ThreadCountScope& operator=(const ThreadCountScope&) = delete;
};

namespace detail {
enum class Schedule { kStatic, kDynamic, kBalanced };
void ParallelForImpl(std::int64_t begin, std::int64_t end, Schedule schedule, std::int64_t serial_below, void* ctx,
                      void (*call)(void*, std::int64_t));
// ParallelForImpl on a body of any type, through a plain function pointer.
template <typename Body>
void ParallelFor(std::int64_t begin, std::int64_t end, Schedule schedule, std::int64_t serial_below, Body& body) {
  auto call = [](void* ctx, std::int64_t i) { (*static_cast<Body*>(ctx))(i); };
  ParallelForImpl(begin, end, schedule, serial_below, const_cast<void*>(static_cast<const void*>(&body)), call);
}
}  // namespace detail

/// Calls body(i) for every i in [begin, end), in parallel. `dynamic` schedules iterations one at a
/// time (for uneven work such as logs of different sizes); otherwise contiguous blocks are used.
/// Loops shorter than `serial_below` run on the calling thread: starting a parallel region costs
/// microseconds, more than a few thousand cheap iterations. Exceptions must not escape body
/// (catch and record them per index).
template <typename Body>
void parallel_for(std::int64_t begin, std::int64_t end, Body&& body, bool dynamic = false, std::int64_t serial_below = 2) {
  detail::ParallelFor(begin, end, dynamic ? detail::Schedule::kDynamic : detail::Schedule::kStatic, serial_below, body);
}

/// Calls body(start, count) in parallel for the blocks of `block` consecutive indices (the last
/// one shorter) that cover [0, size): a loop whose per-index work is too small to schedule one
/// index at a time, and whose blocks are always the same whatever the thread count.
template <typename Body>
void parallel_for_blocks(std::int64_t size, std::int64_t block, Body&& body) {
  parallel_for(0, (size + block - 1) / block, [&](std::int64_t b) {
    const std::int64_t start = b * block;
    body(start, size - start < block ? size - start : block);
  });
}

/// parallel_for for the passes of a large network, iterations of equal work that each stream
/// memory: each thread takes a contiguous share front to back, as the static schedule does (so
/// the prefetchers follow one stream per array), and a thread done with its share takes the
/// others' last iterations, a 64th of a share at a time. A thread that the machine holds up then
/// does not keep the others waiting at the loop's end (bench: NetworkRk4Step/1000000 and
/// NetworkEvaluation, against the static schedule). Its shares live on the stack for up to 16
/// threads, so a call allocates nothing.
template <typename Body>
void parallel_for_balanced(std::int64_t begin, std::int64_t end, Body&& body, std::int64_t serial_below = 2) {
  detail::ParallelFor(begin, end, detail::Schedule::kBalanced, serial_below, body);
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
