#include "air_hloc/localise/covisibility.h"

#include <algorithm>
#include <numeric>
#include <stdexcept>
#include <unordered_map>

namespace air_hloc {
namespace {

int Find(std::vector<int>* parent, int i) {
  while ((*parent)[i] != i) i = (*parent)[i] = (*parent)[(*parent)[i]];
  return i;
}

// Whether a pose was estimated at all (also one that then was not confident).
bool HasPose(const PoseAttempt& a) { return a.success || a.pose.distinct_support > 0; }

}  // namespace

std::vector<std::vector<int>> CovisibilityClusters(const Map& map,
                                                   const std::vector<PairMatches>& pairs,
                                                   int min_shared_points) {
  const int n = static_cast<int>(pairs.size());
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  // For each 3D point the pairs whose image observes it; each image's points counted once.
  std::unordered_map<int64_t, std::vector<int>> observers;
  for (int i = 0; i < n; ++i) {
    const ImageFeatureView view = map.Features(pairs[i].image_idx);
    for (int j = 0; j < view.size; ++j) {
      const int64_t pid = view.point3d_ids[j];
      if (pid == kNoPoint3D) continue;
      std::vector<int>& seen = observers[pid];
      if (seen.empty() || seen.back() != i) seen.push_back(i);
    }
  }
  std::vector<int> shared(static_cast<size_t>(n) * n, 0);
  for (const auto& entry : observers) {
    const std::vector<int>& seen = entry.second;
    for (size_t a = 0; a < seen.size(); ++a) {
      for (size_t b = a + 1; b < seen.size(); ++b) {
        if (++shared[seen[a] * n + seen[b]] == min_shared_points)
          parent[Find(&parent, seen[b])] = Find(&parent, seen[a]);
      }
    }
  }
  std::vector<std::vector<int>> clusters;
  std::vector<int> cluster_of_root(n, -1);
  for (int i = 0; i < n; ++i) {
    const int root = Find(&parent, i);
    if (cluster_of_root[root] < 0) {
      cluster_of_root[root] = static_cast<int>(clusters.size());
      clusters.emplace_back();
    }
    clusters[cluster_of_root[root]].push_back(i);
  }
  return clusters;
}

int ChooseClusterPose(const PoseConfidenceOptions& options, std::vector<PoseAttempt>* attempts) {
  if (attempts->empty()) throw std::invalid_argument("ChooseClusterPose: no attempts");
  auto better = [](const PoseAttempt& a, const PoseAttempt& b) {
    if (HasPose(a) != HasPose(b)) return HasPose(a);
    if (a.pose.distinct_support != b.pose.distinct_support)
      return a.pose.distinct_support > b.pose.distinct_support;
    return a.pose.num_inliers > b.pose.num_inliers;
  };
  int chosen = 0;
  for (int i = 1; i < static_cast<int>(attempts->size()); ++i) {
    if (better((*attempts)[i], (*attempts)[chosen])) chosen = i;
  }
  PoseAttempt& best = (*attempts)[chosen];
  if (!best.success) return chosen;
  // The strongest other cluster whose pose lies elsewhere.
  PoseConfidence judged;
  judged.distinct_support = best.pose.distinct_support;
  judged.runner_up_support = best.pose.runner_up_support;
  judged.has_runner_up = best.pose.runner_up_support > 0;
  double distance = 0, angle = 0;
  int runner_up_inliers = best.pose.runner_up_inliers;
  for (int i = 0; i < static_cast<int>(attempts->size()); ++i) {
    const PoseAttempt& other = (*attempts)[i];
    if (i == chosen || !HasPose(other) || other.pose.num_inliers < options.min_inliers) continue;
    const double d = PositionErrorMeters(best.pose.cam_from_world, other.pose.cam_from_world);
    const double a = RotationErrorDegrees(best.pose.cam_from_world, other.pose.cam_from_world);
    const bool elsewhere = d > options.ambiguity_min_distance || a > options.ambiguity_min_angle;
    if (!elsewhere || other.pose.distinct_support <= judged.runner_up_support) continue;
    judged.has_runner_up = true;
    judged.runner_up_support = other.pose.distinct_support;
    runner_up_inliers = other.pose.num_inliers;
    distance = d;
    angle = a;
  }
  JudgePoseConfidence(options, distance, angle, &judged);
  best.pose.runner_up_support = judged.runner_up_support;
  best.pose.runner_up_inliers = runner_up_inliers;
  best.pose.confidence = judged.confidence;
  if (!judged.confident) {
    best.success = false;
    best.message = "not confident: " + judged.reason + " (another covisibility cluster)";
  }
  return chosen;
}

}  // namespace air_hloc
