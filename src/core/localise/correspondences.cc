#include "air_hloc/localise/correspondences.h"

#include "air_hloc/pose/absolute_pose.h"

namespace air_hloc {

bool Correspondences::Add(const LocalFeatures& query, int query_keypoint, const Map& map,
                          int64_t point_id) {
  const uint64_t key =
      (static_cast<uint64_t>(query_keypoint) << 40) ^ static_cast<uint64_t>(point_id);
  if (!seen_.insert(key).second) return false;
  points2d.emplace_back(query.keypoints(query_keypoint, 0), query.keypoints(query_keypoint, 1));
  points3d.push_back(map.points3d[point_id].xyz);
  query_idx.push_back(query_keypoint);
  point_ids.push_back(point_id);
  return true;
}

void AddCorrespondences(const Map& map, const LocalFeatures& query, const PairMatches& pair,
                        Correspondences* corr) {
  const ImageFeatureView image = map.Features(pair.image_idx);
  const int64_t num_points = static_cast<int64_t>(map.points3d.size());
  for (const FeatureMatch& m : pair.matches) {
    const int64_t pid = image.point3d_ids[m.db_idx];
    if (pid < 0 || pid >= num_points) continue;
    corr->Add(query, m.query_idx, map, pid);
  }
}

int CountAgreeing(const Map& map, const LocalFeatures& query, const Camera& camera,
                  const PairMatches& pair, const Rigid3d& cam_from_world, double max_error_px,
                  int* total) {
  Correspondences corr;
  AddCorrespondences(map, query, pair, &corr);
  if (total) *total = corr.size();
  return static_cast<int>(
      ExplainedCorrespondences(cam_from_world, corr.points2d, corr.points3d, camera, max_error_px)
          .size());
}

}  // namespace air_hloc
