// Sparse learned local features through ONNX: models that output keypoints, scores and
// descriptors directly, as XFeat, ALIKED and LightGlue-ONNX's SuperPoint exports do. The
// C++ side only checks, selects and maps them back to the image (OnnxConfig's `keypoints`,
// `scores`, `descriptors`, `descriptor_layout`, `threshold`, `max_keypoints`).
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "air_hloc/features/local_features.h"
#include "air_hloc/features/onnx_features.h"

namespace air_hloc {

// A sparse model's three outputs -> features of an image_width x image_height image.
// keypoints: N x 2 or 1 x N x 2, (x, y) in model-input pixels (pixel centres at integers);
// scores: N values (N, 1 x N or N x 1); descriptors: N x D or 1 x N x D with
// descriptor_layout "nd", D x N or 1 x D x N with "dn". Keeps scores >= threshold, the
// strongest max_keypoints first; L2-normalises the descriptors. False with *error naming
// the output on a shape that does not fit these, a keypoint outside the model input, or a
// non-finite value.
bool SparseFeaturesFromOutputs(const OnnxConfig& config, const cv::Mat& keypoints,
                               const cv::Mat& scores, const cv::Mat& descriptors, int image_width,
                               int image_height, LocalFeatures* features, std::string* error);

class OnnxSparseExtractor : public LocalFeatureExtractor {
 public:
  // Loads the model and runs it once on a blank image, so that a model the engine cannot
  // run, or whose outputs do not have the shapes above, fails here; the descriptor
  // dimension is then known.
  static bool Create(const std::string& model_path, const OnnxConfig& config, const DnnOptions& dnn,
                     const std::string& name, std::unique_ptr<OnnxSparseExtractor>* extractor,
                     std::string* error);
  ~OnnxSparseExtractor() override;
  bool Extract(const cv::Mat& image, LocalFeatures* features, std::string* error) const override;
  int DescriptorDim() const override { return dim_; }
  std::string Name() const override { return name_; }

 private:
  OnnxSparseExtractor() = default;
  std::unique_ptr<OnnxEngine> net_;
  OnnxConfig config_;
  std::string name_;
  int dim_ = 0;
};

}  // namespace air_hloc
