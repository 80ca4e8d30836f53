// Whether a PnP pose can be trusted in scenes with repeated structure (tiled textures, the
// same picture in several places): there a wrong pose can gather as many inliers as the
// right one, so inlier counts alone do not tell them apart.
//
// A pose's support is counted in distinct appearances, not in inliers: a query keypoint
// whose descriptor recurs n more times in the query image counts 1 / (1 + n), so that a
// repeated pattern counts about once however many keypoints it has (burstiness:
// Jegou et al., CVPR 2009; Sattler et al., CVPR 2016). On the gallery and street
// benchmarks the wrong poses that rested on tiled walls had distinctive support 1-6,
// correct poses 9 or more. Limitation: a distinctive picture that hangs twice is only
// caught when the correspondences hold both copies (the second pose); when the retrieved
// images all show the other copy, nothing here can tell.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "air_hloc/features/local_features.h"
#include "air_hloc/geometry/camera.h"
#include "air_hloc/geometry/rigid3.h"
#include "air_hloc/pose/lo_ransac.h"

namespace air_hloc {

struct PoseConfidenceOptions {
  // Two query keypoints whose unit descriptors have at least this cosine similarity, and
  // that lie more than min_separation_px apart, are repeats of one pattern. (Closer ones
  // are the same spot at another scale or orientation.) The support scale depends steeply
  // on this similarity: min_distinct_support = 4 was measured for SIFT at 0.85.
  double distinct_similarity = 0.85;
  double min_separation_px = 8.0;
  // A pose with less distinctive support is not confident. 0 disables.
  double min_distinct_support = 4.0;
  // Second pose: RANSAC on the correspondences the best pose does not explain. If it lies
  // at least min_distance (m) or min_angle (deg) away and has at least min_inliers inliers,
  // the pose with more distinctive support is chosen, and the result is not confident when
  // the other has at least ambiguity_ratio times its support. 0 disables the second pose.
  double ambiguity_ratio = 0.7;
  double ambiguity_min_distance = 0.5;
  double ambiguity_min_angle = 10.0;
  int min_inliers = 20;
  // Below this confidence (PoseConfidence::confidence) a pose is not confident either.
  // 0.5 means the pose's support must exceed the runner-up's plus min_distinct_support:
  // it catches weak poses whose runner-up is far below ambiguity_ratio but whose own
  // support is barely above the minimum. 0 disables.
  double min_confidence = 0.5;

  void Check() const;  // Throws std::invalid_argument.
};

struct PoseConfidence {
  bool confident = false;
  std::string reason;  // why not confident, or empty
  // The chosen pose (RANSAC's best or the second pose) and its inliers (indices into the
  // correspondences), not refined.
  Rigid3d cam_from_world;
  std::vector<int> inliers;
  double distinct_support = 0;
  // True when the second pose had more distinctive support than RANSAC's best.
  bool chose_runner_up = false;
  // The competing pose (the one not chosen), if a distinct one was found.
  bool has_runner_up = false;
  Rigid3d runner_up_cam_from_world;
  int runner_up_inliers = 0;
  double runner_up_support = 0;
  // support / (support + runner-up support + min_distinct_support), in [0, 1): the share
  // of the evidence for the chosen pose, with min_distinct_support standing for poses not
  // found. 0 when not confident for too little support.
  double confidence = 0;
};

// Weight 1 / (1 + n) of each query keypoint in `keypoints` (indices into query), n the
// number of other query keypoints with descriptor similarity >= min_similarity more than
// min_separation_px away. Descriptors must be unit rows. Indices must be in range.
void DistinctivenessWeights(const LocalFeatures& query, const std::vector<int>& keypoints,
                            double min_similarity, double min_separation_px,
                            std::vector<double>* weights);

// Judges RANSAC's best pose (best, best_inliers) on the correspondences (points2d[i],
// points3d[i]) observed at query keypoint query_idx[i]; see PoseConfidenceOptions. Inliers
// are reprojection errors below ransac.max_error px. False with *error on bad input
// (sizes, indices, invalid camera); a pose that is not confident returns true with
// out->confident = false. Throws std::invalid_argument on bad options.
bool AssessPoseConfidence(const PoseConfidenceOptions& options, const RansacOptions& ransac,
                          const LocalFeatures& query, const std::vector<Eigen::Vector2d>& points2d,
                          const std::vector<Eigen::Vector3d>& points3d,
                          const std::vector<int>& query_idx, const Camera& camera,
                          const Rigid3d& best, const std::vector<int>& best_inliers,
                          PoseConfidence* out, std::string* error);

// Fills out->confidence, confident and reason from out->distinct_support and the
// runner-up's (has_runner_up, runner_up_support), the competing pose lying distance (m) and
// angle (deg) away: the rule AssessPoseConfidence applies, for poses compared elsewhere
// (covisibility clusters, localise/covisibility.h).
void JudgePoseConfidence(const PoseConfidenceOptions& options, double distance, double angle,
                         PoseConfidence* out);

}  // namespace air_hloc
