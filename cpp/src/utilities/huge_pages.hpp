// Internal: asks the kernel to back a large, freshly allocated buffer with transparent huge
// pages before it is first written.
//
// A transfer returns a new array each call (all 53 shapes onto the head: 34 MB), which glibc
// serves with a fresh mmap, so every call first-touches thousands of 4 KiB pages: on the head
// that page faulting was 8 % of a batch's CPU time. Linux kernels with transparent_hugepage
// set to "madvise" (the common default) give 2 MiB pages only to ranges marked
// MADV_HUGEPAGE; "always" does so anyway and "never" ignores the advice. Only the whole
// 2 MiB pages inside the buffer are marked, never memory outside it; the advice does not
// change what the buffer holds. It is given only to buffers of 32 MiB and more: glibc's
// malloc always maps those freshly and unmaps them on free (its mmap threshold never rises
// above 32 MiB), so the advice leaves with the buffer instead of staying on heap memory that
// later, smaller allocations reuse. The kernel may compact memory to find huge pages when the
// buffer is first written (transparent_hugepage/defrag). numpy does the same for its arrays
// of 4 MB and more on kernels from 4.6 (NUMPY_MADVISE_HUGEPAGE); here the environment
// variable BLENDCORE_MADVISE_HUGEPAGE=0, read once, turns the advice off. A no-op on other
// systems.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace blendcore::detail {

/// Below this a buffer is left alone (see above).
constexpr std::size_t kHugePageAdviceMinBytes = std::size_t(32) << 20;

/// Whether BLENDCORE_MADVISE_HUGEPAGE's value allows the advice: unset, empty or anything but
/// "0" does.
inline bool huge_page_advice_allowed(const char* setting) {
  return setting == nullptr || std::strcmp(setting, "0") != 0;
}

/// The whole 2 MiB pages inside [data, data + bytes): [begin, end), empty (begin == end) if
/// there is none.
struct HugePageRange {
  std::uintptr_t begin = 0, end = 0;
};
inline HugePageRange huge_pages_inside(const void* data, std::size_t bytes) {
  constexpr std::uintptr_t kHuge = std::uintptr_t(1) << 21;
  const std::uintptr_t first = reinterpret_cast<std::uintptr_t>(data);
  const std::uintptr_t begin = (first + kHuge - 1) & ~(kHuge - 1);
  const std::uintptr_t end = (first + bytes) & ~(kHuge - 1);
  return end > begin ? HugePageRange{begin, end} : HugePageRange{begin, begin};
}

inline void advise_huge_pages(void* data, std::size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  static const bool allowed = huge_page_advice_allowed(std::getenv("BLENDCORE_MADVISE_HUGEPAGE"));
  if (!allowed || data == nullptr || bytes < kHugePageAdviceMinBytes) return;
  const HugePageRange range = huge_pages_inside(data, bytes);
  if (range.end > range.begin) {
    madvise(reinterpret_cast<void*>(range.begin), range.end - range.begin, MADV_HUGEPAGE);
  }
#else
  (void)data;
  (void)bytes;
#endif
}

}  // namespace blendcore::detail
