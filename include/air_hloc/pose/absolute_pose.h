// Absolute pose from 2D-3D correspondences: P3P inside LO-RANSAC, error in pixels.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "air_hloc/geometry/camera.h"
#include "air_hloc/geometry/rigid3.h"
#include "air_hloc/pose/lo_ransac.h"

namespace air_hloc {

// Estimator for LoRansac. Works on undistorted normalised points so the minimal solver
// sees a pinhole camera; the error is scaled back to pixels by the focal length.
class AbsolutePoseEstimator {
 public:
  using Model = Rigid3d;
  static constexpr int kMinSampleSize = 3;

  AbsolutePoseEstimator(const std::vector<Eigen::Vector2d>& normalized,
                        const std::vector<Eigen::Vector3d>& points3d, double focal);
  int NumData() const { return static_cast<int>(points3d_.size()); }
  void MinimalSolve(const std::vector<int>& sample, std::vector<Rigid3d>* models) const;
  double SquaredError(const Rigid3d& cam_from_world, int i) const;
  // Gauss-Newton on the inliers' normalised reprojection errors.
  void LocalOptimize(const std::vector<int>& inliers, Rigid3d* cam_from_world) const;

 private:
  const std::vector<Eigen::Vector2d>& normalized_;
  const std::vector<Eigen::Vector3d>& points3d_;
  std::vector<Eigen::Vector3d> bearings_;
  double focal2_;
};

// points2d in pixels (distorted, as observed). Returns stats; *inliers empty when no model
// (cam_from_world is then left as it was). False when the input is degenerate (fewer than
// 4 points, mismatched sizes, non-finite values, invalid camera, all 3D points collinear).
// stats may be null. Throws std::invalid_argument on bad options.
bool EstimateAbsolutePose(const RansacOptions& options,
                          const std::vector<Eigen::Vector2d>& points2d,
                          const std::vector<Eigen::Vector3d>& points3d, const Camera& camera,
                          Rigid3d* cam_from_world, std::vector<int>* inliers, RansacStats* stats);

// Indices of the correspondences that cam_from_world reprojects within max_error px (in
// front of the camera).
std::vector<int> ExplainedCorrespondences(const Rigid3d& cam_from_world,
                                          const std::vector<Eigen::Vector2d>& points2d,
                                          const std::vector<Eigen::Vector3d>& points3d,
                                          const Camera& camera, double max_error);

}  // namespace air_hloc
