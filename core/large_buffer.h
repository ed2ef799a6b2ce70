#pragma once
// A buffer of doubles for the state vectors of large networks: from a 2 MiB boundary and, from
// 4 MiB up, backed by transparent huge pages where the kernel offers them (madvise). A network step
// gathers the states of random neighbours (the rewired edges of a small world); with 4 KiB pages
// nearly every such load also misses the TLB, and the page walks, not the bytes, then bound the
// step.
//
// Staggered starts: a pass that reads one stage vector around agent i (the stencil's i - 3 ..
// i + 3) while it writes another at agent i is slower when the two share their address bits
// below 4 KiB, as a load whose low 12 bits match a store still in flight waits for it (4 KiB
// aliasing). Vectors from 2 MiB boundaries all match. Buffer `stagger` k starts k x
// kStaggerBytes (mod 4 KiB) past its boundary, and the vectors one pass takes together are given
// different k (graphs/network_simulation.cpp). Starts 4 KiB apart would not do: their low bits
// still match. The measured gain is in docs/performance.md (Choices behind the kernels).

#include <cstddef>
#include <memory>

namespace mfdc {

class LargeBuffer {
 public:
  /// 17 cache lines: the starts of k = 0..3 are at least 832 bytes apart mod 4 KiB, of k = 0..9
  /// at least 256.
  static constexpr std::size_t kStaggerBytes = 1088;

  LargeBuffer() = default;
  /// `size` doubles (uninitialized), starting stagger x kStaggerBytes (mod 4096) past a 2 MiB
  /// boundary (stagger >= 0).
  explicit LargeBuffer(std::size_t size, int stagger = 0);
  /// The same buffer with every value set to `value` (first touched by the calling thread).
  static LargeBuffer Filled(std::size_t size, double value, int stagger = 0);
  double* data() { return data_.get(); }
  const double* data() const { return data_.get(); }
  std::size_t size() const { return size_; }
  double& operator[](std::size_t i) { return data_[i]; }
  double operator[](std::size_t i) const { return data_[i]; }

 private:
  struct Free {
    std::size_t offset;  // bytes from the allocation's start to data()
    void operator()(double* p) const;
  };
  std::unique_ptr<double[], Free> data_;
  std::size_t size_ = 0;
};

}  // namespace mfdc
