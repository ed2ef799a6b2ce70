#include "core/excitation.h"

#include <fmt/format.h>

#include <numbers>

#include "core/counter_random.h"
#include "core/error.h"
#include "core/parallel_for.h"

namespace mfdc {

namespace {
// The hash of one component's draw, and a uniform number in [0, 1) from 53 of its bits.
std::uint64_t MultisineKey(std::uint64_t seed, Eigen::Index agent, int input, int component, std::uint64_t draw) {
  std::uint64_t z = SplitMix64(seed);
  z = SplitMix64(z ^ static_cast<std::uint64_t>(agent));
  z = SplitMix64(z ^ static_cast<std::uint64_t>(input));
  z = SplitMix64(z ^ static_cast<std::uint64_t>(component));
  return SplitMix64(z ^ draw);
}
double MultisineUniform(std::uint64_t bits) { return static_cast<double>(bits >> 11) * 0x1.0p-53; }
}  // namespace

bool MultisineExcitation::IsValid(std::string* error) const {
  if (!(amplitude >= 0 && std::isfinite(amplitude))) {
    return Refuse(error, fmt::format("MultisineExcitation::amplitude = {}: expected a finite RMS amplitude >= 0", amplitude));
  }
  if (components < 1 || components > 1000) {
    return Refuse(error, fmt::format("MultisineExcitation::components = {}: expected 1..1000 sines", components));
  }
  if (!(min_frequency > 0 && std::isfinite(min_frequency) && max_frequency >= min_frequency && std::isfinite(max_frequency))) {
    return Refuse(error, fmt::format("MultisineExcitation::min_frequency, max_frequency = {},{}: expected frequencies 0 < min <= max (finite, rad/s)", min_frequency,
                            max_frequency));
  }
  return true;
}

double MultisineExcitation::Frequency(Eigen::Index agent, int input, int component) const {
  const double u = MultisineUniform(MultisineKey(seed, agent, input, component, 1));
  return min_frequency * std::exp(u * std::log(max_frequency / min_frequency));
}

double MultisineExcitation::Phase(Eigen::Index agent, int input, int component) const {
  return 2 * std::numbers::pi * MultisineUniform(MultisineKey(seed, agent, input, component, 2));
}

double MultisineExcitation::Value(Eigen::Index agent, int input, double t) const {
  double v = 0;
  for (int c = 0; c < components; ++c) v += std::sin(Frequency(agent, input, c) * t + Phase(agent, input, c));
  return amplitude * std::sqrt(2.0 / components) * v;
}

MultisineTable::MultisineTable(const MultisineExcitation& e, Eigen::Index num_agents, int num_inputs)
    : N_(num_agents), k_(num_inputs), C_(e.components), scale_(e.amplitude * std::sqrt(2.0 / e.components)) {
  table_.resize(static_cast<size_t>(N_ * k_ * 2 * C_));
  parallel_for(0, N_, [&](std::int64_t i) {
    double* p = table_.data() + i * k_ * 2 * C_;
    for (int r = 0; r < k_; ++r)
      for (int c = 0; c < C_; ++c, p += 2) {
        p[0] = e.Frequency(i, r, c);
        p[1] = e.Phase(i, r, c);
      }
  }, false, 4096);
}

}  // namespace mfdc
