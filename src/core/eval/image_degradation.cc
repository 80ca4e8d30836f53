#include "air_hloc/eval/image_degradation.h"

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>
#include <stdexcept>
#include <string>

namespace air_hloc {

namespace {

void Require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("DegradationOptions: " + what);
}

// A normalised streak of about length px through the centre of an odd-sized kernel, so
// that the blur moves no keypoint on average.
cv::Mat StreakKernel(double length, double angle) {
  const int half = std::max(1, static_cast<int>(std::lround(length / 2)));
  cv::Mat kernel = cv::Mat::zeros(2 * half + 1, 2 * half + 1, CV_32F);
  const double dx = half * std::cos(angle), dy = half * std::sin(angle);
  cv::line(
      kernel,
      cv::Point(static_cast<int>(std::lround(half - dx)), static_cast<int>(std::lround(half - dy))),
      cv::Point(static_cast<int>(std::lround(half + dx)), static_cast<int>(std::lround(half + dy))),
      cv::Scalar(1.0), 1, cv::LINE_AA);
  kernel /= cv::sum(kernel)[0];
  return kernel;
}

cv::Mat LowLight(const cv::Mat& image, double gain, double gamma, double noise,
                 std::mt19937_64* rng) {
  cv::Mat f;
  image.convertTo(f, CV_32F, 1.0 / 255);
  f *= gain;
  cv::pow(f, gamma, f);
  // A local generator: cv::randn would draw from OpenCV's thread-global one.
  cv::RNG noise_rng((*rng)());
  cv::Mat n(f.size(), f.type());
  noise_rng.fill(n, cv::RNG::NORMAL, 0.0, noise / 255);
  f += n;
  cv::Mat out;
  f.convertTo(out, image.type(), 255);
  return out;
}

}  // namespace

void DegradationOptions::Check() const {
  Require(blur_min_px >= 1 && blur_min_px <= blur_max_px && blur_max_px <= 200,
          "blur lengths must satisfy 1 <= min <= max <= 200 px");
  Require(dark_min_gain > 0 && dark_min_gain <= dark_max_gain && dark_max_gain <= 1,
          "dark gains must satisfy 0 < min <= max <= 1");
  Require(dark_gamma > 0 && std::isfinite(dark_gamma), "dark_gamma must be > 0");
  Require(noise_min >= 0 && noise_min <= noise_max && noise_max <= 64,
          "noise must satisfy 0 <= min <= max <= 64 grey levels");
}

cv::Mat DegradeImage(const cv::Mat& image, Degradation type, const DegradationOptions& options,
                     uint64_t seed) {
  if (image.empty()) return cv::Mat();
  std::mt19937_64 rng(seed);
  auto uniform = [&](double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(rng);
  };
  if (type == Degradation::kMotionBlur) {
    const double length = uniform(options.blur_min_px, options.blur_max_px);
    const double angle = uniform(0, M_PI);
    cv::Mat out;
    cv::filter2D(image, out, -1, StreakKernel(length, angle), cv::Point(-1, -1), 0,
                 cv::BORDER_REFLECT);
    return out;
  }
  const double gain = uniform(options.dark_min_gain, options.dark_max_gain);
  const double noise = uniform(options.noise_min, options.noise_max);
  return LowLight(image, gain, options.dark_gamma, noise, &rng);
}

const char* DegradationName(Degradation type) {
  return type == Degradation::kMotionBlur ? "motion_blur" : "low_light";
}

}  // namespace air_hloc
