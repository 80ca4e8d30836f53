// Learned backends through an ONNX engine (features/onnx_engine.h: cv::dnn, or ONNX
// Runtime where built): a SuperPoint-style dense local feature extractor and an image ->
// vector global descriptor. The configuration
// (input size, normalisation, output names, post-processing) is text stored in the map
// with the model's SHA-256 (features/backend.h), so queries run exactly what built the map.
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "air_hloc/features/local_features.h"
#include "air_hloc/features/onnx_engine.h"
#include "air_hloc/retrieval/global_descriptor.h"

namespace air_hloc {

// "key=value" lines; unknown keys are errors, missing keys keep these defaults. ToText()
// writes every key in a fixed order, which is what the map stores.
struct OnnxConfig {
  // Input: the image is converted to `color` (gray, rgb, bgr), resized to
  // input_width x input_height, then value * scale, minus mean, divided by std (one value,
  // or one per channel).
  int input_width = 640;
  int input_height = 480;
  std::string color = "gray";
  double scale = 1.0 / 255.0;
  std::vector<double> mean = {0.0};
  std::vector<double> std = {1.0};
  // Output names. Dense: `scores` is either cell logits (cell * cell + 1 channels at 1/cell
  // resolution, the last a dustbin, as SuperPoint) or a one-channel full-resolution score
  // map; `descriptors` is a D-channel map (any resolution), sampled bilinearly. Global:
  // `output`, flattened.
  std::string scores = "scores";
  std::string descriptors = "descriptors";
  // Sparse (features/onnx_sparse.h), with `scores` and `descriptors` above: `keypoints`
  // names the N x 2 keypoint output; descriptor_layout says whether `descriptors` is N x D
  // ("nd", as XFeat, ALIKED and LightGlue-ONNX export them) or D x N ("dn", as hloc stores
  // them).
  std::string keypoints = "keypoints";
  std::string descriptor_layout = "nd";
  std::string output = "global";
  // Dense post-processing (SuperPoint's defaults): cell size, non-maximum suppression
  // radius (px), border (px) without keypoints, keypoint cap (strongest first), and the
  // smallest score kept. Sparse: max_keypoints and threshold the same; cell is the keypoint
  // size stored (px of the model input).
  int cell = 8;
  int nms_radius = 4;
  int border = 4;
  int max_keypoints = 1024;
  double threshold = 0.005;

  static bool FromText(const std::string& text, OnnxConfig* config, std::string* error);
  std::string ToText() const;
  void Check() const;  // Throws std::invalid_argument.
};

// The model input for an image, as the config says: colour conversion, resize
// (INTER_AREA), scale, mean, std; a 1 x C x input_height x input_width CV_32F blob.
cv::Mat OnnxInputBlob(const cv::Mat& image, const OnnxConfig& config);
// False with *error unless the image is 8-bit with 1 or 3 channels.
bool CheckOnnxInputImage(const cv::Mat& image, std::string* error);

// Post-processing steps, exposed for tests.
// Cell logits (C = cell * cell + 1 channels, h x w cells, channel-major) -> an
// (h * cell) x (w * cell) CV_32F probability map: softmax over the channels, dustbin
// dropped, depth-to-space (channel c is pixel (c / cell, c % cell) of its cell).
cv::Mat CellLogitsToScoreMap(const float* logits, int channels, int cells_h, int cells_w, int cell);
struct ScoredKeypoint {
  float x, y, score;
};
// Local maxima of a score map: scores >= threshold, strictly the largest within
// nms_radius (ties: the first in row-major order), at least border px from the edge,
// strongest first, at most max_keypoints.
std::vector<ScoredKeypoint> SelectKeypoints(const cv::Mat& scores, int nms_radius, int border,
                                            int max_keypoints, double threshold);
// Bilinear samples of a D x h x w descriptor map at pixel positions of a width x height
// image (pixel centres, as SuperPoint's grid_sample with align_corners = false), L2
// normalised; one row per keypoint.
DescriptorMatrix SampleDescriptors(const float* map, int dim, int h, int w, int width, int height,
                                   const std::vector<ScoredKeypoint>& keypoints);

class OnnxDenseExtractor : public LocalFeatureExtractor {
 public:
  // Loads the model and runs it once on a blank image, so a model that the engine cannot
  // run fails here (with the engine's message) and the descriptor dimension is known.
  static bool Create(const std::string& model_path, const OnnxConfig& config, const DnnOptions& dnn,
                     const std::string& name, std::unique_ptr<OnnxDenseExtractor>* extractor,
                     std::string* error);
  ~OnnxDenseExtractor() override;
  bool Extract(const cv::Mat& image, LocalFeatures* features, std::string* error) const override;
  int DescriptorDim() const override { return dim_; }
  std::string Name() const override { return name_; }

 private:
  OnnxDenseExtractor() = default;
  std::unique_ptr<OnnxEngine> net_;
  OnnxConfig config_;
  std::string name_;
  int dim_ = 0;
};

class OnnxGlobalDescriptor : public GlobalDescriptor {
 public:
  static bool Create(const std::string& model_path, const OnnxConfig& config, const DnnOptions& dnn,
                     const std::string& name, std::unique_ptr<OnnxGlobalDescriptor>* descriptor,
                     std::string* error);
  ~OnnxGlobalDescriptor() override;
  bool Compute(const cv::Mat& image, const LocalFeatures& features, Eigen::VectorXf* descriptor,
               std::string* error) const override;
  int Dim() const override { return dim_; }
  std::string Name() const override { return name_; }

 private:
  OnnxGlobalDescriptor() = default;
  std::unique_ptr<OnnxEngine> net_;
  OnnxConfig config_;
  std::string name_;
  int dim_ = 0;
};

}  // namespace air_hloc
