#include "air_hloc/localise/pose_from_pairs.h"

#include "air_hloc/localise/covisibility.h"
#include "air_hloc/pose/absolute_pose.h"
#include "air_hloc/pose/pose_confidence.h"

namespace air_hloc {
namespace {

// PnP over all the pairs' correspondences together.
void EstimatePooledPose(const LocaliserOptions& options, const Map& map, const LocalFeatures& query,
                        const Camera& camera, const std::vector<PairMatches>& pairs,
                        PoseAttempt* attempt) {
  *attempt = PoseAttempt();
  PoseEstimate& pose = attempt->pose;
  Correspondences corr;
  for (const PairMatches& pair : pairs) {
    pose.num_matches += static_cast<int>(pair.matches.size());
    AddCorrespondences(map, query, pair, &corr);
  }
  pose.num_correspondences = corr.size();
  const int min_inliers = options.confidence.min_inliers;
  if (pose.num_correspondences < min_inliers) {
    attempt->message =
        "too few 2D-3D correspondences (" + std::to_string(pose.num_correspondences) + ")";
    return;
  }
  Rigid3d cam_from_world;
  std::vector<int> inliers;
  RansacStats stats;
  const bool found = EstimateAbsolutePose(options.ransac, corr.points2d, corr.points3d, camera,
                                          &cam_from_world, &inliers, &stats);
  pose.num_inliers = static_cast<int>(inliers.size());
  if (!found || pose.num_inliers < min_inliers) {
    attempt->message = "too few PnP inliers (" + std::to_string(inliers.size()) + " of " +
                       std::to_string(corr.size()) + ")";
    return;
  }
  const PoseConfidenceOptions& co = options.confidence;
  if (co.ambiguity_ratio > 0 || co.min_distinct_support > 0) {
    // Repeated structure (tiled textures, the same picture twice) can give a wrong pose
    // as many inliers as the right one; judge poses by their distinctive support.
    PoseConfidence confidence;
    if (!AssessPoseConfidence(co, options.ransac, query, corr.points2d, corr.points3d,
                              corr.query_idx, camera, cam_from_world, inliers, &confidence,
                              &attempt->message)) {
      return;
    }
    cam_from_world = confidence.cam_from_world;
    inliers = std::move(confidence.inliers);
    pose.num_inliers = static_cast<int>(inliers.size());
    pose.runner_up_inliers = confidence.runner_up_inliers;
    pose.distinct_support = confidence.distinct_support;
    pose.runner_up_support = confidence.runner_up_support;
    pose.confidence = confidence.confidence;
    if (!confidence.confident) {
      pose.cam_from_world = cam_from_world;
      attempt->message = "not confident: " + confidence.reason;
      return;
    }
  }
  std::vector<Eigen::Vector2d> in2d;
  std::vector<Eigen::Vector3d> in3d;
  in2d.reserve(inliers.size());
  in3d.reserve(inliers.size());
  for (int i : inliers) {
    in2d.push_back(corr.points2d[i]);
    in3d.push_back(corr.points3d[i]);
  }
  PoseRefinementStats refine_stats;
  Rigid3d refined = cam_from_world;
  if (!RefinePose(options.refine, in2d, in3d, camera, &refined, &pose.covariance, &refine_stats)) {
    pose.covariance = Matrix6d::Zero();
    attempt->message = "pose refinement failed";
    return;
  }
  pose.cam_from_world = refined;
  pose.covariance_valid = refine_stats.covariance_valid;
  attempt->success = true;
}

}  // namespace

void EstimatePoseFromPairs(const LocaliserOptions& options, const Map& map,
                           const LocalFeatures& query, const Camera& camera,
                           const std::vector<PairMatches>& pairs, PoseAttempt* attempt) {
  const CovisibilityOptions& co = options.covisibility;
  const std::vector<std::vector<int>> clusters =
      co.enabled ? CovisibilityClusters(map, pairs, co.min_shared_points)
                 : std::vector<std::vector<int>>();
  if (clusters.size() < 2) {
    EstimatePooledPose(options, map, query, camera, pairs, attempt);
    return;
  }
  std::vector<PoseAttempt> attempts(clusters.size());
  for (size_t c = 0; c < clusters.size(); ++c) {
    std::vector<PairMatches> subset;
    for (int i : clusters[c]) subset.push_back(pairs[i]);
    EstimatePooledPose(options, map, query, camera, subset, &attempts[c]);
  }
  *attempt = std::move(attempts[ChooseClusterPose(options.confidence, &attempts)]);
}

}  // namespace air_hloc
