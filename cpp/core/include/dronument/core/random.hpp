// SPDX-License-Identifier: BSD-3-Clause
// Seeded random numbers that are identical on every platform for a seed (the standard
// library's distributions are implementation-defined; the engine's raw output is not).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

namespace dronument {

/// The 64-bit Mersenne Twister (MT19937-64), the same sequence as std::mt19937_64 for a seed.
/// Its state is regenerated without branches, which matters when millions of draws are made.
class Mt19937_64 {
 public:
  explicit Mt19937_64(uint64_t seed) {
    state_[0] = seed;
    for (size_t i = 1; i < kN; ++i)
      state_[i] = 6364136223846793005ULL * (state_[i - 1] ^ (state_[i - 1] >> 62)) + i;
    next_ = kN;
  }
  uint64_t operator()() {
    if (next_ >= kN) regenerate();
    uint64_t y = state_[next_++];
    y ^= (y >> 29) & 0x5555555555555555ULL;
    y ^= (y << 17) & 0x71D67FFFEDA60000ULL;
    y ^= (y << 37) & 0xFFF7EEE000000000ULL;
    return y ^ (y >> 43);
  }

 private:
  static constexpr size_t kN = 312, kM = 156;
  static uint64_t twist(uint64_t upper_of, uint64_t lower_of, uint64_t far) {
    const uint64_t y = (upper_of & ~0x7FFFFFFFULL) | (lower_of & 0x7FFFFFFFULL);
    return far ^ (y >> 1) ^ ((0 - (y & 1u)) & 0xB5026F5AA96619E9ULL);
  }
  void regenerate() {
    for (size_t i = 0; i < kN - kM; ++i)
      state_[i] = twist(state_[i], state_[i + 1], state_[i + kM]);
    for (size_t i = kN - kM; i < kN - 1; ++i)
      state_[i] = twist(state_[i], state_[i + 1], state_[i + kM - kN]);
    state_[kN - 1] = twist(state_[kN - 1], state_[0], state_[kM - 1]);
    next_ = 0;
  }
  std::array<uint64_t, kN> state_{};
  size_t next_ = kN;
};

class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(seed) {}
  /// Uniform in [0, 1).
  double uniform() { return double(engine_() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  bool chance(double p) { return uniform() < p; }
  /// Standard normal (Marsaglia's polar method: each accepted pair of uniforms gives two values).
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u, v, s;
    do {
      u = 2.0 * uniform() - 1.0;
      v = 2.0 * uniform() - 1.0;
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    const double f = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = v * f;
    has_spare_ = true;
    return u * f;
  }
  double normal(double mean, double sigma) { return mean + sigma * normal(); }

 private:
  Mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace dronument
