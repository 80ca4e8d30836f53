// COLMAP sparse models (cameras, images, points3D), binary (.bin) and text (.txt), as COLMAP
// documents them ("Output Format"). The structs hold the files' contents verbatim, in
// COLMAP's conventions: image coordinates with the upper-left pixel's centre at (0.5, 0.5),
// and principal points in that frame. colmap_map.h converts to and from a Map (air_hloc
// puts pixel centres at integers).
//
// Fields read and written: every field of the three files. Used by the conversion: camera
// model, size and parameters; image pose (cam_from_world), camera and name; points2D with
// their POINT3D_IDs; 3D point position, error and track. The colour is kept here and
// written back, but the Map has none (export writes grey). COLMAP 3.12's rigs and frames
// files, when present, are ignored: each image is taken with its own pose.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "air_hloc/geometry/camera.h"
#include "air_hloc/geometry/rigid3.h"

namespace air_hloc {

// COLMAP's "no 3D point" for a point2D (the text files write -1).
constexpr int64_t kColmapNoPoint3D = -1;

struct ColmapCamera {
  uint32_t camera_id = 0;
  Camera camera;  // model, width, height, params in COLMAP's order and pixel convention
};

struct ColmapImage {
  uint32_t image_id = 0;
  uint32_t camera_id = 0;
  std::string name;
  Rigid3d cam_from_world;
  std::vector<Eigen::Vector2d> points2d;  // COLMAP pixel convention
  std::vector<int64_t> point3d_ids;       // one per point2D, kColmapNoPoint3D when none
};

struct ColmapTrackElement {
  uint32_t image_id = 0;
  uint32_t point2d_idx = 0;
};

struct ColmapPoint3D {
  int64_t point3d_id = 0;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  uint8_t rgb[3] = {128, 128, 128};
  double error = 0;  // mean reprojection error (px)
  std::vector<ColmapTrackElement> track;
};

struct ColmapModel {
  std::vector<ColmapCamera> cameras;
  std::vector<ColmapImage> images;
  std::vector<ColmapPoint3D> points3d;

  // Ids unique, every image's camera and every track element's image and point2D exist,
  // finite values, valid cameras. False with *error naming the first problem.
  bool Validate(std::string* error) const;
};

enum class ColmapFormat { kBinary, kText };

// COLMAP's numeric model id (cameras.bin) for a model air_hloc supports, and back. COLMAP
// names are CameraModelName()'s. The one table of the mapping is in colmap_model.cc.
int ColmapModelId(CameraModel model);
// False for an id COLMAP does not define or air_hloc does not support; *name gets COLMAP's
// name for the id where it defines one (for the error message).
bool CameraModelFromColmapId(int id, CameraModel* model, std::string* name);

// Reads DIR/{cameras,images,points3D}.bin, or the .txt files when the .bin files are not
// all there. Fails with the file (and for text, the line) and the problem; validates.
bool ReadColmapModel(const std::string& dir, ColmapModel* model, std::string* error);
// Writes the three files of the format into DIR (created when missing), each atomically.
bool WriteColmapModel(const std::string& dir, ColmapFormat format, const ColmapModel& model,
                      std::string* error);

// The format-specific halves, used by the two functions above.
bool ReadColmapBinary(const std::string& dir, ColmapModel* model, std::string* error);
bool ReadColmapText(const std::string& dir, ColmapModel* model, std::string* error);
bool WriteColmapBinary(const std::string& dir, const ColmapModel& model, std::string* error);
bool WriteColmapText(const std::string& dir, const ColmapModel& model, std::string* error);

}  // namespace air_hloc
