// Tests of utilities/parallel.hpp's thread-count resolution: an explicit request wins, and
// BLENDCORE_THREADS (a positive integer) replaces "all hardware threads"; anything else in it is
// ignored.
#include <gtest/gtest.h>

#include <cstdlib>
#include <thread>

#include "utilities/parallel.hpp"

namespace blendcore {
namespace {

int hardware() {
  const unsigned hw = std::thread::hardware_concurrency();
  return hw == 0 ? 1 : static_cast<int>(hw);
}

TEST(ThreadCount, TheEnvironmentCapsAllHardwareThreads) {
  unsetenv("BLENDCORE_THREADS");
  EXPECT_EQ(detail::resolve_thread_count(0), hardware());
  EXPECT_EQ(detail::resolve_thread_count(5), 5);
  setenv("BLENDCORE_THREADS", "1", 1);
  EXPECT_EQ(detail::resolve_thread_count(0), 1);
  EXPECT_EQ(detail::resolve_thread_count(3), 3);  // an explicit request wins
  for (const char* bad : {"", "0", "-2", "two", "3x", "100000"}) {
    setenv("BLENDCORE_THREADS", bad, 1);
    EXPECT_EQ(detail::resolve_thread_count(0), hardware()) << "BLENDCORE_THREADS=" << bad;
  }
  unsetenv("BLENDCORE_THREADS");
}

}  // namespace
}  // namespace blendcore
