#include "core/large_buffer.h"

#include <sys/mman.h>

#include <algorithm>
#include <cassert>
#include <cstdlib>
#include <new>

namespace mfdc {

namespace {
constexpr std::size_t kHugePage = std::size_t{2} << 20;
}

LargeBuffer::LargeBuffer(std::size_t size, int stagger) : size_(size) {
  assert(stagger >= 0);
  if (size == 0) return;
  const std::size_t offset = static_cast<std::size_t>(stagger) * kStaggerBytes % 4096;
  const std::size_t bytes = (offset + size * sizeof(double) + kHugePage - 1) / kHugePage * kHugePage;
  void* p = std::aligned_alloc(kHugePage, bytes);
  if (p == nullptr) throw std::bad_alloc();
  if (bytes >= 2 * kHugePage) madvise(p, bytes, MADV_HUGEPAGE);  // advice only: failure is harmless
  data_ = std::unique_ptr<double[], Free>(reinterpret_cast<double*>(static_cast<char*>(p) + offset), Free{offset});
}

LargeBuffer LargeBuffer::Filled(std::size_t size, double value, int stagger) {
  LargeBuffer b(size, stagger);
  std::fill(b.data(), b.data() + size, value);
  return b;
}

void LargeBuffer::Free::operator()(double* p) const { std::free(reinterpret_cast<char*>(p) - offset); }

}  // namespace mfdc
