#pragma once
// A buffer of doubles for the state vectors of large networks: 2 MiB aligned and, from 4 MiB up,
// backed by transparent huge pages where the kernel offers them (madvise). A network step gathers
// the states of random neighbours (the rewired edges of a small world); with 4 KiB pages nearly
// every such load also misses the TLB, and the page walks, not the bytes, then bound the step.

#include <cstddef>
#include <memory>

namespace mfdc {

class LargeBuffer {
 public:
  LargeBuffer() = default;
  explicit LargeBuffer(std::size_t size);
  double* data() { return data_.get(); }
  const double* data() const { return data_.get(); }
  std::size_t size() const { return size_; }
  double& operator[](std::size_t i) { return data_[i]; }
  double operator[](std::size_t i) const { return data_[i]; }

 private:
  struct Free {
    void operator()(double* p) const;
  };
  std::unique_ptr<double[], Free> data_;
  std::size_t size_ = 0;
};

}  // namespace mfdc
