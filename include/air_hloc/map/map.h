// The in-memory map: an SfM-style model (cameras, posed images with keypoints,
// descriptors and keypoint-to-3D ids, shared 3D points) plus the retrieval database.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "air_hloc/features/backend.h"
#include "air_hloc/features/local_features.h"
#include "air_hloc/features/sift.h"
#include "air_hloc/geometry/camera.h"
#include "air_hloc/geometry/rigid3.h"
#include "air_hloc/pose/trust_model.h"
#include "air_hloc/retrieval/vlad.h"

namespace air_hloc {

constexpr int64_t kNoPoint3D = -1;

struct MapImage {
  std::string name;   // relative to the dataset root, e.g. seq-01/frame-000000.color.jpg
  int camera_id = 0;  // index into Map::cameras
  Rigid3d cam_from_world;
  LocalFeatures features;
  std::vector<int64_t> point3d_ids;  // one per keypoint; kNoPoint3D when none.
};

struct MapPoint {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  float error = 0;           // mean reprojection error (px) over the track.
  int32_t track_length = 0;  // observing images.
};

// Thresholds derived by air_hloc_calibrate, stored with the map.
struct CalibratedThresholds {
  bool valid = false;
  double gamma_low = 0;
  double gamma_high = 0;
};

// One image's keypoints and 3D ids as views, valid while the map lives.
struct ImageFeatureView {
  const float* keypoints = nullptr;      // size x 2, row-major, pixels
  const int64_t* point3d_ids = nullptr;  // size entries, kNoPoint3D when none
  int size = 0;
  Eigen::Vector2d Keypoint(int i) const {
    return Eigen::Vector2d(keypoints[2 * i], keypoints[2 * i + 1]);
  }
};

// Feature arrays that stay in a memory-mapped map file (ReadMap with
// MapLoadOptions::memory_map) instead of being copied into MapImage: every image's rows
// concatenated, image i owning rows [first_row[i], first_row[i + 1]). Read-only, and shared
// by copies of the Map, so a copy keeps the mapping alive after the original is gone.
struct MappedFeatures {
  std::shared_ptr<const void> owner;     // the mapping; unmapped with the last reference
  const float* keypoints = nullptr;      // rows x 2
  const float* scales = nullptr;         // rows
  const int64_t* point3d_ids = nullptr;  // rows
  const uint8_t* descriptors = nullptr;  // rows x descriptor_dim in descriptor_encoding
  DescriptorPrecision descriptor_encoding = DescriptorPrecision::kFloat32;
  int descriptor_dim = 0;
  int64_t num_rows = 0;  // rows the arrays hold
  // Empty when a read lease keeps the mapping intact if the file is overwritten in place
  // (util/mapping_guard.h); otherwise why not (e.g. a file system without leases).
  std::string unguarded_reason;
  std::vector<int64_t> first_row;  // NumImages() + 1 entries, non-decreasing, last num_rows

  int64_t NumRows(int image) const { return first_row[image + 1] - first_row[image]; }
};

struct Map {
  std::vector<Camera> cameras;
  std::vector<MapImage> images;
  std::vector<MapPoint> points3d;

  // Retrieval database: one unit row per image, same order as images.
  DescriptorMatrix global_descriptors;
  std::string global_model = "vlad";
  VladModel vlad;

  // How the features were made, so queries are extracted the same way: the backends, and
  // the built-in SIFT's options (whose descriptor_precision is the storage of every
  // backend's descriptors).
  MapBackends backends;
  SiftOptions sift;
  CalibratedThresholds calibrated;
  // In-map score and covariance calibration from air_hloc_calibrate (optional section TRST;
  // invalid for maps written before it).
  TrustModel trust;

  // Set by a memory-mapped load: then every image's features and 3D ids come from here and
  // images[i].features / point3d_ids stay empty. Null for maps built or fully loaded.
  std::shared_ptr<const MappedFeatures> mapped_features;

  int NumImages() const { return static_cast<int>(images.size()); }

  // Feature access that works for in-memory and memory-mapped maps alike; code that reads a
  // loaded map uses these rather than images[i].features / point3d_ids.
  ImageFeatureView Features(int image) const;
  // The image's float32 descriptors: its own rows when they are in memory, otherwise
  // decoded into *scratch (which is then returned; a null scratch uses a per-thread buffer,
  // valid until the thread's next such call). One scratch per thread: a mapped map's
  // descriptors are decoded on every call (float16: about 0.1 ms per 1000 x 128 image).
  const DescriptorMatrix& Descriptors(int image, DescriptorMatrix* scratch) const;
  // A full copy (keypoints, scales, descriptors), e.g. for a pseudo-query.
  void CopyFeatures(int image, LocalFeatures* out) const;
  bool IsMemoryMapped() const { return mapped_features != nullptr; }
  // Consistency checks (sizes, ids in range, finite values); false with *error naming the
  // problem. For a mapped map this reads its keypoints, scales and 3D ids (20 of the about
  // 276 bytes per keypoint of a float16 map), never its descriptors, so that an
  // out-of-range 3D id is caught before anything dereferences it.
  bool Validate(std::string* error) const;
};

}  // namespace air_hloc
