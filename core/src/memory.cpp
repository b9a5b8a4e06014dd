// Preparing fresh buffers (osteon/core/memory.h).
#include "osteon/core/memory.h"

#include <tbb/parallel_for.h>

#include <algorithm>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace osteon {

void prepare_for_writing(void* data, std::size_t bytes) {
#if defined(__linux__)
  constexpr std::uintptr_t kPage = 4096;
  if (data == nullptr || bytes < (std::size_t{4} << 20)) return;
  const auto first = (reinterpret_cast<std::uintptr_t>(data) + kPage - 1) & ~(kPage - 1);
  const auto last = (reinterpret_cast<std::uintptr_t>(data) + bytes) & ~(kPage - 1);
  if (last <= first) return;
#ifdef MADV_HUGEPAGE
  (void)::madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);
#endif
#ifndef MADV_POPULATE_WRITE
  constexpr int MADV_POPULATE_WRITE = 23;  // Linux 5.14; absent from older glibc headers
#endif
  // Pieces of 8 MiB, cut at huge-page boundaries, so that no two threads fault the same huge
  // page. Two threads fault 1 GiB in about half the time of one here (1.2-1.4 s against
  // 0.4-0.6 s on a Firecracker VM whose host had reclaimed the pages).
  constexpr std::uintptr_t kPiece = std::uintptr_t{8} << 20;
  const std::uintptr_t base = first & ~(kPiece - 1);  // piece k is [base + k kPiece, + kPiece)
  const std::uintptr_t n_pieces = (last - base + kPiece - 1) / kPiece;
  tbb::parallel_for(std::uintptr_t{0}, n_pieces, [&](std::uintptr_t k) {
    const std::uintptr_t lo = std::max(first, base + k * kPiece);
    const std::uintptr_t hi = std::min(last, base + (k + 1) * kPiece);
    if (lo < hi) (void)::madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_POPULATE_WRITE);
  });
#else
  (void)data;
  (void)bytes;
#endif
}

}  // namespace osteon
