#include "air_hloc/geometry/camera.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <random>
#include <stdexcept>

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
    case CameraModel::kOpenCVFisheye:
      // About 160 degrees across the diagonal, as wide-angle VIO cameras have.
      c.params = {290, 291, 321, 239, -0.01, 0.04, -0.04, 0.008};
      break;
    case CameraModel::kFullOpenCV:
      // A rational_polynomial calibration of a wide lens (OAK-D style coefficients).
      c.params = {505, 500, 318, 242, 8.53, 3.96, -0.00017, 0.00029, 0.156, 8.89, 6.26, 0.84};
      break;
  }
  return c;
}

const CameraModel kAllModels[] = {CameraModel::kSimplePinhole, CameraModel::kPinhole,
                                  CameraModel::kSimpleRadial,  CameraModel::kRadial,
                                  CameraModel::kOpenCV,        CameraModel::kOpenCVFisheye,
                                  CameraModel::kFullOpenCV};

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
  Camera zero_fisheye = MakeCamera(CameraModel::kOpenCVFisheye);
  std::fill(zero_fisheye.params.begin() + 4, zero_fisheye.params.end(), 0.0);
  EXPECT_TRUE(zero_fisheye.HasDistortion());  // equidistant is not perspective
  Camera zero_full = MakeCamera(CameraModel::kFullOpenCV);
  std::fill(zero_full.params.begin() + 4, zero_full.params.end(), 0.0);
  EXPECT_FALSE(zero_full.HasDistortion());
  zero_full.params[11] = 0.01;  // k6 alone distorts
  EXPECT_TRUE(zero_full.HasDistortion());
  EXPECT_EQ(MakeCamera(CameraModel::kFullOpenCV).OpenCvDistortion(),
            (std::vector<double>{8.53, 3.96, -0.00017, 0.00029, 0.156, 8.89, 6.26, 0.84}));
  EXPECT_EQ(MakeCamera(CameraModel::kOpenCVFisheye).OpenCvDistortion(),
            (std::vector<double>{-0.01, 0.04, -0.04, 0.008}));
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

cv::Matx33d CvK(const Camera& c) {
  return cv::Matx33d(c.FocalX(), 0, c.PrincipalX(), 0, c.FocalY(), c.PrincipalY(), 0, 0, 1);
}

// Rays over the camera's whole image: the normalised points of a pixel grid (and the
// corners), found through our undistortion, whose accuracy the round trip test shows.
std::vector<cv::Point3d> RaysOverImage(const Camera& c) {
  std::vector<cv::Point3d> rays;
  for (double v = 0; v <= c.height; v += c.height / 8.0) {
    for (double u = 0; u <= c.width; u += c.width / 8.0) {
      const Eigen::Vector2d n = c.ImageToNormalized(Eigen::Vector2d(u, v));
      EXPECT_TRUE(n.allFinite()) << u << " " << v;
      rays.emplace_back(n.x(), n.y(), 1.0);
    }
  }
  return rays;
}

TEST(CameraTest, FullOpenCvMatchesOpenCvRationalModel) {
  const Camera c = MakeCamera(CameraModel::kFullOpenCV);
  const std::vector<cv::Point3d> rays = RaysOverImage(c);
  std::vector<cv::Point2d> projected;
  cv::projectPoints(rays, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), CvK(c), c.OpenCvDistortion(),
                    projected);
  double max_diff = 0;
  for (size_t i = 0; i < rays.size(); ++i) {
    const Eigen::Vector2d ours = c.NormalizedToImage(Eigen::Vector2d(rays[i].x, rays[i].y));
    max_diff = std::max(max_diff, (ours - Eigen::Vector2d(projected[i].x, projected[i].y)).norm());
  }
  EXPECT_LT(max_diff, 1e-9);
  // The rational terms matter: dropping k4-k6 moves the corners by many pixels.
  Camera plumb_bob = c;
  plumb_bob.params[9] = plumb_bob.params[10] = plumb_bob.params[11] = 0;
  const Eigen::Vector2d corner = c.NormalizedToImage(Eigen::Vector2d(rays[0].x, rays[0].y));
  EXPECT_GT((plumb_bob.NormalizedToImage(Eigen::Vector2d(rays[0].x, rays[0].y)) - corner).norm(),
            20.0);
  // A calibration whose projection folds over inside the image (r * radial(r) peaks at a
  // normalised radius of 0.79): the corners beyond the fold have no ray, and say so.
  Camera folds = c;
  folds.params = {505, 500, 318, 242, 2.5, -0.3, 0.001, -0.0015, 0.02, 2.9, 0.4, 0.05};
  EXPECT_TRUE(folds.ImageToNormalized(Eigen::Vector2d(318 + 300, 242)).allFinite());
  EXPECT_FALSE(folds.ImageToNormalized(Eigen::Vector2d(640, 0)).allFinite());
}

