// Mutual nearest neighbour matching with Lowe's ratio test, from one matrix product.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "air_hloc/features/local_features.h"

namespace air_hloc {

struct FeatureMatch {
  int query_idx;
  int db_idx;
  float similarity;  // dot product of the two unit descriptors.
};

struct MatcherOptions {
  // Lowe's ratio on distances (hloc's NN-ratio default 0.8); 1 disables it.
  double ratio = 0.8;
  // Keep a match only if it is also the db descriptor's nearest query descriptor.
  bool mutual = true;
  // Reject matches whose descriptor distance exceeds this (unit vectors: 0..2). 2 disables.
  double max_distance = 2.0;

  void Check() const;
};

// Squared distance of two unit descriptors from their dot product s: 2 - 2 s, clamped at 0
// (rounding can put s a little above 1).
inline float UnitSquaredDistance(float similarity) { return std::max(0.f, 2.f - 2.f * similarity); }

// Lowe's ratio test on squared distances: d1 <= r d2 is d1^2 <= r^2 d2^2.
inline bool PassesRatioTest(float best_sq, float second_sq, float ratio_sq) {
  return best_sq <= ratio_sq * second_sq;
}

// Matches unit-norm descriptors query (Nq x D) against db (Nd x D). Uses one GEMM
// S = Q * D^T, then a fused row/column scan. distance^2 = 2 - 2 s for unit vectors.
void MatchDescriptors(const MatcherOptions& options, const DescriptorMatrix& query,
                      const DescriptorMatrix& db, std::vector<FeatureMatch>* matches);

// OpenBLAS's thread count for the GEMM (process-wide setting). Callers that already match
// pairs in parallel (the localiser, the map builder) should set 1: nested BLAS threads
// oversubscribe the cores and were measured slower. num_threads <= 0: all cores.
void SetMatcherBlasThreads(int num_threads);
int MatcherBlasThreads();

}  // namespace air_hloc
