#include "air_hloc/features/matcher.h"

#include <cblas.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <vector>

namespace air_hloc {
namespace {

struct RowBest {
  float best;
  float second;
  int best_idx;
};

// GCC/Clang vector extensions: portable SIMD that stays in registers (the plain-loop
// version spilled its per-lane state to the stack and ran 3x slower).
using F8 = float __attribute__((vector_size(32)));
using I8 = int32_t __attribute__((vector_size(32)));
constexpr int kWidth = 8;
// Everything the scan calls is forced inline, so that the AVX2 copy below really is AVX2
// throughout (an out-of-line helper would be the baseline version).
#define AIR_HLOC_SCAN_INLINE inline __attribute__((always_inline))

AIR_HLOC_SCAN_INLINE F8 LoadF(const float* p) {
  F8 v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}
AIR_HLOC_SCAN_INLINE I8 LoadI(const int* p) {
  I8 v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}
AIR_HLOC_SCAN_INLINE void Store(float* p, F8 v) { std::memcpy(p, &v, sizeof(v)); }
AIR_HLOC_SCAN_INLINE void Store(int* p, I8 v) { std::memcpy(p, &v, sizeof(v)); }
AIR_HLOC_SCAN_INLINE F8 Max(F8 a, F8 b) { return a > b ? a : b; }
AIR_HLOC_SCAN_INLINE F8 Min(F8 a, F8 b) { return a < b ? a : b; }

// Running top-2 and arg-max over lanes; merged at the end of a row.
struct Lanes {
  F8 m1, m2;
  I8 i1, idx;
  AIR_HLOC_SCAN_INLINE void Init(float low, int first) {
    m1 = m2 = F8{} + low;
    i1 = I8{};
    for (int l = 0; l < kWidth; ++l) idx[l] = first + l;
  }
  AIR_HLOC_SCAN_INLINE void Push(F8 s) {
    const I8 gt = s > m1;
    m2 = Max(m2, Min(m1, s));
    i1 = gt ? idx : i1;
    m1 = gt ? s : m1;
    idx += 2 * kWidth;
  }
};

// Column arg-max update for 8 columns; strict '>' keeps the lowest row index on ties.
AIR_HLOC_SCAN_INLINE void UpdateColumns(F8 s, I8 row, float* col_best, int* col_idx) {
  const F8 best = LoadF(col_best);
  const I8 gt = s > best;
  Store(col_best, gt ? s : best);
  Store(col_idx, gt ? row : LoadI(col_idx));
}

// One pass over a similarity row: its top-2 and arg-max (lowest index on ties) and, if
// kColumns, the running column arg-max.
template <bool kColumns>
AIR_HLOC_SCAN_INLINE RowBest ScanRow(const float* __restrict row, int row_idx, int n,
                                     float* __restrict col_best, int* __restrict col_idx) {
  constexpr float kLow = -std::numeric_limits<float>::infinity();
  Lanes a, b;  // two independent chains hide the blend latency
  a.Init(kLow, 0);
  b.Init(kLow, kWidth);
  const I8 row_vec = I8{} + row_idx;
  int j = 0;
  for (; j + 2 * kWidth <= n; j += 2 * kWidth) {
    const F8 sa = LoadF(row + j), sb = LoadF(row + j + kWidth);
    a.Push(sa);
    b.Push(sb);
    if (kColumns) {
      UpdateColumns(sa, row_vec, col_best + j, col_idx + j);
      UpdateColumns(sb, row_vec, col_best + j + kWidth, col_idx + j + kWidth);
    }
  }
  RowBest rb{kLow, kLow, 0};
  auto push = [&](float s, int idx) {
    if (s > rb.best || (s == rb.best && idx < rb.best_idx)) {
      rb.second = rb.best;
      rb.best = s;
      rb.best_idx = idx;
    } else if (s > rb.second) {
      rb.second = s;
    }
  };
  if (j > 0) {
    for (const Lanes* lanes : {&a, &b}) {
      for (int l = 0; l < kWidth; ++l) {
        push(lanes->m1[l], lanes->i1[l]);
        push(lanes->m2[l], n);  // second values: index unused
      }
    }
  }
  for (; j < n; ++j) {
    push(row[j], j);
    if (kColumns && row[j] > col_best[j]) {
      col_best[j] = row[j];
      col_idx[j] = row_idx;
    }
  }
  return rb;
}

// Portable builds target baseline x86-64 (SSE2), where each 8-lane operation above is two
// instructions; an AVX2 copy of the scan is compiled too and picked once at load time
// (ifunc) when the CPU has AVX2. aarch64 needs none: NEON is in armv8-a.
#if defined(__x86_64__) && !defined(__AVX2__) && (defined(__GNUC__) || defined(__clang__))
#define AIR_HLOC_SCAN_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define AIR_HLOC_SCAN_CLONES
#endif

// Top-2 of every row of the nq x nd similarity matrix and, if mutual, the column arg-max.
AIR_HLOC_SCAN_CLONES void ScanRows(const float* sim, int nq, int nd, bool mutual, float* col_best,
                                   int* col_idx, RowBest* rows) {
  for (int i = 0; i < nq; ++i) {
    const float* row = sim + size_t(i) * nd;
    rows[i] = mutual ? ScanRow<true>(row, i, nd, col_best, col_idx)
                     : ScanRow<false>(row, i, nd, nullptr, nullptr);
  }
}

struct Scratch {
  std::vector<float> sim;
  std::vector<float> col_best;
  std::vector<int> col_idx;
  std::vector<RowBest> rows;
};

// Takes a scratch buffer from the pool (or makes one) and gives it back on destruction.
// The pool holds at most as many buffers as there were concurrent matches.
class ScratchLease {
 public:
  ScratchLease() {
    Pool& pool = GetPool();
    std::lock_guard<std::mutex> lock(pool.mutex);
    if (!pool.free.empty()) {
      scratch_ = std::move(pool.free.back());
      pool.free.pop_back();
    }
    if (!scratch_) scratch_ = std::make_unique<Scratch>();
  }
  ~ScratchLease() {
    Pool& pool = GetPool();
    std::lock_guard<std::mutex> lock(pool.mutex);
    pool.free.push_back(std::move(scratch_));
  }
  ScratchLease(const ScratchLease&) = delete;
  ScratchLease& operator=(const ScratchLease&) = delete;
  Scratch& operator*() { return *scratch_; }

