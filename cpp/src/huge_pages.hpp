// Internal: asks the kernel to back a large, freshly allocated buffer with transparent huge
// pages before it is first written.
//
// A transfer returns a new array each call (all 53 shapes onto the head: 34 MB), and glibc
// serves blocks that large with a fresh mmap, so every call first-touches thousands of 4 KiB
// pages: on the head that page faulting was 8 % of a batch's CPU time. Linux kernels with
// transparent_hugepage set to "madvise" (the common default) give 2 MiB pages only to ranges
// marked MADV_HUGEPAGE; "always" does so anyway and "never" ignores the advice. Only the
// whole 2 MiB pages inside the buffer are marked, so no memory outside it changes. Purely a
// hint: nothing else changes and failures are ignored; a no-op on other systems.
#pragma once

#include <cstddef>
#include <cstdint>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace blendcore::detail {

/// Below this a buffer is left alone (fewer than two huge pages fit inside it).
constexpr std::size_t kHugePageAdviceMinBytes = std::size_t(4) << 20;

inline void advise_huge_pages(void* data, std::size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  if (data == nullptr || bytes < kHugePageAdviceMinBytes) return;
  constexpr std::uintptr_t kHuge = std::uintptr_t(1) << 21;
  const std::uintptr_t begin =
      (reinterpret_cast<std::uintptr_t>(data) + kHuge - 1) & ~(kHuge - 1);
  const std::uintptr_t end = (reinterpret_cast<std::uintptr_t>(data) + bytes) & ~(kHuge - 1);
  if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#else
  (void)data;
  (void)bytes;
#endif
}

}  // namespace blendcore::detail
