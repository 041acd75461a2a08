// The huge-page advice of large per-call buffers (cpp/src/utilities/huge_pages.hpp): only whole 2 MiB
// pages inside the buffer are advised, the environment switch parses as documented, and the
// advice changes no buffer's contents.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <memory>
#include <vector>

#include "utilities/huge_pages.hpp"

using namespace blendcore;

TEST(HugePages, RangeIsTheWholeHugePagesInside) {
  constexpr std::uintptr_t kHuge = std::uintptr_t(1) << 21;
  const auto at = [](std::uintptr_t address) { return reinterpret_cast<const void*>(address); };
  // Aligned start, whole pages.
  auto r = detail::huge_pages_inside(at(4 * kHuge), 3 * kHuge);
  EXPECT_EQ(r.begin, 4 * kHuge);
  EXPECT_EQ(r.end, 7 * kHuge);
  // Unaligned start and end: rounded inward on both sides.
  r = detail::huge_pages_inside(at(4 * kHuge + 100), 3 * kHuge);
  EXPECT_EQ(r.begin, 5 * kHuge);
  EXPECT_EQ(r.end, 7 * kHuge);
  // A buffer that holds no whole huge page: empty, never a range outside it.
  r = detail::huge_pages_inside(at(4 * kHuge + 1), kHuge);
  EXPECT_EQ(r.begin, r.end);
  r = detail::huge_pages_inside(at(4 * kHuge + 1), 100);
  EXPECT_EQ(r.begin, r.end);
  for (std::uintptr_t offset : {std::uintptr_t(0), std::uintptr_t(8), kHuge - 8, kHuge}) {
    for (std::size_t bytes : {std::size_t(0), std::size_t(1), std::size_t(kHuge), std::size_t(5 * kHuge + 3)}) {
      const std::uintptr_t first = 10 * kHuge + offset;
      r = detail::huge_pages_inside(at(first), bytes);
      if (r.end > r.begin) {
        EXPECT_GE(r.begin, first);
        EXPECT_LE(r.end, first + bytes);
        EXPECT_EQ(r.begin % kHuge, 0u);
        EXPECT_EQ(r.end % kHuge, 0u);
      }
    }
  }
}

TEST(HugePages, EnvironmentSwitch) {
  EXPECT_TRUE(detail::huge_page_advice_allowed(nullptr));
  EXPECT_TRUE(detail::huge_page_advice_allowed(""));
  EXPECT_TRUE(detail::huge_page_advice_allowed("1"));
  EXPECT_FALSE(detail::huge_page_advice_allowed("0"));
}

TEST(HugePages, AdviceKeepsContents) {
  // Advised before and after writing, aligned or not, small and large: the bytes stay.
  for (const std::size_t bytes : {std::size_t(100), detail::kHugePageAdviceMinBytes + 12345}) {
    std::vector<unsigned char> buffer(bytes + 64);
    for (size_t i = 0; i < buffer.size(); ++i) buffer[i] = static_cast<unsigned char>(i * 7 + 3);
    const std::vector<unsigned char> copy = buffer;
    detail::advise_huge_pages(buffer.data() + 7, bytes);
    EXPECT_EQ(std::memcmp(buffer.data(), copy.data(), buffer.size()), 0);
    std::unique_ptr<double[]> fresh(new double[bytes / sizeof(double)]);
    detail::advise_huge_pages(fresh.get(), bytes);
    for (size_t i = 0; i < bytes / sizeof(double); ++i) fresh[i] = static_cast<double>(i);
    for (size_t i = 0; i < bytes / sizeof(double); ++i) ASSERT_EQ(fresh[i], static_cast<double>(i));
  }
  detail::advise_huge_pages(nullptr, detail::kHugePageAdviceMinBytes);  // ignored
}
