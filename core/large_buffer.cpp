#include "core/large_buffer.h"

#include <sys/mman.h>

#include <cstdlib>
#include <new>

namespace mfdc {

namespace {
constexpr std::size_t kHugePage = std::size_t{2} << 20;
}

LargeBuffer::LargeBuffer(std::size_t size) : size_(size) {
  if (size == 0) return;
  const std::size_t bytes = (size * sizeof(double) + kHugePage - 1) / kHugePage * kHugePage;
  void* p = std::aligned_alloc(kHugePage, bytes);
  if (p == nullptr) throw std::bad_alloc();
  if (bytes >= 2 * kHugePage) madvise(p, bytes, MADV_HUGEPAGE);  // advice only: failure is harmless
  data_.reset(static_cast<double*>(p));
}

void LargeBuffer::Free::operator()(double* p) const { std::free(p); }

}  // namespace mfdc
