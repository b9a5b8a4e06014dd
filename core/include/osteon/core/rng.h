// osteon: deterministic random numbers with per-item streams.
//
// No global RNG anywhere. std::uniform_real_distribution and std::normal_distribution are
// implementation-defined, so we define our own transforms: the same seed gives the same bits
// on every platform, and rng_for(seed, i) makes item i's stream independent of thread scheduling.
#pragma once

#include <cmath>
#include <cstdint>

namespace osteon {

/// SplitMix64 finaliser (Steele, Lea, Flood 2014): a bijective 64-bit mixer.
constexpr std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

/// Small, fast, fully specified generator (SplitMix64 stream). Not for cryptography.
class Rng {
 public:
  explicit constexpr Rng(std::uint64_t seed) : state_(seed) {}

  constexpr std::uint64_t next_u64() {
    state_ += 0x9E3779B97F4A7C15ull;
    std::uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, 1): the top 53 bits times 2^-53.
  double uniform01() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform01(); }
  /// Uniform integer in [0, n) (n > 0), by 128-bit multiply (Lemire), bias < 2^-64 * n.
  std::uint64_t below(std::uint64_t n) {
    __extension__ typedef unsigned __int128 u128;  // GCC/Clang builtin; __extension__ silences -Wpedantic
    return static_cast<std::uint64_t>((static_cast<u128>(next_u64()) * n) >> 64);
  }
  /// Standard normal by Box–Muller (one value per call; the sine twin is discarded to keep
  /// the stream position a simple function of the call count).
  double normal() {
    double u1 = uniform01();
    const double u2 = uniform01();
    if (u1 < 0x1.0p-60) u1 = 0x1.0p-60;  // log(0) guard
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586476925 * u2);
  }

 private:
  std::uint64_t state_;
};

/// The generator of item `index` in a computation seeded with `seed`: results that use it
/// do not depend on how items are split among threads.
inline Rng rng_for(std::uint64_t seed, std::uint64_t index) {
  return Rng(splitmix64(seed ^ splitmix64(index + 0x632BE59BD9B4E019ull)));
}

}  // namespace osteon
