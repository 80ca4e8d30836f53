// Images with known poses, the input of the map builder: what a dataset reader
// (dataset/seven_scenes.h) or an importer produces, without depending on any of them.
#pragma once

#include <string>
#include <vector>

#include "air_hloc/geometry/camera.h"
#include "air_hloc/geometry/rigid3.h"

namespace air_hloc {

struct PosedImage {
  std::string name;        // relative to the root, e.g. seq-01/frame-000000.color.jpg
  std::string image_path;  // absolute or root-joined path
  std::string depth_path;  // empty when the frame has no depth
  int camera_id = 0;       // index into PosedImageSet::cameras
  bool has_pose = false;
  Rigid3d cam_from_world;  // inverse of the file's world_from_camera
  std::string condition;   // from queries.txt when present (day, blur, night), else empty
  // From queries.txt: metres to the nearest mapping camera; negative when unknown.
  double distance_to_map_m = -1;
};

struct PosedImageSet {
  std::string root;
  std::vector<Camera> cameras;
  std::vector<PosedImage> images;
};

}  // namespace air_hloc
