#include "air_hloc/io/colmap_model.h"

#include <cmath>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

#include "air_hloc/util/file_util.h"

namespace air_hloc {
namespace {

// COLMAP's camera model ids (src/colmap/sensor/models.h). Models air_hloc's Camera does not
// implement have supported = false: reading them fails with their name.
struct ColmapModelEntry {
  int id;
  const char* name;
  bool supported;
  CameraModel model;
};
constexpr ColmapModelEntry kColmapModels[] = {
    {0, "SIMPLE_PINHOLE", true, CameraModel::kSimplePinhole},
    {1, "PINHOLE", true, CameraModel::kPinhole},
    {2, "SIMPLE_RADIAL", true, CameraModel::kSimpleRadial},
    {3, "RADIAL", true, CameraModel::kRadial},
    {4, "OPENCV", true, CameraModel::kOpenCV},
    {5, "OPENCV_FISHEYE", true, CameraModel::kOpenCVFisheye},
    {6, "FULL_OPENCV", true, CameraModel::kFullOpenCV},
    {7, "FOV", false, CameraModel::kPinhole},
    {8, "SIMPLE_RADIAL_FISHEYE", false, CameraModel::kPinhole},
    {9, "RADIAL_FISHEYE", false, CameraModel::kPinhole},
    {10, "THIN_PRISM_FISHEYE", false, CameraModel::kPinhole},
};

bool AllExist(const std::string& dir, const char* ext) {
  for (const char* base : {"cameras", "images", "points3D"}) {
    if (!FileExists(JoinPath(dir, std::string(base) + ext))) return false;
  }
  return true;
}

}  // namespace

int ColmapModelId(CameraModel model) {
  for (const ColmapModelEntry& e : kColmapModels) {
    if (e.supported && e.model == model) return e.id;
  }
  return -1;
}

bool CameraModelFromColmapId(int id, CameraModel* model, std::string* name) {
  for (const ColmapModelEntry& e : kColmapModels) {
    if (e.id != id) continue;
    if (name) *name = e.name;
    if (e.supported) *model = e.model;
    return e.supported;
  }
  if (name) *name = "unknown model id " + std::to_string(id);
  return false;
}

bool ColmapModel::Validate(std::string* error) const {
  std::unordered_set<uint32_t> camera_ids;
  for (const ColmapCamera& c : cameras) {
    if (!camera_ids.insert(c.camera_id).second) {
      *error = "camera id " + std::to_string(c.camera_id) + " appears twice";
      return false;
    }
    std::string why;
    if (!c.camera.IsValid(&why)) {
      *error = "camera " + std::to_string(c.camera_id) + ": " + why;
      return false;
    }
  }
  std::unordered_map<uint32_t, const ColmapImage*> image_by_id;
  for (const ColmapImage& im : images) {
    const std::string what = "image " + std::to_string(im.image_id) + " (" + im.name + ")";
    if (!image_by_id.emplace(im.image_id, &im).second) {
      *error = "image id " + std::to_string(im.image_id) + " appears twice";
      return false;
    }
    if (!camera_ids.count(im.camera_id)) {
      *error =
          what + " refers to camera " + std::to_string(im.camera_id) + ", which is not defined";
      return false;
    }
    if (im.name.empty()) {
      *error = "image " + std::to_string(im.image_id) + " has no name";
      return false;
    }
    if (im.points2d.size() != im.point3d_ids.size()) {
      *error = what + ": points2D and POINT3D_IDs differ in count";
      return false;
    }
    const Eigen::Quaterniond& q = im.cam_from_world.rotation;
    if (!q.coeffs().allFinite() || !im.cam_from_world.translation.allFinite() ||
        std::abs(q.norm() - 1.0) > 1e-3) {
      *error = what + " has a non-finite pose or a quaternion that is not unit";
      return false;
    }
    for (const Eigen::Vector2d& p : im.points2d) {
      if (!p.allFinite()) {
        *error = what + " has a non-finite point2D";
        return false;
      }
    }
  }
  std::unordered_set<int64_t> point_ids;
  for (const ColmapPoint3D& p : points3d) {
    const std::string what = "3D point " + std::to_string(p.point3d_id);
    if (p.point3d_id < 0 || !point_ids.insert(p.point3d_id).second) {
      *error = what + " is negative or appears twice";
      return false;
    }
    if (!p.xyz.allFinite()) {
      *error = what + " is not finite";
      return false;
    }
    for (const ColmapTrackElement& t : p.track) {
      auto it = image_by_id.find(t.image_id);
      if (it == image_by_id.end()) {
        *error =
            what + " is observed in image " + std::to_string(t.image_id) + ", which is not defined";
        return false;
      }
      if (t.point2d_idx >= it->second->points2d.size()) {
        *error = what + " is observed at point2D " + std::to_string(t.point2d_idx) + " of image " +
                 std::to_string(t.image_id) + ", which has only " +
                 std::to_string(it->second->points2d.size());
        return false;
      }
    }
  }
  for (const ColmapImage& im : images) {
    for (int64_t id : im.point3d_ids) {
      if (id != kColmapNoPoint3D && !point_ids.count(id)) {
        *error = "image " + std::to_string(im.image_id) + " (" + im.name + ") refers to 3D point " +
                 std::to_string(id) + ", which is not defined";
        return false;
      }
    }
  }
  return true;
}

bool ReadColmapModel(const std::string& dir, ColmapModel* model, std::string* error) {
  ColmapModel result;
  bool ok;
  if (AllExist(dir, ".bin")) {
    ok = ReadColmapBinary(dir, &result, error);
  } else if (AllExist(dir, ".txt")) {
    ok = ReadColmapText(dir, &result, error);
  } else {
    *error =
        dir + " is not a COLMAP model: it needs cameras, images and points3D, all .bin or all .txt";
    return false;
  }
  if (!ok) return false;
  std::string what;
  if (!result.Validate(&what)) {
    *error = "COLMAP model " + dir + ": " + what;
    return false;
  }
  *model = std::move(result);
  return true;
}

bool WriteColmapModel(const std::string& dir, ColmapFormat format, const ColmapModel& model,
                      std::string* error) {
  std::string what;
  if (!model.Validate(&what)) {
    *error = "cannot write the COLMAP model to " + dir + ": " + what;
    return false;
  }
  if (!MakeDirectories(dir, error)) return false;
  return format == ColmapFormat::kBinary ? WriteColmapBinary(dir, model, error)
                                         : WriteColmapText(dir, model, error);
}

}  // namespace air_hloc
