// osteon: preparing a large fresh buffer before it is filled.
//
// Why: the first write to each 4 KiB page of fresh memory costs a page fault, and on the
// virtual machines this project runs on (Firecracker; THP in "madvise" mode) that is very
// expensive: filling the 321 MB of doubles of a 6.7M-point scan took 1.35 s with 4 KiB pages,
// 0.6 s after MADV_POPULATE_WRITE, and 0.05 s with transparent huge pages plus
// MADV_POPULATE_WRITE (measured on this machine; the parse itself is a few tens of ms).
// Both calls are purely advisory: where they are unsupported (older kernels, THP disabled,
// other systems) they fail silently and the buffer faults in page by page as usual. The
// contents are never changed.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace osteon {

/// Asks for huge pages and pre-faults the whole pages inside [data, data + bytes), which the
/// caller owns and is about to write. Buffers under 4 MiB are left alone: huge pages are 2 MiB,
/// and for small buffers the system calls cost more than they save. Large buffers are faulted
/// in by several threads at once (TBB), since the page zeroing, and a virtual machine's own
/// fault behind it, run at one core's speed per call (core/src/memory.cpp).
void prepare_for_writing(void* data, std::size_t bytes);

/// Grows an empty vector to n value-initialised elements, preparing its pages first.
template <class T>
void resize_prepared(std::vector<T>& v, std::size_t n) {
  v.reserve(n);
  prepare_for_writing(v.data(), n * sizeof(T));
  v.resize(n);
}

}  // namespace osteon
