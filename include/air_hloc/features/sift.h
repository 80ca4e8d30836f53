// SIFT (OpenCV) with RootSIFT normalisation.
#pragma once

#include "air_hloc/features/local_features.h"

namespace air_hloc {

// How descriptors are stored in the map file (and rounded to at extraction, so that query
// and map descriptors see the same quantisation). Matching always runs in float32.
enum class DescriptorPrecision { kFloat32, kFloat16, kUint8 };
bool DescriptorPrecisionFromName(const std::string& name, DescriptorPrecision* precision);
std::string DescriptorPrecisionName(DescriptorPrecision precision);
// Rounds descriptors in place to what the precision can store (float16: IEEE half;
// uint8: RootSIFT values in [0, 1] at 1/255 steps, then re-normalised).
void QuantizeDescriptors(DescriptorPrecision precision, DescriptorMatrix* descriptors);

struct SiftOptions {
  // Keypoint cap, strongest first; hloc's and COLMAP's 2048 default for localisation.
  int max_keypoints = 2048;
  // Longer image side is downscaled to at most this (pixels); keypoints are mapped back.
  int max_image_size = 1024;
  // OpenCV's contrastThreshold (on the contrast-normalised image). Lower than OpenCV's 0.04,
  // which leaves few features on the rendered walls; 0.01 with the stretch below gave the
  // most correct matches on the gallery and street sets (0.02: ~20% fewer).
  double contrast_threshold = 0.01;
  double edge_threshold = 10.0;
  // Number of octave layers (OpenCV default 3).
  int octave_layers = 3;
  // Upsample the first octave as COLMAP does: finds more small-scale features, at 4x the
  // cost (OpenCV always upsamples; without this option SIFT runs on a half-size image).
  bool upsample_first_octave = false;
  // Normalise contrast before detection so that dark (night) frames keep their features:
  // a global linear stretch of the 1st..99.5th percentile grey levels to the full range.
  // Measured against CLAHE (clip 2, 8x8 tiles) on the gallery/street sets: equal retrieval,
  // 5-10% more correct matches on night frames; without either, night street frames had a
  // median of 157 keypoints (stretch: 775).
  bool normalize_contrast = true;
  // RootSIFT (Arandjelovic & Zisserman): L1-normalise, square-root; result is unit L2.
  bool root_sift = true;
  // Map storage precision: float16 halves the map with no measurable loss for RootSIFT.
  DescriptorPrecision descriptor_precision = DescriptorPrecision::kFloat16;

  void Check() const;  // Throws std::invalid_argument.
};

// Keypoints come out strongest first (by detector response); VLAD relies on this order
// (VladOptions::max_descriptors).
class SiftExtractor : public LocalFeatureExtractor {
 public:
  explicit SiftExtractor(const SiftOptions& options);
  bool Extract(const cv::Mat& image, LocalFeatures* features, std::string* error) const override;
  int DescriptorDim() const override { return 128; }
  std::string Name() const override { return options_.root_sift ? "rootsift" : "sift"; }
  const SiftOptions& options() const { return options_; }

 private:
  SiftOptions options_;
};

}  // namespace air_hloc
