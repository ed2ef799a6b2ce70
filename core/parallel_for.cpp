#include "core/parallel_for.h"

#include <omp.h>

#include <algorithm>

namespace mfdc {

namespace {
int g_threads = 0;  // 0: OpenMP's default
}

int ThreadCount() { return g_threads > 0 ? g_threads : omp_get_max_threads(); }
void SetThreadCount(int n) { g_threads = n > 0 ? n : 0; }

namespace detail {
void ParallelForImpl(std::int64_t begin, std::int64_t end, bool dynamic, std::int64_t serial_below, void* ctx,
                      void (*call)(void*, std::int64_t)) {
  const int threads = ThreadCount();
  if (end - begin < std::max<std::int64_t>(serial_below, 2) || threads == 1 || omp_in_parallel()) {
    for (std::int64_t i = begin; i < end; ++i) call(ctx, i);
    return;
  }
  if (dynamic) {
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
    for (std::int64_t i = begin; i < end; ++i) call(ctx, i);
  } else {
#pragma omp parallel for schedule(static) num_threads(threads)
    for (std::int64_t i = begin; i < end; ++i) call(ctx, i);
  }
}
}  // namespace detail

}  // namespace mfdc
