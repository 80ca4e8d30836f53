// Local features of one image: keypoints in pixels and unit-norm descriptors.
#pragma once

#include <memory>
#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace air_hloc {

using KeypointMatrix = Eigen::Matrix<float, Eigen::Dynamic, 2, Eigen::RowMajor>;
// One descriptor per row, L2-normalised, so that a dot product is a cosine similarity.
using DescriptorMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct LocalFeatures {
  KeypointMatrix keypoints;      // (x, y) pixels in the original image, pixel centres at integers.
  Eigen::VectorXf scales;        // keypoint size in pixels (for triangulation checks and debug).
  DescriptorMatrix descriptors;  // N x D.

  int size() const { return static_cast<int>(keypoints.rows()); }
};

// Interface so that a learned model (SuperPoint ONNX, ...) can replace SIFT.
class LocalFeatureExtractor {
 public:
  virtual ~LocalFeatureExtractor() = default;
  // image: 8-bit, 1 or 3 channels. Returns false with *error set on failure.
  virtual bool Extract(const cv::Mat& image, LocalFeatures* features, std::string* error) const = 0;
  virtual int DescriptorDim() const = 0;
  virtual std::string Name() const = 0;
};

}  // namespace air_hloc
