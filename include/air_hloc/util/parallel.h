// A minimal parallel-for over [0, n) with dynamic scheduling.
#pragma once

#include <algorithm>
#include <atomic>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace air_hloc {

inline int ResolveNumThreads(int requested) {
  if (requested > 0) return requested;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

// Calls fn(i) for every i in [0, n) on up to num_threads threads (0: hardware concurrency).
// An exception thrown by fn on any thread stops the hand-out of further indices and is
// rethrown here once every thread has finished (the first one thrown, if several), so that
// a bad_alloc or a dimension error on a pool thread is the caller's to handle rather than
// a std::terminate.
inline void ParallelFor(int n, int num_threads, const std::function<void(int)>& fn) {
  const int threads = std::max(1, std::min(ResolveNumThreads(num_threads), n));
  if (threads == 1) {
    for (int i = 0; i < n; ++i) fn(i);
    return;
  }
  std::atomic<int> next(0);
  std::mutex error_mutex;
  std::exception_ptr error;
  auto worker = [&]() {
    try {
      for (int i = next++; i < n; i = next++) fn(i);
    } catch (...) {
      next = n;  // the others finish their current index and stop
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
    }
  };
  std::vector<std::thread> pool;
  try {
    for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  } catch (...) {
    // Cannot start another thread (std::system_error): the ones running and this one
    // share the work.
  }
  worker();
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace air_hloc
