#include "air_hloc/features/matcher.h"

#include <cblas.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <vector>

namespace air_hloc {
namespace {

constexpr int kLanes = 16;  // one AVX-512 register of floats; the compiler maps it.

struct RowBest {
  float best;
  float second;
  int best_idx;
};

// One pass over a similarity row: per-lane top-2 and arg-max of the row, and the running
// column arg-max, written as independent lanes so that the compiler vectorises it. Strict
// '>' keeps the lowest index on ties (row and column).
inline RowBest ScanRow(const float* __restrict row, int row_idx, int n, bool columns,
                       float* __restrict col_best, int* __restrict col_idx) {
  constexpr float kLow = -std::numeric_limits<float>::infinity();
  alignas(64) float m1[kLanes], m2[kLanes];
  alignas(64) int i1[kLanes];
  for (int l = 0; l < kLanes; ++l) {
    m1[l] = m2[l] = kLow;
    i1[l] = 0;
  }
  int j = 0;
  if (columns) {
    for (; j + kLanes <= n; j += kLanes) {
      for (int l = 0; l < kLanes; ++l) {
        const float s = row[j + l];
        const bool gt = s > m1[l];
        m2[l] = std::max(m2[l], std::min(m1[l], s));
        i1[l] = gt ? j + l : i1[l];
        m1[l] = gt ? s : m1[l];
        const bool col_gt = s > col_best[j + l];
        col_best[j + l] = col_gt ? s : col_best[j + l];
        col_idx[j + l] = col_gt ? row_idx : col_idx[j + l];
      }
    }
  } else {
    for (; j + kLanes <= n; j += kLanes) {
      for (int l = 0; l < kLanes; ++l) {
        const float s = row[j + l];
        const bool gt = s > m1[l];
        m2[l] = std::max(m2[l], std::min(m1[l], s));
        i1[l] = gt ? j + l : i1[l];
        m1[l] = gt ? s : m1[l];
      }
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
  for (int l = 0; l < kLanes; ++l) {
    if (m1[l] == kLow) continue;  // lane never filled (n < kLanes)
    push(m1[l], i1[l]);
    if (m2[l] > kLow) push(m2[l], n);  // index unused for second values
  }
  for (; j < n; ++j) {
    push(row[j], j);
    if (columns && row[j] > col_best[j]) {
      col_best[j] = row[j];
      col_idx[j] = row_idx;
    }
  }
  return rb;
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
  if (!(ratio > 0 && ratio <= 1))
    throw std::invalid_argument("MatcherOptions: ratio must be in (0, 1]");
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

  for (int i = 0; i < nq; ++i) {
    const float* row = sim.data() + size_t(i) * nd;
    rows[i] = ScanRow(row, i, nd, options.mutual, col_best.data(), col_idx.data());
  }

  // Squared distances d^2 = 2 - 2 s; the ratio test d1 <= r d2 is d1^2 <= r^2 d2^2.
  const float r2 = float(options.ratio * options.ratio);
  const bool use_ratio = options.ratio < 1.0 && nd > 1;
  const float max_d2 = float(options.max_distance * options.max_distance);
  matches->reserve(std::min(nq, nd));
  for (int i = 0; i < nq; ++i) {
    const RowBest& rb = rows[i];
    if (options.mutual && col_idx[rb.best_idx] != i) continue;
    const float d1 = std::max(0.f, 2.f - 2.f * rb.best);
    if (d1 > max_d2) continue;
    if (use_ratio) {
      const float d2 = std::max(0.f, 2.f - 2.f * rb.second);
      if (d1 > r2 * d2) continue;
    }
    matches->push_back({i, rb.best_idx, rb.best});
  }
}

void SetMatcherBlasThreads(int num_threads) {
  if (num_threads <= 0) num_threads = openblas_get_num_procs();
  openblas_set_num_threads(num_threads);
}

int MatcherBlasThreads() { return openblas_get_num_threads(); }

}  // namespace air_hloc
