// Internal: fork-join helpers over std::thread, used to split right-hand-side panels (and
// their CDF look-ups) across cores, and to run one solve as a team of threads that meet at
// barriers between its phases. Threads are started per call and joined before it returns,
// so no state outlives a const member function: callers stay thread-safe and may
// themselves be called from several threads at once.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <deque>
#include <map>
#include <memory>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>

#include "blendcore/types.hpp"

#if defined(__x86_64__) || defined(_M_X64)
#include <immintrin.h>
#define BLENDCORE_CPU_RELAX() _mm_pause()
#else
#define BLENDCORE_CPU_RELAX() ((void)0)
#endif

namespace blendcore::detail {

/// Threads to use when the caller asks for `requested` (0: all hardware threads, or as many as
/// the environment variable BLENDCORE_THREADS says when it holds a positive integer: a batch of
/// heads runs one head per core, each single-threaded). Results do not depend on it.
inline int resolve_thread_count(int requested) {
  if (requested > 0) return requested;
  if (const char* text = std::getenv("BLENDCORE_THREADS")) {
    char* end = nullptr;
    const long value = std::strtol(text, &end, 10);
    if (end != text && *end == '\0' && value > 0 && value < 4096) return static_cast<int>(value);
  }
  const unsigned hw = std::thread::hardware_concurrency();
  return hw == 0 ? 1 : static_cast<int>(hw);
}

/// True when the machine's cores are already taken: the 1-minute load average (read at most
/// every quarter second) is at least the number of hardware threads. Work split finely
/// over a team of threads that meet at barriers (the split solve) is then not split: a
/// member that the scheduler parks stalls the whole team (measured on the head while a
/// build ran on both cores: 5.4 ms instead of 1.3 ms serial). Where the load average cannot
/// be read, false. Tests pin the answer through busy_override() (one test-only switch, so
/// they take the same path on a loaded CI machine).
inline std::atomic<int>& busy_override() {
  static std::atomic<int> value{-1};  // −1: measure; 0: never busy; 1: always busy (tests)
  return value;
}

inline bool machine_is_busy() {
  const int forced = busy_override().load(std::memory_order_relaxed);
  if (forced >= 0) return forced == 1;
#if defined(__unix__) || defined(__APPLE__)
  using Clock = std::chrono::steady_clock;
  static std::atomic<Clock::rep> checked{0};  // 0: never (the clock starts at boot)
  static std::atomic<bool> busy{false};
  const Clock::rep now = Clock::now().time_since_epoch().count();
  const Clock::rep every =
      std::chrono::duration_cast<Clock::duration>(std::chrono::milliseconds(250)).count();
  Clock::rep last = checked.load(std::memory_order_relaxed);
  if ((last == 0 || now - last >= every) && checked.compare_exchange_strong(last, now)) {
    double load[1];
    const unsigned hw = std::thread::hardware_concurrency();
    busy.store(getloadavg(load, 1) == 1 && hw > 0 && load[0] >= static_cast<double>(hw),
               std::memory_order_relaxed);
  }
  return busy.load(std::memory_order_relaxed);
#else
  return false;
#endif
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
  try {
    for (int w = 1; w < workers; ++w) pool.emplace_back(run, w);
  } catch (const std::system_error&) {
    // No more threads to be had (a process or cgroup limit): the ones started and this one
    // take all the tasks from the shared counter.
  }
  run(0);
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
}

/// What a team's threads share: a barrier and one task counter per phase.
class TeamState {
 public:
  explicit TeamState(int size) : size_(size) {}
  int size() const { return size_; }
  /// Before any member starts (run_team): the team is smaller than asked for.
  void shrink_to(int size) { size_ = size; }

  /// Blocks until every thread of the team has arrived (sense-reversing; spins briefly, then
  /// yields, so an oversubscribed machine is not starved).
  void barrier() {
    if (size_ == 1) return;
    const unsigned generation = generation_.load(std::memory_order_acquire);
    if (arrived_.fetch_add(1, std::memory_order_acq_rel) + 1 == size_) {
      arrived_.store(0, std::memory_order_relaxed);
      generation_.store(generation + 1, std::memory_order_release);
      return;
    }
    for (int spin = 0; generation_.load(std::memory_order_acquire) == generation;) {
      if (spin < 4096) {
        BLENDCORE_CPU_RELAX();
        ++spin;
      } else {
        std::this_thread::yield();
      }
    }
  }

  /// The counter of phase `phase` (phases are numbered in the order every thread meets them).
  std::atomic<Index>& counter(Index phase) {
    std::lock_guard<std::mutex> lock(mutex_);
    while (static_cast<Index>(counters_.size()) <= phase) counters_.emplace_back(0);
    return counters_[static_cast<size_t>(phase)].value;
  }

