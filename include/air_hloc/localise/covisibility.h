// Covisibility clustering of a query's matched images, as hloc's localize_sfm does: two
// matched images that share 3D points are joined, and each connected component gets its
// own pose. A query that sees one copy of a picture hanging in two places then gets one pose
// per copy, each from the images around it, instead of one RANSAC over both copies'
// correspondences; the confidence check compares the clusters' poses. The options are
// CovisibilityOptions (options.h).
#pragma once

#include <vector>

#include "air_hloc/localise/correspondences.h"
#include "air_hloc/localise/match_schedule.h"
#include "air_hloc/map/map.h"
#include "air_hloc/pose/pose_confidence.h"

namespace air_hloc {

// The connected components of the pairs' images under "shares at least min_shared_points
// 3D points": indices into pairs, ascending, the clusters ordered by their first pair.
std::vector<std::vector<int>> CovisibilityClusters(const Map& map,
                                                   const std::vector<PairMatches>& pairs,
                                                   int min_shared_points);

// Of one pose attempt per cluster (attempts not empty), the index of the pose to keep: the
// one with the most distinctive support (then inliers). Another cluster's pose lying
// ambiguity_min_distance / ambiguity_min_angle away competes with it as a runner-up
// (PoseConfidenceOptions), so the kept attempt is made not confident when such a pose has
// too large a share of the support.
int ChooseClusterPose(const PoseConfidenceOptions& options, std::vector<PoseAttempt>* attempts);

}  // namespace air_hloc
