// 2D-3D correspondences from a query's matches with mapping images, through the map's 3D
// points: every distinct 3D id per query keypoint, as hloc does.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <unordered_set>
#include <vector>

#include "air_hloc/features/local_features.h"
#include "air_hloc/features/matcher.h"
#include "air_hloc/geometry/camera.h"
#include "air_hloc/geometry/rigid3.h"
#include "air_hloc/map/map.h"

namespace air_hloc {

// Matches of the query against one mapping image.
struct PairMatches {
  int image_idx = -1;
  std::vector<FeatureMatch> matches;
};

struct Correspondences {
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
  std::vector<int> query_idx;
  std::vector<int64_t> point_ids;

  int size() const { return static_cast<int>(points2d.size()); }
  // Adds (query keypoint, map point) unless that pair is in already; false then.
  bool Add(const LocalFeatures& query, int query_keypoint, const Map& map, int64_t point_id);

 private:
  std::unordered_set<uint64_t> seen_;
};

// Adds the correspondences of one pair. Ids out of the map's range are skipped: a mapped
// map's ids are validated at load, but the file under a mapping can change afterwards
// (util/mapping_guard.h).
void AddCorrespondences(const Map& map, const LocalFeatures& query, const PairMatches& pair,
                        Correspondences* corr);

// Correspondences of one pair that reproject within max_error_px under cam_from_world;
// *total (may be null) gets the pair's correspondence count.
int CountAgreeing(const Map& map, const LocalFeatures& query, const Camera& camera,
                  const PairMatches& pair, const Rigid3d& cam_from_world, double max_error_px,
                  int* total);

}  // namespace air_hloc
