#include "air_hloc/pose/refine.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

#include "support/synthetic_pose.h"

namespace air_hloc {
namespace {

using Scene = testing::PoseScene;
using testing::DistortedCamera;

// Fixed ground-truth pose, points from `seed`; the noise uses its own stream so that
// changing the noise level keeps the geometry.
Scene MakeScene(const Camera& camera, int n, double noise_px, uint64_t seed,
                uint64_t noise_seed = 99) {
  std::mt19937_64 rng(seed), noise_rng(noise_seed);
  std::uniform_real_distribution<double> ux(0, camera.width), uy(0, camera.height), depth(2, 8);
  std::normal_distribution<double> noise(0, noise_px);
  Scene s;
  s.cam_from_world = Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, 1, -0.3).normalized())),
      Eigen::Vector3d(0.5, -1.0, 2.0));
  const Rigid3d world_from_cam = s.cam_from_world.Inverse();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d pixel(ux(rng), uy(rng));
    s.points3d.push_back(testing::PointSeenAt(camera, world_from_cam, pixel, depth(rng)));
    s.points2d.push_back(pixel + Eigen::Vector2d(noise(noise_rng), noise(noise_rng)));
  }
  return s;
}

Rigid3d Perturb(const Rigid3d& pose, double deg, double meters) {
  const Eigen::Quaterniond d(
      Eigen::AngleAxisd(deg * M_PI / 180.0, Eigen::Vector3d(1, -1, 0.5).normalized()));
  return Rigid3d((d * pose.rotation).normalized(),
                 pose.translation + meters * Eigen::Vector3d(0.6, 0.0, -0.8));
}

// Error of an estimate in the covariance's parameters: world_from_cam = (Exp(dtheta) R_wc,
// c + dc) relative to the ground truth.
Eigen::Matrix<double, 6, 1> ErrorVector(const Rigid3d& gt, const Rigid3d& est) {
  Eigen::Quaterniond d = est.rotation.conjugate() * gt.rotation;  // R_wc_est R_wc_gt^T
  if (d.w() < 0) d.coeffs() *= -1.0;
  const double s = d.vec().norm();
  Eigen::Matrix<double, 6, 1> e;
  e.head<3>() = (s > 0 ? 2.0 * std::atan2(s, d.w()) / s : 2.0) * d.vec();
  e.tail<3>() = ProjectionCenter(est) - ProjectionCenter(gt);
  return e;
}

bool Refine(const Scene& s, const Camera& camera, Rigid3d* pose, Matrix6d* cov,
            PoseRefinementStats* stats) {
  PoseRefinementOptions options;
  return RefinePose(options, s.points2d, s.points3d, camera, pose, cov, stats);
}

TEST(RefineTest, ConvergesFromPerturbedStart) {
  for (const Camera& camera : {Camera::Pinhole(640, 480, 500, 500, 320, 240), DistortedCamera()}) {
    const Scene s = MakeScene(camera, 150, 0.0, 1);
    Rigid3d pose = Perturb(s.cam_from_world, 2.0, 0.1);
    Matrix6d cov;
    PoseRefinementStats stats;
    ASSERT_TRUE(Refine(s, camera, &pose, &cov, &stats));
    EXPECT_LT(PositionErrorMeters(s.cam_from_world, pose), 1e-7);
    EXPECT_LT(RotationErrorDegrees(s.cam_from_world, pose), 1e-6);
    EXPECT_LT(stats.final_cost, stats.initial_cost);
    EXPECT_LT(stats.rms_reprojection_error, 1e-6);
    EXPECT_GT(stats.num_iterations, 0);
  }
}

TEST(RefineTest, ReducesErrorWithNoise) {
  const Camera camera = DistortedCamera();
  const Scene s = MakeScene(camera, 300, 1.0, 2);
  const Rigid3d start = Perturb(s.cam_from_world, 1.0, 0.05);
  Rigid3d pose = start;
  PoseRefinementStats stats;
  ASSERT_TRUE(Refine(s, camera, &pose, nullptr, &stats));
  EXPECT_LT(PositionErrorMeters(s.cam_from_world, pose),
            0.2 * PositionErrorMeters(s.cam_from_world, start));
  EXPECT_LT(RotationErrorDegrees(s.cam_from_world, pose),
            0.2 * RotationErrorDegrees(s.cam_from_world, start));
  EXPECT_NEAR(stats.rms_reprojection_error, std::sqrt(2.0), 0.3);  // 2D noise of 1 px
  EXPECT_FALSE(stats.covariance_valid);                            // not requested
}

