#pragma once
// Counter-based random numbers: a value is a pure function of (seed, indices), so any draw can be
// made on its own, in any order, on any thread, and reproduces on any machine.

#include <cstdint>

namespace mfdc {

/// The splitmix64 finalizer: a bijective mix of 64 bits; chain it over the indices of a draw,
/// e.g. SplitMix64(SplitMix64(seed) ^ index).
inline std::uint64_t SplitMix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

}  // namespace mfdc
