#include "air_hloc/features/sift.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <vector>

namespace air_hloc {
namespace {

// Random shapes of random grey levels, slightly blurred: plenty of blob and corner
// structure at several scales, deterministic for the seed.
cv::Mat TexturedImage(int width, int height, uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat image(height, width, CV_8UC1, cv::Scalar(128));
  for (int i = 0; i < 400; ++i) {
    const cv::Point c(rng.uniform(0, width), rng.uniform(0, height));
    const int r = rng.uniform(2, 30);
    const cv::Scalar grey(rng.uniform(0, 256));
    switch (i % 3) {
      case 0:
        cv::circle(image, c, r, grey, cv::FILLED, cv::LINE_AA);
        break;
      case 1:
        cv::rectangle(image, c, c + cv::Point(r, rng.uniform(2, 30)), grey, cv::FILLED);
        break;
      default:
        cv::line(image, c, c + cv::Point(rng.uniform(-40, 40), rng.uniform(-40, 40)), grey,
                 rng.uniform(1, 4), cv::LINE_AA);
    }
  }
  cv::GaussianBlur(image, image, cv::Size(0, 0), 1.0);
  return image;
}

LocalFeatures Extract(const SiftOptions& options, const cv::Mat& image) {
  LocalFeatures features;
  std::string error;
  EXPECT_TRUE(SiftExtractor(options).Extract(image, &features, &error)) << error;
  return features;
}

// For each keypoint of `a` (mapped by `map`), distance to the nearest keypoint of `b`.
template <typename Map>
std::vector<double> NearestDistances(const LocalFeatures& a, const LocalFeatures& b, Map map) {
  std::vector<double> d;
  for (int i = 0; i < a.size(); ++i) {
    const Eigen::Vector2d p = map(a.keypoints.row(i).cast<double>().transpose());
    double best = 1e9;
    for (int j = 0; j < b.size(); ++j) {
      best = std::min(best, (b.keypoints.row(j).cast<double>().transpose() - p).norm());
    }
    d.push_back(best);
  }
  return d;
}

double Quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[size_t(q * (v.size() - 1))];
}

TEST(SiftTest, FindsKeypointsWithUnitRootSiftDescriptors) {
  const cv::Mat image = TexturedImage(640, 480, 1);
  const LocalFeatures f = Extract(SiftOptions(), image);
  ASSERT_GT(f.size(), 300);
  ASSERT_EQ(f.descriptors.rows(), f.size());
  ASSERT_EQ(f.descriptors.cols(), 128);
  ASSERT_EQ(f.scales.size(), f.size());
  for (int i = 0; i < f.size(); ++i) {
    EXPECT_GE(f.keypoints(i, 0), -0.5f);
    EXPECT_LE(f.keypoints(i, 0), 639.5f);
    EXPECT_GE(f.keypoints(i, 1), -0.5f);
    EXPECT_LE(f.keypoints(i, 1), 479.5f);
    EXPECT_GT(f.scales(i), 0.f);
    EXPECT_NEAR(f.descriptors.row(i).norm(), 1.f, 1e-4f);
    EXPECT_GE(f.descriptors.row(i).minCoeff(), 0.f);
  }
  EXPECT_EQ(SiftExtractor(SiftOptions()).Name(), "rootsift");
  EXPECT_EQ(SiftExtractor(SiftOptions()).DescriptorDim(), 128);
}

TEST(SiftTest, PlainSiftIsUnitNormAndDiffersFromRootSift) {
  const cv::Mat image = TexturedImage(320, 240, 2);
  SiftOptions options;
  options.root_sift = false;
  const LocalFeatures plain = Extract(options, image);
  const LocalFeatures root = Extract(SiftOptions(), image);
  ASSERT_GT(plain.size(), 50);
  ASSERT_EQ(plain.size(), root.size());
  double mean_dot = 0;
  for (int i = 0; i < plain.size(); ++i) {
    EXPECT_NEAR(plain.descriptors.row(i).norm(), 1.f, 1e-4f);
    mean_dot += plain.descriptors.row(i).dot(root.descriptors.row(i));
  }
  EXPECT_LT(mean_dot / plain.size(), 0.99);  // the square root changes the descriptors
  EXPECT_EQ(SiftExtractor(options).Name(), "sift");
}

TEST(SiftTest, CapKeepsTheStrongest) {
  const cv::Mat image = TexturedImage(640, 480, 3);
  SiftOptions options;
  const LocalFeatures all = Extract(options, image);
  ASSERT_GT(all.size(), 200);
  options.max_keypoints = 100;
  const LocalFeatures capped = Extract(options, image);
  ASSERT_EQ(capped.size(), 100);
  // Strongest first in `all`, so the capped set lies among its first ~100 (slack for
  // response ties across orientations).
  const LocalFeatures top = [&] {
    LocalFeatures t;
    t.keypoints = all.keypoints.topRows(std::min(all.size(), 110));
    return t;
  }();
  const std::vector<double> d =
      NearestDistances(capped, top, [](Eigen::Vector2d p) -> Eigen::Vector2d { return p; });
  EXPECT_LT(*std::max_element(d.begin(), d.end()), 1e-3);
}

// A Gaussian blob at a known sub-pixel position must be found there: checks the pixel-centre
// convention (OpenCV's own upsampling shifts keypoints by a quarter pixel).
TEST(SiftTest, BlobLocalisedAtPixelCentreConvention) {
  const double cx = 100.3, cy = 80.0, sigma = 4.0;
  cv::Mat image(200, 240, CV_8UC1);
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x)
      image.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(
          40 + 180 * std::exp(-((x - cx) * (x - cx) + (y - cy) * (y - cy)) / (2 * sigma * sigma)));
  for (bool upsample : {false, true}) {
    SiftOptions options;
    options.normalize_contrast = false;
    options.upsample_first_octave = upsample;
    const LocalFeatures f = Extract(options, image);
    ASSERT_GT(f.size(), 0);
    EXPECT_NEAR(f.keypoints(0, 0), cx, 0.15) << "upsample " << upsample;
    EXPECT_NEAR(f.keypoints(0, 1), cy, 0.15) << "upsample " << upsample;
    EXPECT_NEAR(f.scales(0), 1.8 * sigma, 0.5 * sigma);  // DoG peak: size ~ 1.8 sigma
  }
}

