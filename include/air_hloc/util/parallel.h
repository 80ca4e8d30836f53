// A minimal parallel-for over [0, n) with dynamic scheduling.
#pragma once

#include <algorithm>
#include <atomic>
#include <functional>
#include <thread>
#include <vector>

namespace air_hloc {

inline int ResolveNumThreads(int requested) {
  if (requested > 0) return requested;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

// Calls fn(i) for every i in [0, n) on up to num_threads threads (0: hardware concurrency).
inline void ParallelFor(int n, int num_threads, const std::function<void(int)>& fn) {
  const int threads = std::max(1, std::min(ResolveNumThreads(num_threads), n));
  if (threads == 1) {
    for (int i = 0; i < n; ++i) fn(i);
    return;
  }
  std::atomic<int> next(0);
  auto worker = [&]() {
    for (int i = next++; i < n; i = next++) fn(i);
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
}

}  // namespace air_hloc
