#include "air_hloc/map/map.h"

#include <cmath>
#include <cstring>
#include <stdexcept>
#include <unordered_set>

#include "air_hloc/map/descriptor_codec.h"

namespace air_hloc {
namespace {

bool Fail(std::string* error, const std::string& message) {
  if (error) *error = "invalid map: " + message;
  return false;
}

// Both scans are branch-free so that they vectorise: they run over every keypoint of a
// map at load, also of a memory-mapped one.
bool AllFinite(const float* data, size_t size) {
  uint32_t bad = 0;
  for (size_t i = 0; i < size; ++i) {
    uint32_t bits;
    std::memcpy(&bits, data + i, sizeof(bits));
    bad |= static_cast<uint32_t>((bits & 0x7f800000u) == 0x7f800000u);  // inf or NaN
  }
  return bad == 0;
}

// True when every id is kNoPoint3D or in [0, num_points): id + 1 in [0, num_points] as
// unsigned (kNoPoint3D + 1 = 0; negative ids wrap to huge values).
bool IdsInRange(const int64_t* ids, size_t size, int64_t num_points) {
  static_assert(kNoPoint3D == -1, "the unsigned range test assumes kNoPoint3D == -1");
  uint64_t bad = 0;
  for (size_t i = 0; i < size; ++i) {
    bad |= static_cast<uint64_t>(static_cast<uint64_t>(ids[i]) + 1 >
                                 static_cast<uint64_t>(num_points));
  }
  return bad == 0;
}

// The retrieval database. Non-finite values would not fail later: an Inf or NaN row
// ranks first (or last) for every query.
bool ValidateRetrieval(const Map& map, int descriptor_dim, std::string* error) {
  if (map.global_descriptors.rows() != map.NumImages()) {
    return Fail(error, std::to_string(map.global_descriptors.rows()) + " global descriptors for " +
                           std::to_string(map.NumImages()) + " images");
  }
  if (map.NumImages() > 0 && map.global_descriptors.cols() == 0) {
    return Fail(error, "global descriptors have no dimensions");
  }
  if (map.vlad.pca_projection.size() > 0) {
    if (map.vlad.pca_mean.size() != map.vlad.pca_projection.cols() ||
        map.vlad.pca_projection.cols() != map.vlad.centers.size()) {
      return Fail(error, "VLAD PCA sizes do not match the codebook (" +
                             std::to_string(map.vlad.centers.rows()) + "x" +
                             std::to_string(map.vlad.centers.cols()) + ")");
    }
  } else if (map.vlad.pca_mean.size() > 0) {
    return Fail(error, "VLAD PCA mean without a projection");
  }
  if (map.global_model == "vlad" && map.vlad.centers.size() > 0) {
    if (descriptor_dim > 0 && map.vlad.centers.cols() != descriptor_dim) {
      return Fail(error, "VLAD codebook of dimension " + std::to_string(map.vlad.centers.cols()) +
                             " for local descriptors of dimension " +
                             std::to_string(descriptor_dim));
    }
    if (map.NumImages() > 0 && map.global_descriptors.cols() != map.vlad.OutputDim()) {
      return Fail(error, "global descriptors of dimension " +
                             std::to_string(map.global_descriptors.cols()) + ", VLAD gives " +
                             std::to_string(map.vlad.OutputDim()));
    }
  }
  if (map.vlad.centers.rows() > 0 && map.vlad.centers.cols() == 0) {
    return Fail(error, "VLAD codebook of dimension 0");
  }
  const struct {
    const char* name;
    const float* data;
    Eigen::Index size;
  } arrays[] = {
      {"global descriptors", map.global_descriptors.data(), map.global_descriptors.size()},
      {"VLAD codebook", map.vlad.centers.data(), map.vlad.centers.size()},
      {"VLAD PCA mean", map.vlad.pca_mean.data(), map.vlad.pca_mean.size()},
      {"VLAD PCA projection", map.vlad.pca_projection.data(), map.vlad.pca_projection.size()}};
  for (const auto& a : arrays) {
    if (!AllFinite(a.data, static_cast<size_t>(a.size))) {
      return Fail(error, std::string(a.name) + " are not finite");
    }
  }
  if (!(map.vlad.power > 0 && map.vlad.power <= 1)) {
    return Fail(error, "VLAD power " + std::to_string(map.vlad.power) + " is not in (0, 1]");
  }
  return true;
}

// Options stored with the map, applied to every query: the same ranges as their Check().
bool ValidateStoredOptions(const Map& map, std::string* error) {
  try {
    map.sift.Check();
  } catch (const std::invalid_argument& e) {
    return Fail(error, std::string("stored SIFT options: ") + e.what());
  }
  const CalibratedThresholds& c = map.calibrated;
  if (c.valid && !(c.gamma_low >= -1 && c.gamma_low <= c.gamma_high && c.gamma_high <= 1)) {
    return Fail(error, "calibrated thresholds " + std::to_string(c.gamma_low) + ", " +
                           std::to_string(c.gamma_high) + " are not ordered values in [-1, 1]");
  }
  return true;
}

}  // namespace

ImageFeatureView Map::Features(int image) const {
  ImageFeatureView view;
  if (mapped_features) {
    const MappedFeatures& m = *mapped_features;
    const int64_t first = m.first_row[image];
    view.keypoints = m.keypoints + 2 * first;
    view.point3d_ids = m.point3d_ids + first;
    view.size = static_cast<int>(m.NumRows(image));
    return view;
  }
  const MapImage& im = images[image];
  view.keypoints = im.features.keypoints.data();
  view.point3d_ids = im.point3d_ids.data();
  view.size = im.features.size();
  return view;
}

const DescriptorMatrix& Map::Descriptors(int image, DescriptorMatrix* scratch) const {
  if (!mapped_features) return images[image].features.descriptors;
  // A caller without scratch still gets a valid reference, per thread.
  thread_local DescriptorMatrix fallback;
  DescriptorMatrix* out = scratch ? scratch : &fallback;
  const MappedFeatures& m = *mapped_features;
  const int64_t first = m.first_row[image];
  const size_t value_size = EncodedValueSize(m.descriptor_encoding);
  DecodeDescriptorRows(m.descriptor_encoding,
                       m.descriptors + static_cast<size_t>(first) * m.descriptor_dim * value_size,
                       m.NumRows(image), m.descriptor_dim, out);
  return *out;
}

void Map::CopyFeatures(int image, LocalFeatures* out) const {
  if (!mapped_features) {
    *out = images[image].features;
    return;
  }
  const MappedFeatures& m = *mapped_features;
  const int64_t first = m.first_row[image];
  const Eigen::Index n = m.NumRows(image);
  out->keypoints = Eigen::Map<const KeypointMatrix>(m.keypoints + 2 * first, n, 2);
  out->scales = Eigen::Map<const Eigen::VectorXf>(m.scales + first, n);
  Descriptors(image, &out->descriptors);
}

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

