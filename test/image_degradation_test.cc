#include "air_hloc/eval/image_degradation.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <random>
#include <stdexcept>

namespace air_hloc {
namespace {

// A textured 8-bit colour image: random blocks, so that it has edges in every direction.
cv::Mat Texture() {
  cv::Mat image(120, 160, CV_8UC3);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> level(0, 255);
  for (int y = 0; y < image.rows; y += 4)
    for (int x = 0; x < image.cols; x += 4)
      image(cv::Rect(x, y, 4, 4)).setTo(cv::Scalar(level(rng), level(rng), level(rng)));
  return image;
}

double Sharpness(const cv::Mat& image) {
  cv::Mat grey, lap;
  cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  cv::Laplacian(grey, lap, CV_64F);
  cv::Scalar mean, sd;
  cv::meanStdDev(lap, mean, sd);
  return sd[0] * sd[0];
}

TEST(DegradeImage, MotionBlurSoftensEdgesAndKeepsTheMeanAndSize) {
  const cv::Mat image = Texture();
  DegradationOptions options;
  const cv::Mat blurred = DegradeImage(image, Degradation::kMotionBlur, options, 3);
  ASSERT_EQ(blurred.size(), image.size());
  ASSERT_EQ(blurred.type(), image.type());
  EXPECT_LT(Sharpness(blurred), 0.5 * Sharpness(image));
  // A normalised kernel: brightness is kept.
  EXPECT_NEAR(cv::mean(blurred)[0], cv::mean(image)[0], 2.0);
}

TEST(DegradeImage, LowLightDarkensAndAddsNoise) {
  const cv::Mat flat(60, 80, CV_8UC1, cv::Scalar(200));
  DegradationOptions options;
  const cv::Mat dark = DegradeImage(flat, Degradation::kLowLight, options, 5);
  ASSERT_EQ(dark.size(), flat.size());
  ASSERT_EQ(dark.type(), flat.type());
  cv::Scalar mean, sd;
  cv::meanStdDev(dark, mean, sd);
  // 200 * gain in [0.25, 0.5] then gamma 1.3 on [0, 1]: 0.78^1.3 * [0.25, 0.5]^1.3 * 255.
  EXPECT_LT(mean[0], 0.5 * 200);
  EXPECT_GT(mean[0], 10);
  EXPECT_GE(sd[0], options.noise_min * 0.8);
  EXPECT_LE(sd[0], options.noise_max * 1.2);
}

TEST(DegradeImage, TheSameSeedGivesTheSameImage) {
  const cv::Mat image = Texture();
  DegradationOptions options;
  for (const Degradation type : {Degradation::kMotionBlur, Degradation::kLowLight}) {
    const cv::Mat a = DegradeImage(image, type, options, 11);
    const cv::Mat b = DegradeImage(image, type, options, 11);
    const cv::Mat c = DegradeImage(image, type, options, 12);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0) << DegradationName(type);
    EXPECT_GT(cv::norm(a, c, cv::NORM_INF), 0) << DegradationName(type);
  }
  EXPECT_TRUE(DegradeImage(cv::Mat(), Degradation::kLowLight, options, 1).empty());
}

TEST(DegradationOptions, CheckNamesTheBadRange) {
  DegradationOptions ok;
  EXPECT_NO_THROW(ok.Check());
  DegradationOptions bad = ok;
  bad.blur_min_px = 20;
  bad.blur_max_px = 10;
  try {
    bad.Check();
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("blur"), std::string::npos) << e.what();
  }
  bad = ok;
  bad.dark_max_gain = 1.5;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
  bad = ok;
  bad.noise_min = -1;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace air_hloc
