#include "air_hloc/map/map.h"

#include <cmath>
#include <unordered_set>

namespace air_hloc {
namespace {

bool Fail(std::string* error, const std::string& message) {
  if (error) *error = "invalid map: " + message;
  return false;
}

bool AllFinite(const float* data, size_t size) {
  for (size_t i = 0; i < size; ++i) {
    if (!std::isfinite(data[i])) return false;
  }
  return true;
}

}  // namespace

bool Map::Validate(std::string* error) const {
  for (size_t c = 0; c < cameras.size(); ++c) {
    const Camera& camera = cameras[c];
    if (camera.width <= 0 || camera.height <= 0 ||
        static_cast<int>(camera.params.size()) != CameraModelNumParams(camera.model)) {
      return Fail(error, "camera " + std::to_string(c) + " has a bad size or parameter count");
    }
    for (double p : camera.params) {
      if (!std::isfinite(p)) return Fail(error, "camera " + std::to_string(c) + " is not finite");
    }
  }

  const int num_points = static_cast<int>(points3d.size());
  int descriptor_dim = -1;
  std::unordered_set<std::string> names;
  for (size_t i = 0; i < images.size(); ++i) {
    const MapImage& image = images[i];
    const std::string what = "image " + std::to_string(i) + " (" + image.name + ")";
    if (image.name.empty()) return Fail(error, "image " + std::to_string(i) + " has no name");
    if (!names.insert(image.name).second) return Fail(error, what + " appears twice");
    if (image.camera_id < 0 || image.camera_id >= static_cast<int>(cameras.size())) {
      return Fail(error, what + " has camera id " + std::to_string(image.camera_id) + " of " +
                             std::to_string(cameras.size()) + " cameras");
    }
    const Eigen::Quaterniond& q = image.cam_from_world.rotation;
    if (!q.coeffs().allFinite() || std::abs(q.norm() - 1.0) > 1e-6 ||
        !image.cam_from_world.translation.allFinite()) {
      return Fail(error, what + " has a non-finite pose or a non-unit quaternion");
    }
    const LocalFeatures& f = image.features;
    const Eigen::Index n = f.keypoints.rows();
    if (f.scales.size() != n || f.descriptors.rows() != n ||
        static_cast<Eigen::Index>(image.point3d_ids.size()) != n) {
      return Fail(error, what + ": keypoints (" + std::to_string(n) + "), scales (" +
                             std::to_string(f.scales.size()) + "), descriptors (" +
                             std::to_string(f.descriptors.rows()) + ") and point ids (" +
                             std::to_string(image.point3d_ids.size()) + ") differ in number");
    }
    if (n > 0) {
      const int dim = static_cast<int>(f.descriptors.cols());
      if (descriptor_dim < 0) descriptor_dim = dim;
      if (dim != descriptor_dim || dim <= 0) {
        return Fail(error, what + " has descriptors of dimension " + std::to_string(dim) +
                               ", other images " + std::to_string(descriptor_dim));
      }
    }
    if (!AllFinite(f.keypoints.data(), f.keypoints.size()) ||
        !AllFinite(f.scales.data(), f.scales.size())) {
      return Fail(error, what + " has non-finite keypoints");
    }
    for (int64_t id : image.point3d_ids) {
      if (id != kNoPoint3D && (id < 0 || id >= num_points)) {
        return Fail(error, what + " refers to 3D point " + std::to_string(id) + " of " +
                               std::to_string(num_points));
      }
    }
  }

  for (size_t p = 0; p < points3d.size(); ++p) {
    if (!points3d[p].xyz.allFinite() || !std::isfinite(points3d[p].error) ||
        points3d[p].track_length < 0) {
      return Fail(error,
                  "3D point " + std::to_string(p) + " is not finite or has a negative track");
    }
  }

  if (global_descriptors.rows() != NumImages()) {
    return Fail(error, std::to_string(global_descriptors.rows()) + " global descriptors for " +
                           std::to_string(NumImages()) + " images");
  }
  if (vlad.pca_projection.size() > 0) {
    if (vlad.pca_mean.size() != vlad.pca_projection.cols() ||
        vlad.pca_projection.cols() != vlad.centers.size()) {
      return Fail(error, "VLAD PCA sizes do not match the codebook (" +
                             std::to_string(vlad.centers.rows()) + "x" +
                             std::to_string(vlad.centers.cols()) + ")");
    }
  } else if (vlad.pca_mean.size() > 0) {
    return Fail(error, "VLAD PCA mean without a projection");
  }
  if (global_model == "vlad" && vlad.centers.size() > 0) {
    if (descriptor_dim > 0 && vlad.centers.cols() != descriptor_dim) {
      return Fail(error, "VLAD codebook of dimension " + std::to_string(vlad.centers.cols()) +
                             " for local descriptors of dimension " +
                             std::to_string(descriptor_dim));
    }
    if (NumImages() > 0 && global_descriptors.cols() != vlad.OutputDim()) {
      return Fail(error, "global descriptors of dimension " +
                             std::to_string(global_descriptors.cols()) + ", VLAD gives " +
                             std::to_string(vlad.OutputDim()));
    }
  }
  return true;
}

}  // namespace air_hloc
