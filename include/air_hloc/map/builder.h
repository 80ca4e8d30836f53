// Builds a map from posed mapping images.
#pragma once

#include <functional>
#include <string>

#include "air_hloc/features/backend.h"
#include "air_hloc/features/matcher.h"
#include "air_hloc/map/map.h"
#include "air_hloc/map/posed_image.h"
#include "air_hloc/map/triangulation.h"
#include "air_hloc/retrieval/vlad.h"

namespace air_hloc {

struct MapBuilderOptions {
  SiftOptions sift;
  VladOptions vlad;
  // Learned backends instead of SIFT / VLAD (features/backend.h): an ONNX model, its
  // configuration and name, stored in the map with the model's SHA-256. Empty models
  // (default): SIFT and VLAD. ONNX descriptors are stored at sift.descriptor_precision,
  // which must then not be uint8 (it holds non-negative RootSIFT values only).
  OnnxBackendSetup local_onnx;
  // What local_onnx's model outputs: "onnx_dense" (score and descriptor maps) or
  // "onnx_sparse" (keypoints, scores and descriptors).
  std::string local_onnx_kind = "onnx_dense";
  OnnxBackendSetup global_onnx;
  DnnOptions dnn;
  MatcherOptions matcher;
  // Use the dataset's depth maps to lift keypoints to 3D; false forces triangulation.
  bool use_depth = true;
  // Depth lifting: reject depth outside (min, max) metres and at depth edges where
  // neighbouring depth differs by more than this fraction.
  double min_depth = 0.1;
  double max_depth = 200.0;
  double max_depth_discontinuity = 0.05;
  // Lifted keypoints from different images merge into one 3D point (one id per track)
  // when matched and their lifted points agree within this distance (m).
  double merge_distance = 0.05;
  // Covisible pairs per image for matching (by pose proximity and viewing direction).
  int pairs_per_image = 8;
  // Matches of a pair are kept within this Sampson distance (px) of the epipolar geometry
  // given by the known poses.
  double max_epipolar_error = 4.0;
  TriangulationOptions triangulation;
  int num_threads = 0;  // 0: hardware concurrency.

  void Check() const;
};

// One mapping image's features as the builder makes them: reads the image, checks its size
// against the camera, extracts and rounds the descriptors to the map's storage precision.
// With a global descriptor, also its vector for the image in *global_out.
bool ExtractImageFeatures(const LocalFeatureExtractor& extractor, const std::string& image_path,
                          const Camera& camera, DescriptorPrecision precision,
                          LocalFeatures* features, std::string* error,
                          const GlobalDescriptor* global = nullptr,
                          Eigen::VectorXf* global_out = nullptr);

// The retrieval database from the map images' in-memory descriptors: a VLAD codebook
// learned from them, one VLAD row per image, global_model "vlad".
bool BuildVladDatabase(const VladOptions& options, int num_threads, Map* map, std::string* error);

// progress(done, total, stage) is called as images are processed.
using ProgressCallback = std::function<void(int, int, const std::string&)>;

bool BuildMap(const MapBuilderOptions& options, const PosedImageSet& images, Map* map,
              std::string* error, const ProgressCallback& progress = nullptr);

}  // namespace air_hloc
