// Photometric degradations of a mapping image, so that calibration pseudo-queries look like
// a robot's harder frames: motion blur and low light. A mapping image localised as itself
// is an easy query (its keypoints built the map); a query of the same place blurred or at
// dusk detects fewer and less precise keypoints, and the map file alone cannot show how
// that shifts the pose evidence or the pose error. These need the mapping images
// themselves (air_hloc_calibrate --trust-images), which the map does not store.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>

namespace air_hloc {

enum class Degradation { kMotionBlur = 0, kLowLight = 1 };

struct DegradationOptions {
  // Motion blur: a straight streak in any direction, its length in pixels drawn uniformly
  // from [blur_min_px, blur_max_px] (a camera turning at 30-90 deg/s over a 10 ms exposure
  // at a 600 px focal length).
  double blur_min_px = 5;
  double blur_max_px = 15;
  // Low light: intensity times a gain from [dark_min_gain, dark_max_gain], then a gamma
  // (> 1 darkens the mid-tones further), then Gaussian sensor noise with a standard
  // deviation from [noise_min, noise_max] grey levels (a short exposure at high gain).
  double dark_min_gain = 0.25;
  double dark_max_gain = 0.5;
  double dark_gamma = 1.3;
  double noise_min = 2;
  double noise_max = 6;

  void Check() const;  // Throws std::invalid_argument naming the field.
};

// The image (8-bit, 1 or 3 channels) degraded by one draw of type from seed: the same seed
// gives the same image. An empty image gives an empty one.
cv::Mat DegradeImage(const cv::Mat& image, Degradation type, const DegradationOptions& options,
                     uint64_t seed);

const char* DegradationName(Degradation type);

}  // namespace air_hloc
