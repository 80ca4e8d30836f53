// LO-RANSAC (Chum et al. 2003) templated over an estimator, in the spirit of PoseLib.
//
// Estimator concept:
//   using Model = ...;
//   static constexpr int kMinSampleSize;
//   int NumData() const;
//   void MinimalSolve(const std::vector<int>& sample, std::vector<Model>* models) const;
//   double SquaredError(const Model& model, int i) const;       // per datum
//   void LocalOptimize(const std::vector<int>& inliers, Model* model) const;  // e.g. non-linear
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

namespace air_hloc {

struct RansacOptions {
  // Inlier threshold on the estimator's error (reprojection error in pixels for poses).
  double max_error = 8.0;
  // Stop once the probability of having missed a better model is below 1 - confidence.
  double confidence = 0.9999;
  int min_iterations = 50;
  int max_iterations = 10000;
  // Local optimisation runs on each new best model with at least this many inliers.
  int lo_min_inliers = 6;
  uint64_t seed = 0;

  void Check() const {
    if (!(max_error > 0)) throw std::invalid_argument("RansacOptions: max_error must be > 0");
    if (!(confidence > 0 && confidence < 1))
      throw std::invalid_argument("RansacOptions: confidence must be in (0, 1)");
    if (min_iterations < 0 || max_iterations < 1 || min_iterations > max_iterations)
      throw std::invalid_argument("RansacOptions: need 0 <= min_iterations <= max_iterations");
  }
};

struct RansacStats {
  int num_iterations = 0;
  int num_inliers = 0;
  double inlier_ratio = 0;
  double score = 0;  // MSAC score of the best model (lower is better)
  int num_local_optimisations = 0;
};

namespace internal {
inline int RequiredIterations(int num_inliers, int num_data, int sample_size, double confidence) {
  const double ratio = static_cast<double>(num_inliers) / num_data;
  const double p_good = std::pow(ratio, sample_size);
  if (p_good <= std::numeric_limits<double>::epsilon()) return std::numeric_limits<int>::max();
  if (p_good >= 1.0) return 0;
  // log1p keeps precision for small p_good; the clamp avoids overflowing the int cast
  // (undefined behaviour) when the inlier ratio is tiny.
  const double required = std::ceil(std::log(1.0 - confidence) / std::log1p(-p_good));
  if (!(required < static_cast<double>(std::numeric_limits<int>::max())))
    return std::numeric_limits<int>::max();
  return static_cast<int>(required);
}
}  // namespace internal

template <typename Estimator, typename Model = typename Estimator::Model>
RansacStats LoRansac(const RansacOptions& options, const Estimator& estimator, Model* best_model,
                     std::vector<int>* best_inliers) {
  options.Check();
  RansacStats stats;
  best_inliers->clear();
  const int n = estimator.NumData();
  const int s = Estimator::kMinSampleSize;
  if (n < s) return stats;

  const double thr2 = options.max_error * options.max_error;
  std::mt19937_64 rng(options.seed);
  std::vector<int> sample(s);
  std::vector<Model> models;
  std::vector<int> inliers;
  double best_score = std::numeric_limits<double>::infinity();
  int max_iterations = options.max_iterations;

  // MSAC: truncated quadratic score, robust to the threshold choice. Scoring stops early
  // (returning infinity) once the partial score reaches `bound`: such a model cannot win.
  auto score_model = [&](const Model& m, std::vector<int>* inl,
                         double bound = std::numeric_limits<double>::infinity()) {
    double score = 0;
    inl->clear();
    for (int i = 0; i < n; ++i) {
      const double e2 = estimator.SquaredError(m, i);
      if (e2 < thr2) {
        score += e2;
        inl->push_back(i);
      } else {
        score += thr2;
      }
      if (score >= bound) return std::numeric_limits<double>::infinity();
    }
    return score;
  };

  std::uniform_int_distribution<int> dist(0, n - 1);
  int it = 0;
  for (; it < max_iterations; ++it) {
    for (int j = 0; j < s; ++j) {
      int idx;
      bool dup;
      do {
        idx = dist(rng);
        dup = std::find(sample.begin(), sample.begin() + j, idx) != sample.begin() + j;
      } while (dup);
      sample[j] = idx;
    }
    models.clear();
    estimator.MinimalSolve(sample, &models);
    for (const Model& m : models) {
      const double score = score_model(m, &inliers, best_score);
      if (score >= best_score) continue;
      Model refined = m;
      std::vector<int> refined_inliers = inliers;
      double refined_score = score;
      if (static_cast<int>(inliers.size()) >= options.lo_min_inliers) {
        // Local optimisation: re-fit on the inliers until the score stops improving.
        for (int lo = 0; lo < 4; ++lo) {
          Model candidate = refined;
          estimator.LocalOptimize(refined_inliers, &candidate);
          std::vector<int> candidate_inliers;
          const double candidate_score = score_model(candidate, &candidate_inliers);
          ++stats.num_local_optimisations;
          if (candidate_score >= refined_score) break;
          refined = candidate;
          refined_inliers.swap(candidate_inliers);
          refined_score = candidate_score;
        }
      }
      best_score = refined_score;
      *best_model = refined;
      best_inliers->swap(refined_inliers);
      const int required = internal::RequiredIterations(static_cast<int>(best_inliers->size()), n,
                                                        s, options.confidence);
      max_iterations = std::max(options.min_iterations, std::min(options.max_iterations, required));
    }
  }
  // Final local optimisation on the best model: the LO loop above stops at its iteration
  // cap (or is skipped for small inlier sets), so one more pass can still gain inliers.
  if (static_cast<int>(best_inliers->size()) >= options.lo_min_inliers) {
    Model candidate = *best_model;
    estimator.LocalOptimize(*best_inliers, &candidate);
    ++stats.num_local_optimisations;
    const double candidate_score = score_model(candidate, &inliers);
    if (candidate_score < best_score) {
      best_score = candidate_score;
      *best_model = candidate;
      best_inliers->swap(inliers);
    }
  }
  stats.num_iterations = it;
  stats.num_inliers = static_cast<int>(best_inliers->size());
  stats.inlier_ratio = static_cast<double>(stats.num_inliers) / n;
  stats.score = best_score;
  return stats;
}

}  // namespace air_hloc
