#include "air_hloc/geometry/pose_covariance.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <random>

namespace air_hloc {
namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;

// Applies a perturbation in the convention of the header: (Exp(dtheta) R, p + dp).
Rigid3d Perturb(const Rigid3d& pose, const Vector6d& delta) {
  const Eigen::Vector3d w = delta.head<3>();
  const Eigen::Quaterniond q = w.norm() > 0
                                   ? Eigen::Quaterniond(Eigen::AngleAxisd(w.norm(), w.normalized()))
                                   : Eigen::Quaterniond::Identity();
  return Rigid3d(q * pose.rotation, pose.translation + delta.tail<3>());
}

const Rigid3d kMapFromCamera(Eigen::Quaterniond(0.3, -0.6, 0.5, 0.55).normalized(),
                             Eigen::Vector3d(3, -1, 1.5));
// An optical camera 10 cm ahead, 3 cm right and 25 cm above base_link, looking along x.
const Rigid3d kCameraFromBase =
    Rigid3d(Eigen::Quaterniond(0.5, -0.5, 0.5, -0.5), Eigen::Vector3d(0.1, -0.03, 0.25)).Inverse();

TEST(PoseCovariance, ComposeMatchesSampledPoses) {
  // A random positive definite covariance, sampled; the spread of the composed pose must
  // match the transformed covariance.
  std::mt19937 rng(4);
  std::normal_distribution<double> normal;
  Matrix6d a;
  for (int i = 0; i < 36; ++i) a(i / 6, i % 6) = normal(rng);
  const Matrix6d covariance = 1e-4 * (a * a.transpose() + Matrix6d::Identity());
  const Eigen::LLT<Matrix6d> llt(covariance);
  const Rigid3d map_from_base = kMapFromCamera * kCameraFromBase;
  const Matrix6d expected = ComposeCovariance(kMapFromCamera, covariance, kCameraFromBase);

  const int n = 20000;
  Matrix6d sampled = Matrix6d::Zero();
  for (int s = 0; s < n; ++s) {
    Vector6d z;
    for (int i = 0; i < 6; ++i) z(i) = normal(rng);
    const Rigid3d perturbed = Perturb(kMapFromCamera, llt.matrixL() * z) * kCameraFromBase;
    const Vector6d d = PoseDifference(perturbed, map_from_base);
    sampled += d * d.transpose();
  }
  sampled /= n;
  EXPECT_LT((sampled - expected).norm(), 0.05 * expected.norm()) << sampled << "\n" << expected;
  // Not the untransformed one: the 90-degree optical rotation and the lever arm matter.
  EXPECT_GT((covariance - expected).norm(), 0.05 * expected.norm());
}

TEST(PoseCovariance, ComposeIsExactToFirstOrder) {
  const Rigid3d map_from_base = kMapFromCamera * kCameraFromBase;
  for (int k = 0; k < 6; ++k) {
    Vector6d delta = Vector6d::Zero();
    delta(k) = 1e-7;
    Matrix6d one = delta * delta.transpose();
    const Vector6d moved =
        PoseDifference(Perturb(kMapFromCamera, delta) * kCameraFromBase, map_from_base);
    const Matrix6d expected = moved * moved.transpose();
    EXPECT_LT((ComposeCovariance(kMapFromCamera, one, kCameraFromBase) - expected).norm(), 1e-20);
  }
}

TEST(PoseCovariance, IdentityExtrinsicKeepsTheCovariance) {
  Matrix6d c = Matrix6d::Identity();
  c(0, 3) = c(3, 0) = 0.3;
  EXPECT_TRUE(ComposeCovariance(kMapFromCamera, c, Rigid3d()).isApprox(c));
}

TEST(PoseCovariance, UsableAndUnknown) {
  EXPECT_FALSE(IsUsableCovariance(Matrix6d::Zero()));
  Matrix6d nan = Matrix6d::Identity();
  nan(2, 2) = NAN;
  EXPECT_FALSE(IsUsableCovariance(nan));
  Matrix6d indefinite = Matrix6d::Identity();
  indefinite(5, 5) = -1;
  EXPECT_FALSE(IsUsableCovariance(indefinite));
  Matrix6d asymmetric = Matrix6d::Identity();
  asymmetric(0, 1) = 0.5;
  EXPECT_FALSE(IsUsableCovariance(asymmetric));
  EXPECT_TRUE(IsUsableCovariance(Matrix6d::Identity() * 1e-8));
  const Matrix6d unknown = UnknownCovariance();
  EXPECT_TRUE(IsUsableCovariance(unknown));
  EXPECT_DOUBLE_EQ(unknown(3, 3), kUnknownPositionSigma * kUnknownPositionSigma);
  EXPECT_DOUBLE_EQ(unknown(0, 0), kUnknownRotationSigma * kUnknownRotationSigma);
  // Positive definite after composing with an extrinsic too.
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(
      ComposeCovariance(kMapFromCamera, unknown, kCameraFromBase));
  EXPECT_GT(eig.eigenvalues().minCoeff(), 0);
}

TEST(PoseCovariance, PoseDifferenceOfAPerturbation) {
  Vector6d delta;
  delta << 0.01, -0.02, 0.03, 0.5, -0.1, 0.2;
  const Vector6d d = PoseDifference(Perturb(kMapFromCamera, delta), kMapFromCamera);
  EXPECT_LT((d - delta).norm(), 1e-12);
}

TEST(PoseCovariance, MahalanobisOfAPerturbation) {
  Vector6d delta;
  delta << 0.02, 0, 0, 0.3, 0, 0;  // 2 sigma in rotation about x, 3 sigma along x
  Matrix6d c = Matrix6d::Zero();
  c.diagonal() << 1e-4, 1e-4, 1e-4, 0.01, 0.01, 0.01;
  EXPECT_NEAR(PoseMahalanobis2(Perturb(kMapFromCamera, delta), kMapFromCamera, c), 4 + 9, 1e-9);
  EXPECT_NEAR(PoseMahalanobis2(kMapFromCamera, kMapFromCamera, c), 0, 1e-12);
  // A covariance that cannot be inverted gives no agreement.
  c(3, 3) = 0;
  EXPECT_TRUE(std::isinf(PoseMahalanobis2(kMapFromCamera, kMapFromCamera, c)));
  c(3, 3) = std::nan("");
  EXPECT_TRUE(std::isinf(PoseMahalanobis2(kMapFromCamera, kMapFromCamera, c)));
}

}  // namespace
}  // namespace air_hloc
