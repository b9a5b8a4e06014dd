// osteon_metrics (private): a parallel radix sort of 64-bit keys (distances as order-preserving
// bit keys, Morton codes with their element index).
#pragma once

#include "osteon/core/memory.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

namespace osteon::metrics::detail {

// LSD radix sort of 64-bit keys, 11-bit digits, in fixed blocks (histogram, then scatter, both
// in parallel); the result does not depend on the blocking or the thread count.
// Several times faster than tbb::parallel_sort on millions of keys, and about 10x faster than
// sorting (value, index) pairs. Each pass is stable, so bits below `low_bit` need no pass when
// they already ascend along the array (an element index in the low bits of keys made in index
// order): the result is then the full sort.
inline void radix_sort(std::vector<std::uint64_t>& keys, int low_bit = 0) {
  constexpr int kBits = 11;
  constexpr std::size_t kBuckets = std::size_t{1} << kBits;
  constexpr std::size_t kBlocks = 16;
  const std::size_t n = keys.size();
  if (n < 2) return;
  std::vector<std::uint64_t> buffer;
  resize_prepared(buffer, n);
  const std::size_t block = (n + kBlocks - 1) / kBlocks;
  std::vector<std::array<std::size_t, kBuckets>> count(kBlocks);
  std::uint64_t* src = keys.data();
  std::uint64_t* dst = buffer.data();
  for (int shift = low_bit; shift < 64; shift += kBits) {
    tbb::parallel_for(std::size_t{0}, kBlocks, [&](std::size_t b) {
      std::array<std::size_t, kBuckets>& c = count[b];
      c.fill(0);
      for (std::size_t i = b * block; i < std::min(n, (b + 1) * block); ++i) ++c[(src[i] >> shift) & (kBuckets - 1)];
    });
    // A digit shared by every key (high exponent bits, usually) needs no pass.
    const std::size_t digit = (src[0] >> shift) & (kBuckets - 1);
    std::size_t same = 0;
    for (std::size_t b = 0; b < kBlocks; ++b) same += count[b][digit];
    if (same == n) continue;
    std::size_t offset = 0;
    for (std::size_t d = 0; d < kBuckets; ++d) {
      for (std::size_t b = 0; b < kBlocks; ++b) {
        const std::size_t c = count[b][d];
        count[b][d] = offset;
        offset += c;
      }
    }
    tbb::parallel_for(std::size_t{0}, kBlocks, [&](std::size_t b) {
      std::array<std::size_t, kBuckets>& next = count[b];
      for (std::size_t i = b * block; i < std::min(n, (b + 1) * block); ++i) {
        dst[next[(src[i] >> shift) & (kBuckets - 1)]++] = src[i];
      }
    });
    std::swap(src, dst);
  }
  if (src != keys.data()) keys.swap(buffer);
}

}  // namespace osteon::metrics::detail
