// The in-memory map: an SfM-style model (cameras, posed images with keypoints,
// descriptors and keypoint-to-3D ids, shared 3D points) plus the retrieval database.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "air_hloc/features/local_features.h"
#include "air_hloc/features/sift.h"
#include "air_hloc/geometry/camera.h"
#include "air_hloc/geometry/rigid3.h"
#include "air_hloc/retrieval/vlad.h"

namespace air_hloc {

constexpr int64_t kNoPoint3D = -1;

struct MapImage {
  std::string name;  // relative to the dataset root, e.g. seq-01/frame-000000.color.jpg
  int camera_id = 0;  // index into Map::cameras
  Rigid3d cam_from_world;
  LocalFeatures features;
  std::vector<int64_t> point3d_ids;  // one per keypoint; kNoPoint3D when none.
};

struct MapPoint {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  float error = 0;          // mean reprojection error (px) over the track.
  int32_t track_length = 0;  // observing images.
};

// Thresholds derived by air_hloc_calibrate, stored with the map.
struct CalibratedThresholds {
  bool valid = false;
  double gamma_low = 0;
  double gamma_high = 0;
};

struct Map {
  std::vector<Camera> cameras;
  std::vector<MapImage> images;
  std::vector<MapPoint> points3d;

  // Retrieval database: one unit row per image, same order as images.
  DescriptorMatrix global_descriptors;
  std::string global_model = "vlad";
  VladModel vlad;

  // How the features were made, so queries are extracted the same way.
  SiftOptions sift;
  CalibratedThresholds calibrated;

  int NumImages() const { return static_cast<int>(images.size()); }
  // Consistency checks (sizes, ids in range); false with *error naming the problem.
  bool Validate(std::string* error) const;
};

}  // namespace air_hloc