TEST(SiftTest, IntegerShiftMovesKeypointsExactly) {
  const cv::Mat big = TexturedImage(700, 520, 4);
  const cv::Mat a = big(cv::Rect(20, 20, 640, 480)).clone();
  // Without first-octave upsampling detection runs at half resolution, so only even
  // shifts are whole pixels there; with upsampling any integer shift is.
  for (bool upsample : {false, true}) {
    const int dx = upsample ? 7 : 8, dy = upsample ? -3 : -4;
    const cv::Mat b = big(cv::Rect(20 + dx, 20 + dy, 640, 480)).clone();  // content moves by -d
    SiftOptions options;
    options.normalize_contrast = false;  // the stretch's percentiles depend on the crop
    options.upsample_first_octave = upsample;
    const LocalFeatures fa = Extract(options, a);
    const LocalFeatures fb = Extract(options, b);
    ASSERT_GT(fa.size(), 200);
    const std::vector<double> d = NearestDistances(
        fa, fb, [&](Eigen::Vector2d p) -> Eigen::Vector2d { return p - Eigen::Vector2d(dx, dy); });
    EXPECT_LT(Quantile(d, 0.5), 0.01) << "upsample " << upsample;
    EXPECT_LT(Quantile(d, 0.7), 0.05) << "upsample " << upsample;
  }
}

TEST(SiftTest, DownscaledKeypointsMapBackToOriginalPixels) {
  // The 2x image is downscaled to max_image_size = 640 inside the extractor; its keypoints
  // must land where the 1x image's keypoints are, mapped to the 2x grid as 2x + 0.5.
  const cv::Mat small = TexturedImage(640, 480, 5);
  cv::Mat big;
  cv::resize(small, big, cv::Size(1280, 960), 0, 0, cv::INTER_CUBIC);
  SiftOptions options;
  options.normalize_contrast = false;
  const LocalFeatures f_small = Extract(options, small);
  options.max_image_size = 640;
  const LocalFeatures f_big = Extract(options, big);
  ASSERT_GT(f_big.size(), 200);
  for (int i = 0; i < f_big.size(); ++i) {
    EXPECT_LE(f_big.keypoints(i, 0), 1279.5f);
    EXPECT_LE(f_big.keypoints(i, 1), 959.5f);
  }
  const std::vector<double> d = NearestDistances(
      f_small, f_big,
      [](Eigen::Vector2d p) -> Eigen::Vector2d { return (2 * p.array() + 0.5).matrix(); });
  EXPECT_LT(Quantile(d, 0.5), 0.2);  // without the +0.5 this would be >= 0.5
  EXPECT_LT(Quantile(d, 0.7), 0.6);
  // Scales are reported in original pixels too.
  const double mean_small = f_small.scales.mean(), mean_big = f_big.scales.mean();
  EXPECT_NEAR(mean_big / mean_small, 2.0, 0.3);
}

