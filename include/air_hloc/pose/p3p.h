// Minimal absolute pose from three 2D-3D correspondences (Lambda Twist P3P,
// Persson & Nordberg, ECCV 2018).
#pragma once

#include <vector>

#include <Eigen/Core>

#include "air_hloc/geometry/rigid3.h"

namespace air_hloc {

// bearings: unit rays in the camera frame; points: world points. Returns up to four
// cam_from_world solutions with positive depth.
int SolveP3P(const Eigen::Vector3d bearings[3], const Eigen::Vector3d points[3],
             std::vector<Rigid3d>* cam_from_world);

}  // namespace air_hloc
