#include "air_hloc/pose/absolute_pose.h"

#include <gtest/gtest.h>

#include <limits>
#include <random>
#include <set>

#include "support/synthetic_pose.h"

namespace air_hloc {
namespace {

using Scene = testing::PoseScene;
using testing::DistortedCamera;

// Points seen by `camera` at depths 2-10 m; a fraction of the 2D points replaced by
// uniformly random pixels.
Scene MakeScene(const Camera& camera, int n, double outlier_ratio, double noise_px, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1), ux(0, camera.width), uy(0, camera.height),
      depth(2, 10), unit(0, 1);
  std::normal_distribution<double> noise(0, noise_px);
  Scene s;
  const Eigen::Quaterniond q(Eigen::Vector4d(u(rng), u(rng), u(rng), u(rng)).normalized());
  s.cam_from_world = Rigid3d(q, Eigen::Vector3d(u(rng), u(rng), u(rng)) * 4.0);
  const Rigid3d world_from_cam = s.cam_from_world.Inverse();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d pixel(ux(rng), uy(rng));
    s.points3d.push_back(testing::PointSeenAt(camera, world_from_cam, pixel, depth(rng)));
    if (unit(rng) < outlier_ratio) {
      s.outliers.insert(i);
      s.points2d.emplace_back(ux(rng), uy(rng));
    } else {
      s.points2d.push_back(pixel + Eigen::Vector2d(noise(rng), noise(rng)));
    }
  }
  return s;
}

void ExpectRecovers(const Scene& s, const Camera& camera, double max_pos, double max_rot_deg) {
  RansacOptions options;
  options.max_error = 4.0;
  Rigid3d est;
  std::vector<int> inliers;
  RansacStats stats;
  ASSERT_TRUE(
      EstimateAbsolutePose(options, s.points2d, s.points3d, camera, &est, &inliers, &stats));
  EXPECT_LT(PositionErrorMeters(s.cam_from_world, est), max_pos);
  EXPECT_LT(RotationErrorDegrees(s.cam_from_world, est), max_rot_deg);
  EXPECT_EQ(stats.num_inliers, static_cast<int>(inliers.size()));
  // Every true inlier is found; a random outlier pixel rarely lands within 4 px.
  const int num_true = static_cast<int>(s.points2d.size() - s.outliers.size());
  int true_found = 0;
  for (int i : inliers) true_found += s.outliers.count(i) == 0;
  EXPECT_EQ(true_found, num_true);
  EXPECT_LE(static_cast<int>(inliers.size()) - true_found, 2 + num_true / 50);
}

TEST(AbsolutePoseTest, ExactWithoutOutliers) {
  const Camera camera = Camera::Pinhole(640, 480, 500, 500, 320, 240);
  ExpectRecovers(MakeScene(camera, 200, 0.0, 0.0, 1), camera, 1e-8, 1e-7);
}

TEST(AbsolutePoseTest, HalfOutliers) {
  const Camera camera = Camera::Pinhole(640, 480, 500, 500, 320, 240);
  ExpectRecovers(MakeScene(camera, 1000, 0.5, 0.0, 2), camera, 1e-8, 1e-7);
}

TEST(AbsolutePoseTest, EightyPercentOutliers) {
  const Camera camera = Camera::Pinhole(640, 480, 500, 500, 320, 240);
  ExpectRecovers(MakeScene(camera, 1000, 0.8, 0.0, 3), camera, 1e-8, 1e-7);
}

TEST(AbsolutePoseTest, NoisyHalfOutliers) {
  const Camera camera = Camera::Pinhole(640, 480, 500, 500, 320, 240);
  // 0.5 px noise on 500 inliers at 2-10 m: centimetre-level accuracy.
  ExpectRecovers(MakeScene(camera, 1000, 0.5, 0.5, 4), camera, 0.05, 0.2);
}

TEST(AbsolutePoseTest, DistortedCamera) {
  const Camera camera = DistortedCamera();
  const Scene s = MakeScene(camera, 600, 0.5, 0.0, 5);
  ExpectRecovers(s, camera, 1e-7, 1e-6);
  // Ignoring the distortion loses accuracy: the test would catch a pinhole-only path.
  Camera pinhole = Camera::Pinhole(640, 480, 520, 515, 318, 242);
  RansacOptions options;
  Rigid3d est;
  std::vector<int> inliers;
  ASSERT_TRUE(
      EstimateAbsolutePose(options, s.points2d, s.points3d, pinhole, &est, &inliers, nullptr));
  EXPECT_GT(PositionErrorMeters(s.cam_from_world, est), 1e-3);
}

