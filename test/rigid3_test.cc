#include "air_hloc/geometry/rigid3.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

namespace air_hloc {
namespace {

// Element-wise loop: Eigen's vectorised reductions on 4x4 matrices trip a GCC 12 AVX-512
// false-positive warning.
double MaxAbsDiff(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  double m = 0;
  for (int i = 0; i < a.rows(); ++i) {
    for (int j = 0; j < a.cols(); ++j) m = std::max(m, std::abs(a(i, j) - b(i, j)));
  }
  return m;
}

Rigid3d RandomPose(std::mt19937* rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Quaterniond q(Eigen::Vector4d(n(*rng), n(*rng), n(*rng), n(*rng)).normalized());
  return Rigid3d(q, Eigen::Vector3d(n(*rng), n(*rng), n(*rng)) * 3.0);
}

TEST(Rigid3Test, InverseComposesToIdentity) {
  std::mt19937 rng(3);
  for (int i = 0; i < 20; ++i) {
    const Rigid3d a = RandomPose(&rng);
    const Rigid3d id = a * a.Inverse();
    EXPECT_LT(id.translation.norm(), 1e-12);
    EXPECT_NEAR(std::abs(id.rotation.w()), 1.0, 1e-12);
    const Eigen::Vector3d p(0.3, -1.2, 4.0);
    EXPECT_LT((a.Inverse() * (a * p) - p).norm(), 1e-12);
  }
}

TEST(Rigid3Test, MatrixRoundTripAndComposition) {
  std::mt19937 rng(5);
  const Rigid3d a = RandomPose(&rng), b = RandomPose(&rng);
  const Rigid3d a2 = Rigid3d::FromMatrix(a.ToMatrix());
  EXPECT_LT(MaxAbsDiff(a2.ToMatrix(), a.ToMatrix()), 1e-12);
  EXPECT_LT(MaxAbsDiff(a.ToMatrix3x4(), a.ToMatrix().topRows<3>()), 1e-15);
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(-4, 0.5, 2)}) {
    EXPECT_LT(((a * b) * p - a * (b * p)).norm(), 1e-12);
    EXPECT_LT((a * p - a.ToMatrix3x4() * p.homogeneous()).norm(), 1e-12);
  }
}

TEST(Rigid3Test, FromMatrixProjectsNearlyOrthogonalRotation) {
  std::mt19937 rng(7);
  const Rigid3d a = RandomPose(&rng);
  Eigen::Matrix4d m = a.ToMatrix();
  m.topLeftCorner<3, 3>() += 1e-4 * Eigen::Matrix3d::Random();  // e.g. few printed digits
  const Rigid3d b = Rigid3d::FromMatrix(m);
  EXPECT_NEAR(b.rotation.norm(), 1.0, 1e-12);
  EXPECT_LT(RotationErrorDegrees(a, b), 0.05);
  EXPECT_LT((b.translation - a.translation).norm(), 1e-15);
}

TEST(Rigid3Test, ProjectionCenterMapsToCameraOrigin) {
  std::mt19937 rng(9);
  const Rigid3d cam_from_world = RandomPose(&rng);
  EXPECT_LT((cam_from_world * ProjectionCenter(cam_from_world)).norm(), 1e-12);
  EXPECT_LT((ProjectionCenter(cam_from_world) - cam_from_world.Inverse().translation).norm(),
            1e-12);
}

TEST(Rigid3Test, OpticalAxisAndSharedViewpoint) {
  // A camera at (1, 0, 0) turned 90 degrees about y looks along world +x.
  const Eigen::Quaterniond r(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()));
  const Eigen::Vector3d centre(1, 0, 0);
  const Rigid3d turned(r.conjugate(), -(r.conjugate() * centre));
  EXPECT_TRUE(OpticalAxis(turned).isApprox(Eigen::Vector3d::UnitX(), 1e-12));
  const Rigid3d ahead;                                    // at the origin, looking along +z
  EXPECT_FALSE(SharesViewpoint(turned, ahead, 2.0, 45));  // near, 90 degrees apart
  EXPECT_TRUE(SharesViewpoint(turned, ahead, 2.0, 91));
  EXPECT_FALSE(SharesViewpoint(turned, ahead, 0.5, 91));  // 1 m apart
  EXPECT_TRUE(SharesViewpoint(ahead, ahead, 0.0, 1e-3));
}

TEST(Rigid3Test, PositionAndRotationErrors) {
  std::mt19937 rng(11);
  const Rigid3d gt = RandomPose(&rng);
  EXPECT_NEAR(PositionErrorMeters(gt, gt), 0.0, 1e-12);
  EXPECT_NEAR(RotationErrorDegrees(gt, gt), 0.0, 1e-12);

  // Move the camera centre by a known offset, keeping the orientation.
  Rigid3d world_from_cam = gt.Inverse();
  world_from_cam.translation += Eigen::Vector3d(0.3, 0.4, 0.0);
  EXPECT_NEAR(PositionErrorMeters(gt, world_from_cam.Inverse()), 0.5, 1e-12);
  EXPECT_NEAR(RotationErrorDegrees(gt, world_from_cam.Inverse()), 0.0, 1e-9);

  // Rotate by a known angle; the sign of the quaternion must not matter.
  for (double deg : {1e-6, 0.5, 10.0, 90.0, 179.0}) {
    const Eigen::Quaterniond d(
        Eigen::AngleAxisd(deg * M_PI / 180.0, Eigen::Vector3d(1, 2, -1).normalized()));
    Rigid3d est(gt.rotation * d, gt.translation);
    EXPECT_NEAR(RotationErrorDegrees(gt, est), deg, 1e-9 * std::max(1.0, deg));
    est.rotation.coeffs() *= -1.0;
    EXPECT_NEAR(RotationErrorDegrees(gt, est), deg, 1e-9 * std::max(1.0, deg));
    EXPECT_NEAR(RotationErrorDegrees(est, gt), deg, 1e-9 * std::max(1.0, deg));
  }
}

}  // namespace
}  // namespace air_hloc
