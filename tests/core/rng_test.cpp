#include "osteon/core/rng.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace osteon {
namespace {

TEST(Rng, SameSeedSameStream) {
  Rng a(42), b(42), c(43);
  bool differs = false;
  for (int i = 0; i < 100; ++i) {
    const std::uint64_t x = a.next_u64();
    EXPECT_EQ(x, b.next_u64());
    differs |= x != c.next_u64();
  }
  EXPECT_TRUE(differs);
}

TEST(Rng, KnownSplitMix64Values) {
  // Reference values of SplitMix64 seeded with 0 (Vigna's splitmix64.c): fixed bits on every platform.
  Rng rng(0);
  EXPECT_EQ(rng.next_u64(), 0xE220A8397B1DCDAFull);
  EXPECT_EQ(rng.next_u64(), 0x6E789E6AA1B965F4ull);
  EXPECT_EQ(rng.next_u64(), 0x06C45D188009454Full);
}

TEST(Rng, Uniform01InRangeWithCorrectMoments) {
  Rng rng(7);
  const int n = 200000;
  double sum = 0, sum_sq = 0;
  for (int i = 0; i < n; ++i) {
    const double u = rng.uniform01();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
    sum_sq += u * u;
  }
  const double mean = sum / n;
  EXPECT_NEAR(mean, 0.5, 0.005);                       // SE 0.00065
  EXPECT_NEAR(sum_sq / n - mean * mean, 1.0 / 12, 0.002);
}

TEST(Rng, NormalHasUnitVariance) {
  Rng rng(11);
  const int n = 200000;
  double sum = 0, sum_sq = 0;
  int beyond_3sigma = 0;
  for (int i = 0; i < n; ++i) {
    const double z = rng.normal();
    ASSERT_TRUE(std::isfinite(z));
    sum += z;
    sum_sq += z * z;
    beyond_3sigma += std::abs(z) > 3;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.01);
  EXPECT_NEAR(sum_sq / n, 1.0, 0.015);
  EXPECT_NEAR(beyond_3sigma / static_cast<double>(n), 0.0027, 0.0008);
}

TEST(Rng, BelowStaysInRange) {
  Rng rng(3);
  std::vector<int> counts(7, 0);
  for (int i = 0; i < 70000; ++i) ++counts[rng.below(7)];
  for (int c : counts) EXPECT_NEAR(c, 10000, 500);
}

TEST(Rng, PerItemStreamsAreIndependentOfOrder) {
  // rng_for(seed, i) depends only on (seed, i): drawing items in any order gives the same values.
  std::vector<double> forward, backward(10);
  for (int i = 0; i < 10; ++i) forward.push_back(rng_for(5, i).uniform01());
  for (int i = 9; i >= 0; --i) backward[i] = rng_for(5, i).uniform01();
  EXPECT_EQ(forward, backward);
  EXPECT_NE(rng_for(5, 0).next_u64(), rng_for(5, 1).next_u64());
  EXPECT_NE(rng_for(5, 0).next_u64(), rng_for(6, 0).next_u64());
}

}  // namespace
}  // namespace osteon
