#include "air_hloc/geometry/camera.h"

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

namespace air_hloc {
namespace {

Camera MakeCamera(CameraModel model) {
  Camera c;
  c.model = model;
  c.width = 640;
  c.height = 480;
  switch (model) {
    case CameraModel::kSimplePinhole:
      c.params = {500, 320, 240};
      break;
    case CameraModel::kPinhole:
      c.params = {510, 490, 322, 238};
      break;
    case CameraModel::kSimpleRadial:
      c.params = {500, 320, 240, -0.12};
      break;
    case CameraModel::kRadial:
      c.params = {500, 320, 240, -0.15, 0.04};
      break;
    case CameraModel::kOpenCV:
      c.params = {510, 490, 322, 238, -0.2, 0.05, 0.001, -0.002};
      break;
  }
  return c;
}

const CameraModel kAllModels[] = {CameraModel::kSimplePinhole, CameraModel::kPinhole,
                                  CameraModel::kSimpleRadial, CameraModel::kRadial,
                                  CameraModel::kOpenCV};

TEST(CameraTest, ModelNamesRoundTrip) {
  for (CameraModel m : kAllModels) {
    CameraModel parsed;
    ASSERT_TRUE(CameraModelFromName(CameraModelName(m), &parsed));
    EXPECT_EQ(parsed, m);
    EXPECT_EQ(static_cast<int>(MakeCamera(m).params.size()), CameraModelNumParams(m));
  }
  CameraModel parsed;
  EXPECT_FALSE(CameraModelFromName("FISHEYE_WHATEVER", &parsed));
  EXPECT_FALSE(CameraModelFromName("pinhole", &parsed));
}

TEST(CameraTest, Accessors) {
  const Camera simple = MakeCamera(CameraModel::kSimpleRadial);
  EXPECT_EQ(simple.FocalX(), 500);
  EXPECT_EQ(simple.FocalY(), 500);
  EXPECT_EQ(simple.PrincipalX(), 320);
  EXPECT_EQ(simple.PrincipalY(), 240);
  const Camera full = MakeCamera(CameraModel::kOpenCV);
  const Eigen::Matrix3d k = full.K();
  EXPECT_EQ(k(0, 0), 510);
  EXPECT_EQ(k(1, 1), 490);
  EXPECT_EQ(k(0, 2), 322);
  EXPECT_EQ(k(1, 2), 238);
  EXPECT_EQ(k(2, 2), 1);
  EXPECT_EQ(full.OpenCvDistortion(), (std::vector<double>{-0.2, 0.05, 0.001, -0.002}));
  EXPECT_EQ(MakeCamera(CameraModel::kRadial).OpenCvDistortion(),
            (std::vector<double>{-0.15, 0.04, 0, 0}));
  const Camera pinhole = Camera::Pinhole(640, 480, 500, 501, 320, 240);
  EXPECT_EQ(pinhole.model, CameraModel::kPinhole);
  EXPECT_EQ(pinhole.FocalY(), 501);
  EXPECT_FALSE(pinhole.HasDistortion());
  EXPECT_TRUE(full.HasDistortion());
  Camera zero_radial = MakeCamera(CameraModel::kRadial);
  zero_radial.params[3] = zero_radial.params[4] = 0;
  EXPECT_FALSE(zero_radial.HasDistortion());
}

TEST(CameraTest, RoundTripsAllModels) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> ux(0, 640), uy(0, 480);
  for (CameraModel m : kAllModels) {
    const Camera c = MakeCamera(m);
    ASSERT_NO_THROW(c.Check());
    double max_err = 0;
    for (int i = 0; i < 500; ++i) {
      const Eigen::Vector2d pixel(ux(rng), uy(rng));
      const Eigen::Vector2d n = c.ImageToNormalized(pixel);
      ASSERT_TRUE(n.allFinite());
      max_err = std::max(max_err, (c.NormalizedToImage(n) - pixel).norm());
      const Eigen::Vector2d back = c.ImageToNormalized(c.NormalizedToImage(n));
      max_err = std::max(max_err, 500 * (back - n).norm());
    }
    EXPECT_LT(max_err, 1e-8) << CameraModelName(m);
  }
}

TEST(CameraTest, DistortionMatchesFormulaAndOpenCv) {
  // Radial: u = f x (1 + k1 r^2 + k2 r^4) + cx.
  const Camera radial = MakeCamera(CameraModel::kRadial);
  const double x = 0.4, y = -0.3, r2 = x * x + y * y;
  const double factor = 1 - 0.15 * r2 + 0.04 * r2 * r2;
  const Eigen::Vector2d p = radial.NormalizedToImage(Eigen::Vector2d(x, y));
  EXPECT_NEAR(p.x(), 500 * x * factor + 320, 1e-12);
  EXPECT_NEAR(p.y(), 500 * y * factor + 240, 1e-12);
  // Distortion actually moves points (the round trip test alone would pass without it).
  EXPECT_GT((p - Eigen::Vector2d(500 * x + 320, 500 * y + 240)).norm(), 5.0);

  // OPENCV model agrees with cv::projectPoints and cv::undistortPoints.
  const Camera c = MakeCamera(CameraModel::kOpenCV);
  std::vector<cv::Point3d> object;
  for (double a = -0.5; a <= 0.5; a += 0.25) {
    for (double b = -0.4; b <= 0.4; b += 0.2) object.emplace_back(a, b, 1.0);
  }
  cv::Mat k(3, 3, CV_64F);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) k.at<double>(i, j) = c.K()(i, j);
  }
  const std::vector<double> dist = c.OpenCvDistortion();
  std::vector<cv::Point2d> projected;
  cv::projectPoints(object, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), k, dist, projected);
  std::vector<cv::Point2d> undistorted;
  cv::undistortPoints(projected, undistorted, k, dist, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT, 100, 0));
  for (size_t i = 0; i < object.size(); ++i) {
    const Eigen::Vector2d ours = c.NormalizedToImage(Eigen::Vector2d(object[i].x, object[i].y));
    EXPECT_NEAR(ours.x(), projected[i].x, 1e-9);
    EXPECT_NEAR(ours.y(), projected[i].y, 1e-9);
    const Eigen::Vector2d n = c.ImageToNormalized(ours);
    EXPECT_NEAR(n.x(), object[i].x, 1e-10);
    EXPECT_NEAR(n.y(), object[i].y, 1e-10);
    EXPECT_NEAR(n.x(), undistorted[i].x, 1e-4);  // OpenCV's fixed point is less precise
    EXPECT_NEAR(n.y(), undistorted[i].y, 1e-4);
  }
}