TEST(RefineTest, CovarianceSymmetricPsdAndShrinks) {
  const Camera camera = Camera::Pinhole(640, 480, 500, 500, 320, 240);
  auto covariance = [&](int n, double noise) {
    const Scene s = MakeScene(camera, n, noise, 3);
    Rigid3d pose = s.cam_from_world;
    Matrix6d cov;
    PoseRefinementStats stats;
    EXPECT_TRUE(Refine(s, camera, &pose, &cov, &stats));
    EXPECT_TRUE(stats.covariance_valid);
    return cov;
  };
  const Matrix6d base = covariance(100, 1.0);
  EXPECT_LT((base - base.transpose()).norm(), 1e-12 * base.norm());
  // Positive definite: the Cholesky factorisation exists.
  EXPECT_EQ(base.llt().info(), Eigen::Success);
  EXPECT_GT(base.diagonal().minCoeff(), 0);
  const Matrix6d more_points = covariance(1000, 1.0);
  const Matrix6d less_noise = covariance(100, 0.1);
  EXPECT_LT(more_points.trace(), 0.3 * base.trace());
  EXPECT_LT(less_noise.trace(), 0.05 * base.trace());
  const Eigen::Matrix3d rot_more = more_points.topLeftCorner<3, 3>();
  const Eigen::Matrix3d rot_base = base.topLeftCorner<3, 3>();
  const Eigen::Matrix3d pos_more = more_points.bottomRightCorner<3, 3>();
  const Eigen::Matrix3d pos_base = base.bottomRightCorner<3, 3>();
  EXPECT_LT(rot_more.trace(), rot_base.trace());
  EXPECT_LT(pos_more.trace(), pos_base.trace());
}

// The reported covariance predicts the actual error distribution of world_from_cam in the
// documented parameters: the mean Mahalanobis distance is about 6 (chi-square, 6 DOF).
// A wrong factor, frame or block order would push it far off.
TEST(RefineTest, CovarianceMatchesMonteCarloInDocumentedConvention) {
  const Camera camera = DistortedCamera();
  const int trials = 300;
  double mahalanobis = 0;
  Matrix6d empirical = Matrix6d::Zero(), predicted = Matrix6d::Zero();
  for (int t = 0; t < trials; ++t) {
    const Scene s = MakeScene(camera, 60, 0.5, 4, 1000 + t);
    Rigid3d pose = s.cam_from_world;
    Matrix6d cov;
    PoseRefinementStats stats;
    ASSERT_TRUE(Refine(s, camera, &pose, &cov, &stats));
    ASSERT_TRUE(stats.covariance_valid);
    const Eigen::Matrix<double, 6, 1> e = ErrorVector(s.cam_from_world, pose);
    mahalanobis += e.dot(cov.llt().solve(e));
    empirical += e * e.transpose();
    predicted += cov;
  }
  mahalanobis /= trials;
  EXPECT_GT(mahalanobis, 4.5);
  EXPECT_LT(mahalanobis, 7.5);
  for (int i = 0; i < 6; ++i) {
    EXPECT_GT(empirical(i, i) / predicted(i, i), 0.6) << i;
    EXPECT_LT(empirical(i, i) / predicted(i, i), 1.6) << i;
  }
}

TEST(RefineTest, RejectsBadInput) {
  const Camera camera = Camera::Pinhole(640, 480, 500, 500, 320, 240);
  const Scene s = MakeScene(camera, 20, 0.0, 5);
  PoseRefinementOptions options;
  Rigid3d pose = s.cam_from_world;
  std::vector<Eigen::Vector2d> p2(s.points2d.begin(), s.points2d.begin() + 3);
  std::vector<Eigen::Vector3d> p3(s.points3d.begin(), s.points3d.begin() + 3);
  EXPECT_FALSE(RefinePose(options, p2, p3, camera, &pose, nullptr, nullptr));
  p2 = s.points2d;
  p2.pop_back();
  EXPECT_FALSE(RefinePose(options, p2, s.points3d, camera, &pose, nullptr, nullptr));
  p2 = s.points2d;
  p2[0].x() = std::nan("");
  EXPECT_FALSE(RefinePose(options, p2, s.points3d, camera, &pose, nullptr, nullptr));
  Camera bad = camera;
  bad.params[0] = -1;
  EXPECT_FALSE(RefinePose(options, s.points2d, s.points3d, bad, &pose, nullptr, nullptr));
  options.loss_scale = 0;
  EXPECT_THROW(RefinePose(options, s.points2d, s.points3d, camera, &pose, nullptr, nullptr),
               std::invalid_argument);
}

}  // namespace
}  // namespace air_hloc
