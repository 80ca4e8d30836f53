// Non-linear refinement of an absolute pose on its inliers (Ceres, robust loss), and the
// pose covariance from the refinement's Jacobian.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "air_hloc/geometry/camera.h"
#include "air_hloc/geometry/rigid3.h"

namespace air_hloc {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

struct PoseRefinementOptions {
  // Cauchy loss scale (px): residuals well beyond it barely pull the pose.
  double loss_scale = 1.0;
  int max_num_iterations = 50;
  // Estimate the 6x6 covariance after refinement.
  bool compute_covariance = true;

  void Check() const;
};

struct PoseRefinementStats {
  bool converged = false;
  int num_iterations = 0;
  double initial_cost = 0;
  double final_cost = 0;
  double rms_reprojection_error = 0;  // px, over the inputs in front of the camera
  // False when the covariance was not requested or the problem was rank deficient; the
  // covariance is then left zero.
  bool covariance_valid = false;
};

// Covariance convention of the core (ROS order conversion lives in the ROS layer):
// the covariance of world_from_cam with parameters [dtheta (3), dc (3)] where
// world_from_cam = (Exp(dtheta) * R_wc, c + dc): rotation about the world axes, then the
// camera centre in world coordinates. Units rad^2 and m^2. Scaled by the residual variance
// sigma^2 = sum r^2 / (2N - 6) (r in px). Needs N >= 4 points in front of the camera;
// false on bad input (sizes, non-finite values, invalid camera or pose). covariance and
// stats may be null. Throws std::invalid_argument on bad options.
bool RefinePose(const PoseRefinementOptions& options, const std::vector<Eigen::Vector2d>& points2d,
                const std::vector<Eigen::Vector3d>& points3d, const Camera& camera,
                Rigid3d* cam_from_world, Matrix6d* covariance, PoseRefinementStats* stats);

}  // namespace air_hloc
