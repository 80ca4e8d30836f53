// The pose stage of the localiser (localiser.h): PnP with LO-RANSAC on the 2D-3D
// correspondences of some pairs, the repeated-structure check (pose/pose_confidence.h) and
// refinement on the inliers; with covisibility clustering (localise/covisibility.h), a pose
// per cluster of covisible pairs and the best kept.
#pragma once

#include <vector>

#include "air_hloc/features/local_features.h"
#include "air_hloc/geometry/camera.h"
#include "air_hloc/localise/correspondences.h"
#include "air_hloc/localise/match_schedule.h"
#include "air_hloc/localise/options.h"
#include "air_hloc/map/map.h"

namespace air_hloc {

// *attempt gets the pose, or why there is none (too few correspondences or inliers, not
// confident, refinement failed); a pose that is not confident keeps its unrefined
// cam_from_world and its support.
void EstimatePoseFromPairs(const LocaliserOptions& options, const Map& map,
                           const LocalFeatures& query, const Camera& camera,
                           const std::vector<PairMatches>& pairs, PoseAttempt* attempt);

}  // namespace air_hloc