  if (mapped_features) {
    // The layout, before any row is read through it.
    const MappedFeatures& m = *mapped_features;
    if (m.first_row.size() != images.size() + 1 || m.first_row.front() != 0 ||
        m.first_row.back() != m.num_rows) {
      return Fail(error, "memory-mapped features for " + std::to_string(m.first_row.size()) +
                             " row offsets, " + std::to_string(images.size()) + " images and " +
                             std::to_string(m.num_rows) + " rows do not fit together");
    }
    for (size_t i = 0; i < images.size(); ++i) {
      if (m.first_row[i + 1] < m.first_row[i]) {
        return Fail(error, "memory-mapped features: image " + std::to_string(i) +
                               " has a negative row count");
      }
    }
    if (m.num_rows > 0 && (m.keypoints == nullptr || m.scales == nullptr ||
                           m.point3d_ids == nullptr || m.descriptors == nullptr)) {
      return Fail(error, "memory-mapped features without arrays");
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
    // The image's arrays, from MapImage or from the mapping.
    Eigen::Index n = 0;
    int dim = 0;
    const float* keypoints = nullptr;
    const float* scales = nullptr;
    const int64_t* ids = nullptr;
    if (mapped_features) {
      const MappedFeatures& m = *mapped_features;
      if (image.features.keypoints.size() > 0 || image.features.scales.size() > 0 ||
          image.features.descriptors.size() > 0 || !image.point3d_ids.empty()) {
        return Fail(error, what + " has in-memory features in a memory-mapped map");
      }
      n = static_cast<Eigen::Index>(m.NumRows(i));
      dim = m.descriptor_dim;
      keypoints = m.keypoints + 2 * m.first_row[i];
      scales = m.scales + m.first_row[i];
      ids = m.point3d_ids + m.first_row[i];
    } else {
      const LocalFeatures& f = image.features;
      n = f.keypoints.rows();
      if (f.scales.size() != n || f.descriptors.rows() != n ||
          static_cast<Eigen::Index>(image.point3d_ids.size()) != n) {
        return Fail(error, what + ": keypoints (" + std::to_string(n) + "), scales (" +
                               std::to_string(f.scales.size()) + "), descriptors (" +
                               std::to_string(f.descriptors.rows()) + ") and point ids (" +
                               std::to_string(image.point3d_ids.size()) + ") differ in number");
      }
      dim = static_cast<int>(f.descriptors.cols());
      keypoints = f.keypoints.data();
      scales = f.scales.data();
      ids = image.point3d_ids.data();
    }
    if (n > 0) {
      if (descriptor_dim < 0) descriptor_dim = dim;
      if (dim != descriptor_dim || dim <= 0) {
        return Fail(error, what + " has descriptors of dimension " + std::to_string(dim) +
                               ", other images " + std::to_string(descriptor_dim));
      }
    }
    if (!AllFinite(keypoints, 2 * static_cast<size_t>(n)) ||
        !AllFinite(scales, static_cast<size_t>(n))) {
      return Fail(error, what + " has non-finite keypoints");
    }
    if (!IdsInRange(ids, static_cast<size_t>(n), num_points)) {
      for (Eigen::Index k = 0; k < n; ++k) {
        const int64_t id = ids[k];
        if (id != kNoPoint3D && (id < 0 || id >= num_points)) {
          return Fail(error, what + " refers to 3D point " + std::to_string(id) + " of " +
                                 std::to_string(num_points));
        }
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

  return ValidateRetrieval(*this, descriptor_dim, error) && ValidateStoredOptions(*this, error);
}

}  // namespace air_hloc