TEST(CameraTest, FisheyeMatchesOpenCvFisheye) {
  const Camera c = MakeCamera(CameraModel::kOpenCVFisheye);
  const std::vector<cv::Point3d> rays = RaysOverImage(c);
  std::vector<cv::Point2d> projected;
  cv::fisheye::projectPoints(rays, projected, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), CvK(c),
                             cv::Vec4d(c.params[4], c.params[5], c.params[6], c.params[7]));
  std::vector<cv::Point2d> undistorted;
  cv::fisheye::undistortPoints(projected, undistorted, CvK(c),
                               cv::Vec4d(c.params[4], c.params[5], c.params[6], c.params[7]));
  double max_diff = 0, max_angle = 0;
  for (size_t i = 0; i < rays.size(); ++i) {
    const Eigen::Vector2d n(rays[i].x, rays[i].y);
    max_angle = std::max(max_angle, std::atan(n.norm()));
    const Eigen::Vector2d ours = c.NormalizedToImage(n);
    max_diff = std::max(max_diff, (ours - Eigen::Vector2d(projected[i].x, projected[i].y)).norm());
    // OpenCV's iteration stops early; at wide angles it is only roughly right.
    EXPECT_LT(std::abs(std::atan2(undistorted[i].y, undistorted[i].x) - std::atan2(n.y(), n.x())),
              1e-3)
        << i;
  }
  EXPECT_LT(max_diff, 1e-9);
  EXPECT_GT(max_angle, 75 * M_PI / 180);  // the corners are far from the pinhole's reach
  // Equidistant, not perspective: an axis at 60 degrees lands at f * theta_d, not f * tan.
  const double theta = M_PI / 3, t2 = theta * theta;
  const double theta_d =
      theta * (1 - 0.01 * t2 + 0.04 * t2 * t2 - 0.04 * t2 * t2 * t2 + 0.008 * t2 * t2 * t2 * t2);
  EXPECT_NEAR(c.NormalizedToImage(Eigen::Vector2d(std::tan(theta), 0)).x(), 290 * theta_d + 321,
              1e-9);
}

TEST(CameraTest, FisheyeOutsideItsImageCircleHasNoRay) {
  Camera c = MakeCamera(CameraModel::kOpenCVFisheye);
  std::fill(c.params.begin() + 4, c.params.end(), 0.0);
  // theta_d = theta: 90 degrees lies f * pi / 2 from the centre; nothing in front lands beyond.
  const double rim = 290 * M_PI / 2;
  EXPECT_TRUE(c.ImageToNormalized(Eigen::Vector2d(321 + 0.97 * rim, 239)).allFinite());
  EXPECT_FALSE(c.ImageToNormalized(Eigen::Vector2d(321 + 1.05 * rim, 239)).allFinite());
  EXPECT_FALSE(c.ImageToNormalized(Eigen::Vector2d(321 + 3 * rim, 239 + rim)).allFinite());
  // The centre is exact, and the projection has a finite derivative there (for Ceres).
  EXPECT_LT(c.ImageToNormalized(Eigen::Vector2d(321, 239)).norm(), 1e-15);
}

TEST(CameraTest, BatchUndistortionAgreesWithTheSolver) {
  // The fisheye batch goes through OpenCV, checked by re-projection; it must give the
  // solver's answer everywhere, and the solver's NaN where no ray exists (OpenCV itself
  // clips beyond 90 degrees and would return a point there).
  Camera wide = MakeCamera(CameraModel::kOpenCVFisheye);
  std::fill(wide.params.begin() + 4, wide.params.end(), 0.0);
  const double rim = 290 * M_PI / 2;
  for (const Camera& c : {MakeCamera(CameraModel::kOpenCVFisheye), wide,
                          MakeCamera(CameraModel::kOpenCV), MakeCamera(CameraModel::kFullOpenCV)}) {
    std::mt19937 rng(4);
    std::uniform_real_distribution<double> ux(0, 640), uy(0, 480);
    std::vector<Eigen::Vector2d> pixels = {
        Eigen::Vector2d(c.PrincipalX(), c.PrincipalY()),  // the centre
        Eigen::Vector2d(321 + 0.97 * rim, 239), Eigen::Vector2d(321 + 1.05 * rim, 239),
        Eigen::Vector2d(321 + 3 * rim, 239 + rim), Eigen::Vector2d(321 - 1.2 * rim, 239 - rim)};
    for (int i = 0; i < 400; ++i) pixels.emplace_back(ux(rng), uy(rng));
    const std::vector<Eigen::Vector2d> batch = c.ImageToNormalized(pixels);
    ASSERT_EQ(batch.size(), pixels.size());
    int without_ray = 0;
    for (size_t i = 0; i < pixels.size(); ++i) {
      const Eigen::Vector2d solver = c.ImageToNormalized(pixels[i]);
      ASSERT_EQ(solver.allFinite(), batch[i].allFinite()) << CameraModelName(c.model) << " " << i;
      if (!solver.allFinite()) {
        ++without_ray;
        continue;
      }
      // As pixels: the distance of the two rays, re-projected.
      EXPECT_LT((c.NormalizedToImage(batch[i]) - pixels[i]).norm(), 1e-9) << i;
      const double angle = std::acos(std::min(
          1.0, batch[i].homogeneous().normalized().dot(solver.homogeneous().normalized())));
      EXPECT_LT(angle, 1e-7) << i;  // acos resolves no finer near 1
    }
    if (c.params == wide.params) EXPECT_EQ(without_ray, 3);  // the three beyond the rim
  }
  EXPECT_TRUE(MakeCamera(CameraModel::kOpenCVFisheye)
                  .ImageToNormalized(std::vector<Eigen::Vector2d>())
                  .empty());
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
