// What scripts/make_test_onnx.py's models compute, recomputed with OpenCV, for the tests
// that check the ONNX extractors against it. Keep the constants in step with the script.
#pragma once

#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace air_hloc {
namespace testing {

constexpr double kDogSigma1 = 1.0, kDogSigma2 = 2.0;
constexpr int kDogRadius = 4;
constexpr double kSparseSoftmaxGain = 4000.0;
constexpr int kSparseFrequencies = 6;

// Grey / 255 through the 9 x 9 difference of Gaussians, zero-padded (both local models'
// first Conv), CV_64F.
inline cv::Mat DogResponse(const cv::Mat& gray) {
  auto gaussian = [](double sigma) {
    cv::Mat g(2 * kDogRadius + 1, 1, CV_64F);
    for (int i = -kDogRadius; i <= kDogRadius; ++i)
      g.at<double>(i + kDogRadius) = std::exp(-i * i / (2 * sigma * sigma));
    g /= cv::sum(g)[0];
    return cv::Mat(g * g.t());
  };
  const cv::Mat dog = gaussian(kDogSigma1) - gaussian(kDogSigma2);
  cv::Mat image, response;
  gray.convertTo(image, CV_64F, 1.0 / 255);
  cv::filter2D(image, response, CV_64F, dog, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
  return response;
}

}  // namespace testing
}  // namespace air_hloc