TEST(CameraTest, CheckRejectsBadParams) {
  for (CameraModel m : kAllModels) {
    Camera c = MakeCamera(m);
    EXPECT_NO_THROW(c.Check());
    Camera wrong_count = c;
    wrong_count.params.push_back(0.1);
    EXPECT_THROW(wrong_count.Check(), std::invalid_argument);
    // Wrong parameter counts never read out of bounds: non-finite results instead.
    EXPECT_FALSE(wrong_count.ImageToNormalized(Eigen::Vector2d(10, 10)).allFinite());
    EXPECT_FALSE(wrong_count.NormalizedToImage(Eigen::Vector2d(0.1, 0.1)).allFinite());
    Camera no_width = c;
    no_width.width = 0;
    EXPECT_THROW(no_width.Check(), std::invalid_argument);
    Camera negative_focal = c;
    negative_focal.params[0] = -500;
    EXPECT_THROW(negative_focal.Check(), std::invalid_argument);
    Camera nan_param = c;
    nan_param.params.back() = std::numeric_limits<double>::quiet_NaN();
    EXPECT_THROW(nan_param.Check(), std::invalid_argument);
  }
  Camera empty;
  EXPECT_THROW(empty.Check(), std::invalid_argument);
  Camera zero_fy = MakeCamera(CameraModel::kPinhole);
  zero_fy.params[1] = 0;
  EXPECT_THROW(zero_fy.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace air_hloc
