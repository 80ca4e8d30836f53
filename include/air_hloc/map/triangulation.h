// Multi-view triangulation of tracks with known poses.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "air_hloc/geometry/camera.h"
#include "air_hloc/geometry/rigid3.h"

namespace air_hloc {

struct TriangulationOptions {
  // Maximum reprojection error (px) of an observation kept in the track.
  double max_reprojection_error = 4.0;
  // Minimum angle (deg) between the most divergent rays; small angles give unstable depth.
  double min_triangulation_angle = 1.5;
  int min_track_length = 2;
  // Refine each point with Ceres (Huber loss) on its kept observations.
  bool refine = true;
  // Huber loss scale (px) of the refinement.
  double refine_loss_scale = 1.0;

  void Check() const;
};

struct TrackObservation {
  const Camera* camera;
  Rigid3d cam_from_world;
  Eigen::Vector2d pixel;
};

struct TriangulationResult {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  std::vector<int> inlier_observations;  // indices into the input track
  double mean_reprojection_error = 0;
};

// DLT over all observations, then outlier removal by reprojection error, cheirality and
// angle checks, then optional refinement. False if the track does not survive (or on bad
// input: a null camera, an invalid camera, non-finite values). Observations whose pixel
// cannot be undistorted are dropped as outliers. Throws std::invalid_argument on bad options.
bool TriangulateTrack(const TriangulationOptions& options,
                      const std::vector<TrackObservation>& track, TriangulationResult* result);

}  // namespace air_hloc