 private:
  struct Pool {
    std::mutex mutex;
    std::vector<std::unique_ptr<Scratch>> free;
  };
  static Pool& GetPool() {
    static Pool* pool = new Pool;  // never destroyed: safe to use during static teardown
    return *pool;
  }
  std::unique_ptr<Scratch> scratch_;
};

}  // namespace

void MatcherOptions::Check() const {
  if (!(ratio > 0 && ratio <= 1)) {
    throw std::invalid_argument("MatcherOptions: ratio must be in (0, 1]");
  }
  if (!(max_distance > 0 && max_distance <= 2)) {
    throw std::invalid_argument("MatcherOptions: max_distance must be in (0, 2]");
  }
}

void MatchDescriptors(const MatcherOptions& options, const DescriptorMatrix& query,
                      const DescriptorMatrix& db, std::vector<FeatureMatch>* matches) {
  matches->clear();
  const int nq = int(query.rows());
  const int nd = int(db.rows());
  if (nq == 0 || nd == 0) return;
  if (query.cols() != db.cols()) {
    throw std::invalid_argument("MatchDescriptors: descriptor dimensions differ");
  }
  const int dim = int(query.cols());

  // Scratch from a process-wide pool: the localiser matches pairs on freshly spawned
  // threads, so thread_local buffers would be re-allocated (and page-faulted, ~16 MB for
  // 2048 x 2048) on every query.
  ScratchLease lease;
  Scratch& scratch = *lease;
  std::vector<float>& sim = scratch.sim;
  std::vector<float>& col_best = scratch.col_best;
  std::vector<int>& col_idx = scratch.col_idx;
  std::vector<RowBest>& rows = scratch.rows;
  sim.resize(size_t(nq) * nd);
  col_best.assign(nd, -std::numeric_limits<float>::infinity());
  col_idx.assign(nd, 0);
  rows.resize(nq);

  cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, nq, nd, dim, 1.f, query.data(), dim,
              db.data(), dim, 0.f, sim.data(), nd);

  ScanRows(sim.data(), nq, nd, options.mutual, col_best.data(), col_idx.data(), rows.data());

  const float r2 = float(options.ratio * options.ratio);
  const bool use_ratio = options.ratio < 1.0 && nd > 1;
  const float max_d2 = float(options.max_distance * options.max_distance);
  matches->reserve(std::min(nq, nd));
  for (int i = 0; i < nq; ++i) {
    const RowBest& rb = rows[i];
    if (options.mutual && col_idx[rb.best_idx] != i) continue;
    const float d1_sq = UnitSquaredDistance(rb.best);
    if (d1_sq > max_d2) continue;
    if (use_ratio && !PassesRatioTest(d1_sq, UnitSquaredDistance(rb.second), r2)) continue;
    matches->push_back({i, rb.best_idx, rb.best});
  }
}

void SetMatcherBlasThreads(int num_threads) {
  if (num_threads <= 0) num_threads = openblas_get_num_procs();
  openblas_set_num_threads(num_threads);
}

int MatcherBlasThreads() { return openblas_get_num_threads(); }

}  // namespace air_hloc
