// Guided matching: with a known pose, a 3D point is matched to the query keypoints near its
// projection only, so the search is bounded by a radius instead of spanning the image.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "air_hloc/features/local_features.h"
#include "air_hloc/geometry/camera.h"
#include "air_hloc/geometry/rigid3.h"

namespace air_hloc {

// Guided matching (beyond the paper): once AIR has a pose, the 3D points seen by the top-k
// retrieved images are projected into the query and matched to query keypoints near them,
// and the pose is refined on all inliers. A projection-bounded search costs a fraction of a
// full descriptor matching, so the pairs that AIR and early exit skip still add accuracy.
struct GuidedMatchingOptions {
  bool enabled = true;
  // Search radius around each projected point. The pose is already verified, so true
  // matches land within a pixel or two; on gallery/street 2 px gave a lower median error
  // than 3-6 px (wider radii admit near-duplicates that the ratio test keeps).
  double radius_px = 2.0;
  double ratio = 0.8;           // Lowe ratio: best against second-best candidate distance
  double min_similarity = 0.7;  // descriptor dot-product floor for a guided match

  void Check() const;  // Throws std::invalid_argument.
};

// Matches world points to one query's keypoints under one pose. The keypoints are bucketed
// once on a grid (CSR layout) whose cells are at least the search radius, so that each
// search visits the 3 x 3 cells around the projection.
class GuidedMatcher {
 public:
  // Throws std::invalid_argument on bad options.
  GuidedMatcher(const GuidedMatchingOptions& options, const LocalFeatures& query,
                const Camera& camera, const Rigid3d& cam_from_world);

  // The query keypoint matching a world point whose unit descriptor is descriptors.row(row),
  // or -1: the most similar keypoint within the radius of the point's projection, if it
  // passes the similarity floor and the ratio test against the runner-up there. Points
  // behind the camera or projecting off the grid (NaN included) match nothing.
  int Match(const Eigen::Vector3d& point_world, const DescriptorMatrix& descriptors, int row) const;

 private:
  // False for points off the grid, NaN included: the range is checked before the cast to
  // int, which is undefined for values an int cannot hold.
  bool CellOf(double x, double y, int* cx, int* cy) const;

  // Bounds the grid's memory whatever the radius and the image size.
  static constexpr double kMaxCells = 1 << 20;

  const GuidedMatchingOptions options_;
  const LocalFeatures& query_;
  const Camera& camera_;
  const Rigid3d cam_from_world_;
  double cell_ = 1;
  int width_ = 0, height_ = 0;
  std::vector<int> start_;  // keypoints of cell c: order_[start_[c]] .. order_[start_[c + 1] - 1]
  std::vector<int> order_;
};

}  // namespace air_hloc