TEST(SiftTest, ColourInputMatchesGrey) {
  const cv::Mat grey = TexturedImage(320, 240, 6);
  cv::Mat bgr, bgra;
  cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
  cv::cvtColor(grey, bgra, cv::COLOR_GRAY2BGRA);
  const LocalFeatures a = Extract(SiftOptions(), grey);
  const LocalFeatures b = Extract(SiftOptions(), bgr);
  const LocalFeatures c = Extract(SiftOptions(), bgra);
  ASSERT_GT(a.size(), 20);
  EXPECT_TRUE(a.keypoints == b.keypoints);
  EXPECT_TRUE(a.descriptors == b.descriptors);
  EXPECT_TRUE(a.keypoints == c.keypoints);
}

TEST(SiftTest, ContrastNormalisationHelpsDarkImages) {
  cv::Mat dark;
  TexturedImage(640, 480, 7).convertTo(dark, CV_8U, 0.08, 2);  // grey levels ~2..22
  SiftOptions options;
  options.normalize_contrast = false;
  const int without = Extract(options, dark).size();
  options.normalize_contrast = true;
  EXPECT_GT(Extract(options, dark).size(), 2 * without);
  // The global stretch leaves a full-range image (nearly) alone.
  const cv::Mat full = TexturedImage(320, 240, 8);
  const LocalFeatures a = Extract(options, full);
  options.normalize_contrast = false;
  const LocalFeatures b = Extract(options, full);
  EXPECT_NEAR(a.size(), b.size(), 0.1 * b.size());
}

TEST(SiftTest, RejectsBadImages) {
  const SiftExtractor sift{SiftOptions()};
  LocalFeatures f;
  std::string error;
  EXPECT_FALSE(sift.Extract(cv::Mat(), &f, &error));
  EXPECT_NE(error.find("empty"), std::string::npos) << error;
  error.clear();
  EXPECT_FALSE(sift.Extract(cv::Mat(64, 64, CV_16UC1, cv::Scalar(1000)), &f, &error));
  EXPECT_NE(error.find("8-bit"), std::string::npos) << error;
  error.clear();
  EXPECT_FALSE(sift.Extract(cv::Mat(64, 64, CV_32FC1, cv::Scalar(0.5)), &f, &error));
  EXPECT_FALSE(error.empty());
  error.clear();
  EXPECT_FALSE(sift.Extract(cv::Mat(64, 64, CV_8UC2, cv::Scalar(9, 9)), &f, &error));
  EXPECT_NE(error.find("unsupported"), std::string::npos) << error;
  // A flat image is valid and has no features.
  ASSERT_TRUE(sift.Extract(cv::Mat(64, 64, CV_8UC1, cv::Scalar(90)), &f, &error)) << error;
  EXPECT_EQ(f.size(), 0);
  EXPECT_EQ(f.descriptors.cols(), 128);
}

TEST(SiftTest, CheckRejectsBadOptions) {
  EXPECT_NO_THROW(SiftOptions().Check());
  auto bad = [](auto mutate) {
    SiftOptions o;
    mutate(&o);
    EXPECT_THROW(o.Check(), std::invalid_argument);
    EXPECT_THROW(SiftExtractor{o}, std::invalid_argument);
  };
  bad([](SiftOptions* o) { o->max_keypoints = 0; });
  bad([](SiftOptions* o) { o->max_image_size = 0; });
  bad([](SiftOptions* o) { o->contrast_threshold = -0.01; });
  bad([](SiftOptions* o) { o->edge_threshold = 0; });
  bad([](SiftOptions* o) { o->octave_layers = 0; });
}

}  // namespace
}  // namespace air_hloc
