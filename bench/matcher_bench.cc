// Per-pair matcher cost against a bare cblas_sgemm of the same shape (Nq x D times D x Nd),
// which is the floor for a GEMM-based matcher. Run:
//   air_hloc_matcher_bench [--blas_threads=N] [benchmark flags]
// The reported "ratio" counter is MatchDescriptors time / sgemm time (the issue asks <= 1.7).
#include <benchmark/benchmark.h>
#include <cblas.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "air_hloc/features/matcher.h"

namespace air_hloc {
namespace {

constexpr int kDim = 128;

// Non-negative unit rows like RootSIFT, with db = noisy copies of query so that the
// ratio test and mutual check do real work.
void MakeDescriptors(int n, uint32_t seed, DescriptorMatrix* query, DescriptorMatrix* db) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  std::normal_distribution<float> noise(0.f, 0.05f);
  query->resize(n, kDim);
  db->resize(n, kDim);
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < kDim; ++d) {
      const float v = u(rng) * u(rng);
      (*query)(i, d) = v;
      (*db)(i, d) = std::max(0.f, v + noise(rng));
    }
  }
  query->rowwise().normalize();
  db->rowwise().normalize();
}

double ElapsedMs(const std::function<void()>& f) {
  const auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Fastest of reps calls of each (ms), the two interleaved so that both see the same load:
// robust to other processes on a shared machine, which Google Benchmark's mean is not.
std::pair<double, double> InterleavedMinMs(int reps, const std::function<void()>& a,
                                           const std::function<void()>& b) {
  a();  // warm-up (scratch allocation, BLAS thread start)
  b();
  double best_a = 1e30, best_b = 1e30;
  for (int r = 0; r < reps; ++r) {
    best_a = std::min(best_a, ElapsedMs(a));
    best_b = std::min(best_b, ElapsedMs(b));
  }
  return {best_a, best_b};
}

void BM_Sgemm(benchmark::State& state) {
  const int n = int(state.range(0));
  DescriptorMatrix q, d;
  MakeDescriptors(n, 1, &q, &d);
  std::vector<float> sim(size_t(n) * n);
  for (auto _ : state) {
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, n, n, kDim, 1.f, q.data(), kDim, d.data(),
                kDim, 0.f, sim.data(), n);
    benchmark::DoNotOptimize(sim.data());
    benchmark::ClobberMemory();
  }
  state.counters["GFLOPS"] = benchmark::Counter(2.0 * n * n * kDim * state.iterations() / 1e9,
                                                benchmark::Counter::kIsRate);
}

void BM_MatchDescriptors(benchmark::State& state) {
  const int n = int(state.range(0));
  DescriptorMatrix q, d;
  MakeDescriptors(n, 1, &q, &d);
  std::vector<float> sim(size_t(n) * n);
  MatcherOptions options;
  std::vector<FeatureMatch> matches;
  for (auto _ : state) {
    MatchDescriptors(options, q, d, &matches);
    benchmark::DoNotOptimize(matches.data());
  }
  // Same-process sgemm reference for the ratio counter.
  const auto [sgemm_ms, match_ms] = InterleavedMinMs(
      40,
      [&] {
        cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, n, n, kDim, 1.f, q.data(), kDim,
                    d.data(), kDim, 0.f, sim.data(), n);
      },
      [&] { MatchDescriptors(options, q, d, &matches); });
  state.counters["matches"] = double(matches.size());
  state.counters["sgemm_ms"] = sgemm_ms;
  state.counters["match_ms"] = match_ms;
  state.counters["ratio"] = match_ms / sgemm_ms;
}

// The localiser's pattern: k* pairs matched on fresh worker threads (one per core).
// Arg: OpenBLAS threads. With > 1 the callers' GEMMs contend for OpenBLAS's one pool.
void BM_ParallelPairs(benchmark::State& state) {
  const int blas_threads = int(state.range(0));
  constexpr int kPairs = 8, kN = 2048;
  DescriptorMatrix q, d;
  MakeDescriptors(kN, 2, &q, &d);
  const int workers = std::max(1u, std::thread::hardware_concurrency());
  const int saved = MatcherBlasThreads();
  SetMatcherBlasThreads(blas_threads);
  double total_ms = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    std::atomic<int> next(0);
    auto work = [&] {
      std::vector<FeatureMatch> matches;
      for (int i = next++; i < kPairs; i = next++)
        MatchDescriptors(MatcherOptions(), q, d, &matches);
    };
    std::vector<std::thread> pool;
    for (int t = 1; t < workers; ++t) pool.emplace_back(work);
    work();
    for (std::thread& t : pool) t.join();
    total_ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }
  SetMatcherBlasThreads(saved);
  state.counters["ms_per_pair"] = total_ms / (double(kPairs) * state.iterations());
  state.counters["workers"] = workers;
}

BENCHMARK(BM_Sgemm)->Arg(1024)->Arg(2048)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MatchDescriptors)->Arg(1024)->Arg(2048)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ParallelPairs)->Arg(1)->Arg(0)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace air_hloc

int main(int argc, char** argv) {
  // Our own flag, consumed before Google Benchmark parses the rest.
  int blas_threads = 1;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--blas_threads=", 15) == 0) {
      blas_threads = std::stoi(argv[i] + 15);
      for (int j = i; j + 1 < argc; ++j) argv[j] = argv[j + 1];
      --argc;
      --i;
    }
  }
  air_hloc::SetMatcherBlasThreads(blas_threads);
  std::printf("OpenBLAS threads: %d (%s)\n", air_hloc::MatcherBlasThreads(), openblas_get_config());
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
