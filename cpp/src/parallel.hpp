// Internal: a minimal fork-join loop over independent tasks with std::thread, used to split
// right-hand-side panels (and their CDF look-ups) across cores. Threads are started per
// call and joined before it returns, so no state outlives a const member function: callers
// stay thread-safe and may themselves be called from several threads at once.
#pragma once

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

#include "blendcore/types.hpp"

namespace blendcore::detail {

/// Threads to use when the caller asks for `requested` (0: all hardware threads).
inline int resolve_thread_count(int requested) {
  if (requested > 0) return requested;
  const unsigned hw = std::thread::hardware_concurrency();
  return hw == 0 ? 1 : static_cast<int>(hw);
}

/// Runs task(t, worker) for t = 0 … count−1 on up to `threads` threads (the calling thread
/// is one of them); worker is in [0, threads) and identifies the thread, for per-thread
/// buffers. Tasks are handed out in index order from a shared counter. The first exception
/// thrown by a task is rethrown here after all threads have joined.
template <typename Task>
void parallel_tasks(Index count, int threads, Task&& task) {
  const int workers = static_cast<int>(std::max<Index>(1, std::min<Index>(threads, count)));
  if (workers == 1) {
    for (Index t = 0; t < count; ++t) task(t, 0);
    return;
  }
  std::atomic<Index> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto run = [&](int worker) {
    try {
      for (Index t = next++; t < count; t = next++) task(t, worker);
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
      next = count;
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(static_cast<size_t>(workers - 1));
  for (int w = 1; w < workers; ++w) pool.emplace_back(run, w);
  run(0);
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace blendcore::detail
