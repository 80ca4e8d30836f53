// Pose covariances in the core's convention (pose/refine.h): a 6x6 covariance of a_from_b
// over [dtheta (3), dp (3)], where a_from_b = (Exp(dtheta) * R, p + dp): rotation about
// frame a's axes, then frame b's origin in frame a. Units rad^2 and m^2.
#pragma once

#include <Eigen/Core>

#include "air_hloc/geometry/rigid3.h"
#include "air_hloc/pose/refine.h"

namespace air_hloc {

// The covariance of a frame rigidly attached to the one the covariance is about, whose
// origin is `lever_arm` (in frame a's axes) away from it: the rotation is shared, and a
// rotation error moves the attached origin by dtheta x lever_arm. This is the adjoint of the
// rigid attachment, exact to first order.
Matrix6d MoveCovariance(const Matrix6d& covariance, const Eigen::Vector3d& lever_arm);

// The covariance of a_from_c = a_from_b * b_from_c for a fixed (known) b_from_c, e.g.
// map_from_base from map_from_camera and the extrinsic camera_from_base.
Matrix6d ComposeCovariance(const Rigid3d& a_from_b, const Matrix6d& covariance_a_from_b,
                           const Rigid3d& b_from_c);

// Finite, symmetric and positive definite (a Cholesky factorisation succeeds).
bool IsUsableCovariance(const Matrix6d& covariance);

// What "unknown" is published as: a diagonal far wider than any place the map can hold a
// camera, so that an estimator fusing it barely moves. Standard deviations: 100 m on each
// position axis and 1 rad (57 deg) on each rotation axis.
constexpr double kUnknownPositionSigma = 100.0;  // m
constexpr double kUnknownRotationSigma = 1.0;    // rad
Matrix6d UnknownCovariance();
// The covariance itself when usable, UnknownCovariance() otherwise.
Matrix6d PublishedCovariance(const Matrix6d& covariance);

// The 6-vector from b to a: [Log(R_a * R_b^T) (about the common frame's axes), p_a - p_b],
// in the convention above (a = (Exp(dtheta) R_b, p_b + dp)).
Eigen::Matrix<double, 6, 1> PoseDifference(const Rigid3d& a, const Rigid3d& b);

// The squared Mahalanobis distance of PoseDifference(a, b) under `covariance`, in the
// convention above (the gate sums the two poses' covariances; the prior's support test
// uses the prior's alone); infinity when the covariance is not usable.
double PoseMahalanobis2(const Rigid3d& a, const Rigid3d& b, const Matrix6d& covariance);

}  // namespace air_hloc