TEST(AbsolutePoseTest, FisheyeCameraAndPixelsWithoutRays) {
  Camera camera;
  camera.model = CameraModel::kOpenCVFisheye;
  camera.width = 640;
  camera.height = 480;
  camera.params = {290, 291, 321, 239, -0.01, 0.04, -0.04, 0.008};  // ~160 deg diagonal
  Scene s = MakeScene(camera, 600, 0.5, 0.0, 8);
  ExpectRecovers(s, camera, 1e-7, 1e-6);
  // Keypoints that no ray reaches (beyond the image circle, at theta_d > pi / 2 f) are left
  // out, and the inlier indices still refer to the caller's points.
  s = MakeScene(camera, 400, 0.0, 0.0, 9);
  std::vector<Eigen::Vector2d> points2d = s.points2d;
  std::vector<Eigen::Vector3d> points3d = s.points3d;
  for (int i = 0; i < 50; ++i) {
    points2d.insert(points2d.begin() + 3 * i, Eigen::Vector2d(-2000 - i, 3));
    points3d.insert(points3d.begin() + 3 * i, Eigen::Vector3d(i, 1, 2));
  }
  ASSERT_FALSE(camera.ImageToNormalized(points2d[0]).allFinite());
  RansacOptions options;
  Rigid3d est;
  std::vector<int> inliers;
  ASSERT_TRUE(EstimateAbsolutePose(options, points2d, points3d, camera, &est, &inliers, nullptr));
  EXPECT_LT(PositionErrorMeters(s.cam_from_world, est), 1e-6);
  EXPECT_EQ(inliers.size(), s.points2d.size());
  for (int i : inliers) EXPECT_TRUE(camera.ImageToNormalized(points2d[i]).allFinite()) << i;
}

TEST(AbsolutePoseTest, DeterministicForSeed) {
  const Camera camera = Camera::Pinhole(640, 480, 500, 500, 320, 240);
  const Scene s = MakeScene(camera, 300, 0.5, 1.0, 6);
  RansacOptions options;
  Rigid3d a, b;
  std::vector<int> ia, ib;
  RansacStats sa, sb;
  ASSERT_TRUE(EstimateAbsolutePose(options, s.points2d, s.points3d, camera, &a, &ia, &sa));
  ASSERT_TRUE(EstimateAbsolutePose(options, s.points2d, s.points3d, camera, &b, &ib, &sb));
  EXPECT_EQ(ia, ib);
  EXPECT_EQ(sa.num_iterations, sb.num_iterations);
  EXPECT_EQ(a.ToMatrix(), b.ToMatrix());
}

TEST(AbsolutePoseTest, RejectsDegenerateInput) {
  const Camera camera = Camera::Pinhole(640, 480, 500, 500, 320, 240);
  Scene s = MakeScene(camera, 50, 0.0, 0.0, 7);
  RansacOptions options;
  Rigid3d est;
  std::vector<int> inliers;
  RansacStats stats;

  // Fewer than 4 points.
  std::vector<Eigen::Vector2d> p2(s.points2d.begin(), s.points2d.begin() + 3);
  std::vector<Eigen::Vector3d> p3(s.points3d.begin(), s.points3d.begin() + 3);
  EXPECT_FALSE(EstimateAbsolutePose(options, p2, p3, camera, &est, &inliers, &stats));
  // Mismatched sizes.
  p2 = s.points2d;
  p2.pop_back();
  EXPECT_FALSE(EstimateAbsolutePose(options, p2, s.points3d, camera, &est, &inliers, &stats));
  // Non-finite values.
  p2 = s.points2d;
  p2[10].x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(EstimateAbsolutePose(options, p2, s.points3d, camera, &est, &inliers, &stats));
  p3 = s.points3d;
  p3[5].z() = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(EstimateAbsolutePose(options, s.points2d, p3, camera, &est, &inliers, &stats));
  // Invalid camera.
  Camera bad = camera;
  bad.params.pop_back();
  EXPECT_FALSE(EstimateAbsolutePose(options, s.points2d, s.points3d, bad, &est, &inliers, &stats));
  // All 3D points on one line (exactly, and up to rounding-level noise).
  p3 = s.points3d;
  const Eigen::Vector3d a(1, 2, 3), dir = Eigen::Vector3d(0.3, -0.5, 1).normalized();
  for (size_t i = 0; i < p3.size(); ++i) {
    p3[i] = a + dir * (0.1 * i) + Eigen::Vector3d::Constant(1e-12 * (i % 3));
  }
  EXPECT_FALSE(EstimateAbsolutePose(options, s.points2d, p3, camera, &est, &inliers, &stats));
  EXPECT_TRUE(inliers.empty());
  // The same input with the real points works.
  EXPECT_TRUE(
      EstimateAbsolutePose(options, s.points2d, s.points3d, camera, &est, &inliers, &stats));
  EXPECT_EQ(inliers.size(), s.points2d.size());
}

TEST(AbsolutePoseTest, PureOutliersGiveFewInliers) {
  const Camera camera = Camera::Pinhole(640, 480, 500, 500, 320, 240);
  const Scene s = MakeScene(camera, 200, 1.0, 0.0, 8);
  RansacOptions options;
  options.max_error = 2.0;
  Rigid3d est;
  std::vector<int> inliers;
  RansacStats stats;
  ASSERT_TRUE(
      EstimateAbsolutePose(options, s.points2d, s.points3d, camera, &est, &inliers, &stats));
  EXPECT_LT(stats.inlier_ratio, 0.2);
}

TEST(LoRansacTest, RequiredIterationsClampsAndDecreases) {
  EXPECT_EQ(internal::RequiredIterations(100, 100, 3, 0.9999), 0);
  EXPECT_EQ(internal::RequiredIterations(0, 100, 3, 0.9999), std::numeric_limits<int>::max());
  // A tiny (but above epsilon) success probability must not overflow the int.
  EXPECT_EQ(internal::RequiredIterations(1, 100000, 3, 0.9999), std::numeric_limits<int>::max());
  const int half = internal::RequiredIterations(50, 100, 3, 0.9999);
  const int fifth = internal::RequiredIterations(20, 100, 3, 0.9999);
  EXPECT_GT(half, 0);
  EXPECT_GT(fifth, half);
}

}  // namespace
}  // namespace air_hloc
