#include "air_hloc/map/triangulation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <stdexcept>

namespace air_hloc {
namespace {

// Camera at `center` looking at `target` (z forward, y down).
Rigid3d LookAt(const Eigen::Vector3d& center, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - center).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d(0, 1, 0).cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r_cw;
  r_cw.row(0) = x.transpose();
  r_cw.row(1) = y.transpose();
  r_cw.row(2) = z.transpose();
  const Eigen::Quaterniond q(r_cw);
  return Rigid3d(q, -(q * center));
}

Eigen::Vector2d Project(const Camera& camera, const Rigid3d& cam_from_world,
                        const Eigen::Vector3d& x) {
  const Eigen::Vector3d p = cam_from_world * x;
  return camera.NormalizedToImage(Eigen::Vector2d(p.x() / p.z(), p.y() / p.z()));
}

class TriangulationTest : public ::testing::Test {
 protected:
  TriangulationTest() : pinhole_(Camera::Pinhole(640, 480, 500, 500, 320, 240)) {
    distorted_.model = CameraModel::kOpenCV;
    distorted_.width = 640;
    distorted_.height = 480;
    distorted_.params = {520, 515, 318, 242, -0.25, 0.08, 0.001, -0.001};
  }

  // n cameras on an arc of `baseline` metres, all looking at the point.
  std::vector<TrackObservation> MakeTrack(const Camera& camera, int n, double baseline,
                                          double noise_px, uint64_t seed = 1) const {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> noise(0, noise_px);
    std::vector<TrackObservation> track;
    for (int i = 0; i < n; ++i) {
      const double s = n > 1 ? static_cast<double>(i) / (n - 1) - 0.5 : 0.0;
      const Eigen::Vector3d center(baseline * s, 0.1 * i, -5.0 + 0.2 * s);
      // Look slightly off the point so that it is not at the principal point.
      const Rigid3d pose = LookAt(center, point_ + Eigen::Vector3d(0.3, -0.2, 0.0));
      TrackObservation o{&camera, pose, Project(camera, pose, point_)};
      if (noise_px > 0) o.pixel += Eigen::Vector2d(noise(rng), noise(rng));
      track.push_back(o);
    }
    return track;
  }

  Camera pinhole_;
  Camera distorted_;
  Eigen::Vector3d point_{0.5, 0.3, 1.0};
};

TEST_F(TriangulationTest, ExactObservations) {
  for (const Camera* camera : {&pinhole_, &distorted_}) {
    for (bool refine : {false, true}) {
      TriangulationOptions options;
      options.refine = refine;
      const std::vector<TrackObservation> track = MakeTrack(*camera, 4, 2.0, 0.0);
      TriangulationResult result;
      ASSERT_TRUE(TriangulateTrack(options, track, &result));
      EXPECT_LT((result.xyz - point_).norm(), 1e-8);
      EXPECT_EQ(result.inlier_observations, (std::vector<int>{0, 1, 2, 3}));
      EXPECT_LT(result.mean_reprojection_error, 1e-6);
    }
  }
}

TEST_F(TriangulationTest, NoisyObservations) {
  TriangulationOptions options;
  const std::vector<TrackObservation> track = MakeTrack(distorted_, 6, 3.0, 0.5);
  TriangulationResult result;
  ASSERT_TRUE(TriangulateTrack(options, track, &result));
  EXPECT_EQ(result.inlier_observations.size(), 6u);
  // 0.5 px at f = 500, 6 m depth, 3 m baseline: a few millimetres to a centimetre.
  EXPECT_LT((result.xyz - point_).norm(), 0.03);
  EXPECT_GT(result.mean_reprojection_error, 0.05);
  EXPECT_LT(result.mean_reprojection_error, 1.5);
}

TEST_F(TriangulationTest, RemovesOutlierObservation) {
  for (bool refine : {false, true}) {
    TriangulationOptions options;
    options.refine = refine;
    std::vector<TrackObservation> track = MakeTrack(pinhole_, 5, 3.0, 0.2);
    track[2].pixel += Eigen::Vector2d(25, -30);
    TriangulationResult result;
    ASSERT_TRUE(TriangulateTrack(options, track, &result));
    EXPECT_EQ(result.inlier_observations, (std::vector<int>{0, 1, 3, 4}));
    EXPECT_LT((result.xyz - point_).norm(), 0.02);
    EXPECT_LT(result.mean_reprojection_error, options.max_reprojection_error);
  }
}

TEST_F(TriangulationTest, RejectsSmallTriangulationAngle) {
  TriangulationOptions options;
  // 2 cm baseline at 6 m: about 0.2 degrees.
  const std::vector<TrackObservation> track = MakeTrack(pinhole_, 2, 0.02, 0.0);
  TriangulationResult result;
  EXPECT_FALSE(TriangulateTrack(options, track, &result));
  options.min_triangulation_angle = 0.1;
  EXPECT_TRUE(TriangulateTrack(options, track, &result));
  EXPECT_LT((result.xyz - point_).norm(), 1e-5);
}

TEST_F(TriangulationTest, RejectsPointBehindCameras) {
  TriangulationOptions options;
  options.min_triangulation_angle = 0.0;
  // Cameras look away from the point; the rays through its pixels meet behind them.
  std::vector<TrackObservation> track;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d center(1.0 * i - 1.0, 0, -5);
    const Rigid3d pose = LookAt(center, center + (center - point_));
    const Eigen::Vector3d p = pose * point_;
    ASSERT_LT(p.z(), 0);
    track.push_back({&pinhole_, pose, pinhole_.NormalizedToImage(p.hnormalized())});
  }
  TriangulationResult result;
  EXPECT_FALSE(TriangulateTrack(options, track, &result));
  // Mixed: two good views and one whose ray only meets the point behind it is trimmed.
  std::vector<TrackObservation> mixed = MakeTrack(pinhole_, 3, 3.0, 0.0);
  mixed.push_back(track[0]);
  ASSERT_TRUE(TriangulateTrack(options, mixed, &result));
  EXPECT_EQ(result.inlier_observations, (std::vector<int>{0, 1, 2}));
}

TEST_F(TriangulationTest, BadInput) {
  TriangulationOptions options;
  TriangulationResult result;
  std::vector<TrackObservation> track = MakeTrack(pinhole_, 3, 2.0, 0.0);
  EXPECT_FALSE(TriangulateTrack(options, {track[0]}, &result));
  options.min_track_length = 4;
  EXPECT_FALSE(TriangulateTrack(options, track, &result));
  options.min_track_length = 2;
  track[1].camera = nullptr;
  EXPECT_FALSE(TriangulateTrack(options, track, &result));
  options.max_reprojection_error = -1;
  EXPECT_THROW(TriangulateTrack(options, track, &result), std::invalid_argument);
  options = TriangulationOptions();
  options.min_track_length = 1;
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace air_hloc
