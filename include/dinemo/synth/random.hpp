#pragma once
/// \file
/// A small, fully specified random generator for the simulators.
///
/// std::uniform_real_distribution and std::normal_distribution are implementation-defined, so two
/// standard libraries give different datasets from one seed. The simulators use this generator
/// instead: SplitMix64 (Steele, Lea, Flood 2014) for the bits, 53-bit uniforms, Box–Muller normals.
/// Every image of a dataset draws from its own stream Rng(seed, index), so image i does not depend
/// on how many images come before or after it.

#include <cmath>
#include <cstdint>
#include <numbers>

#include "dinemo/core/error.hpp"

namespace dinemo::synth {

class Rng {
 public:
  /// Stream `stream` of seed `seed`; different (seed, stream) pairs give unrelated sequences.
  explicit Rng(std::uint64_t seed, std::uint64_t stream = 0)
      : state_(Mix(seed ^ Mix(stream + 0x632BE59BD9B4E019ull))) {}

  /// 64 uniformly distributed bits.
  std::uint64_t NextU64() {
    state_ += 0x9E3779B97F4A7C15ull;
    return Mix(state_);
  }
  /// Uniform in [0, 1) with 53 random bits.
  double Uniform() { return static_cast<double>(NextU64() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  /// Uniform integer in [0, n) (n > 0); Lemire's multiply-shift, bias below 2^-32 for n < 2^32.
  std::uint32_t UniformInt(std::uint32_t n) {
    DINEMO_CHECK(n > 0, "Rng::UniformInt: n must be positive");
    return static_cast<std::uint32_t>(((NextU64() >> 32) * n) >> 32);
  }
  bool Bernoulli(double p) { return Uniform() < p; }
  /// Standard normal (Box–Muller; the second value of each pair is kept for the next call).
  double Normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = 1.0 - Uniform();  // (0, 1]: log stays finite
    const double u2 = Uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * std::numbers::pi * u2);
    has_spare_ = true;
    return r * std::cos(2.0 * std::numbers::pi * u2);
  }
  double Normal(double mean, double sd) { return mean + sd * Normal(); }
  /// Normal(mean, sd) clipped to [lo, hi] by rejection (falls back to clamping after 64 tries,
  /// so a window far in the tail still terminates).
  double TruncatedNormal(double mean, double sd, double lo, double hi) {
    for (int i = 0; i < 64; ++i) {
      const double x = Normal(mean, sd);
      if (x >= lo && x <= hi) return x;
    }
    return std::fmin(hi, std::fmax(lo, mean));
  }

  /// The SplitMix64 finaliser (a bijection of 64-bit words with good avalanche).
  static constexpr std::uint64_t Mix(std::uint64_t z) {
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }

 private:
  std::uint64_t state_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace dinemo::synth