  /// Storage every member of the team sees, allocated once per phase by the first member to
  /// ask (phases are numbered as for counter()); `count` objects constructed from `init`.
  template <typename T, typename Init>
  T* shared(Index phase, Index count, const Init& init) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto& slot = shared_[phase];
    if (!slot) {
      auto* objects = new T[static_cast<size_t>(count)];
      for (Index i = 0; i < count; ++i) objects[i] = init;
      slot = std::shared_ptr<void>(objects, [](void* p) { delete[] static_cast<T*>(p); });
    }
    return static_cast<T*>(slot.get());
  }

  void fail(std::exception_ptr error) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!error_) error_ = error;
    failed_.store(true, std::memory_order_release);
  }
  bool failed() const { return failed_.load(std::memory_order_acquire); }
  std::exception_ptr error() const { return error_; }

 private:
  struct Counter {
    explicit Counter(Index v) : value(v) {}
    Counter(Counter&& other) noexcept : value(other.value.load()) {}
    std::atomic<Index> value;
  };
  int size_;
  std::atomic<int> arrived_{0};
  std::atomic<unsigned> generation_{0};
  std::mutex mutex_;
  std::deque<Counter> counters_;  // a deque: references stay valid as it grows
  std::map<Index, std::shared_ptr<void>> shared_;
  std::atomic<bool> failed_{false};
  std::exception_ptr error_;
};

/// One thread's handle on its team. Every thread runs the same body and meets the same
/// sequence of for_each / single calls (SPMD); each call ends at a barrier, so what one phase
/// writes is visible to the next. A task that throws stops the remaining work of the team;
/// run_team rethrows it after all threads have joined. The body itself must not throw
/// between those calls (the other threads would wait at the next barrier for ever): all
/// work that can fail, allocation included, goes into the tasks or before run_team.
class Team {
 public:
  Team(TeamState& state, int worker) : state_(state), worker_(worker) {}
  int worker() const { return worker_; }
  int size() const { return state_.size(); }

  /// task(t, worker) for t = 0 … count−1, handed out from a shared counter; then a barrier.
  template <typename Task>
  void for_each(Index count, Task&& task) {
    const Index phase = phase_++;
    guarded_phase([&] {
      std::atomic<Index>& next = state_.counter(phase);
      for (Index t = next++; t < count && !state_.failed(); t = next++) task(t, worker_);
    });
  }

  /// task(worker) on every thread; then a barrier.
  template <typename Task>
  void each_worker(Task&& task) {
    ++phase_;
    guarded_phase([&] { task(worker_); });
  }

  /// task() on the first thread only while the others wait; then a barrier.
  template <typename Task>
  void single(Task&& task) {
    ++phase_;
    guarded_phase([&] {
      if (worker_ == 0) task();
    });
  }

  /// `count` objects of type T, initialized to `init`, that every member gets the same pointer
  /// to (they live until run_team returns); then a barrier, so all see them initialized.
  template <typename T, typename Init>
  T* shared(Index count, const Init& init) {
    T* objects = nullptr;
    try {
      objects = state_.template shared<T>(phase_++, count, init);
    } catch (...) {
      state_.fail(std::current_exception());  // the team's later phases then do nothing
    }
    state_.barrier();
    return objects;
  }

 private:
  /// One phase's work on this thread, skipped once the team has failed; what it throws stops
  /// the team (run_team rethrows it); then the phase's barrier.
  template <typename Work>
  void guarded_phase(Work&& work) {
    if (!state_.failed()) {
      try {
        work();
      } catch (...) {
        state_.fail(std::current_exception());
      }
    }
    state_.barrier();
  }

  TeamState& state_;
  const int worker_;
  Index phase_ = 0;
};

/// Runs body(team) on `threads` threads (the calling thread is worker 0) and joins them.
/// If fewer threads can be started (a process or cgroup limit), the team is those: members
/// wait at a start gate until its size is known.
template <typename Body>
void run_team(int threads, Body&& body) {
  const int size = std::max(1, threads);
  TeamState state(size);
  std::atomic<bool> gate{false};
  auto run = [&](int worker) {
    while (!gate.load(std::memory_order_acquire)) std::this_thread::yield();
    if (worker >= state.size()) return;
    Team team(state, worker);
    try {
      body(team);
    } catch (...) {
      state.fail(std::current_exception());
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(static_cast<size_t>(size - 1));
  try {
    for (int w = 1; w < size; ++w) pool.emplace_back(run, w);
  } catch (const std::system_error&) {
    state.shrink_to(static_cast<int>(pool.size()) + 1);
  }
  gate.store(true, std::memory_order_release);
  run(0);
  for (auto& th : pool) th.join();
  if (state.error()) std::rethrow_exception(state.error());
}

}  // namespace blendcore::detail
