#include "air_hloc/tracking/correction_gate.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "air_hloc/geometry/pose_covariance.h"

namespace air_hloc {
namespace {

std::string Format(const char* format, double a, double b) {
  char buf[128];
  snprintf(buf, sizeof(buf), format, a, b);
  return buf;
}

// The rotation about z closest to r (Frobenius): the map-from-odom yaw a 4-DoF
// correction keeps.
Eigen::Quaterniond YawOnly(const Eigen::Quaterniond& r) {
  const Eigen::Matrix3d m = r.toRotationMatrix();
  const double yaw = std::atan2(m(1, 0) - m(0, 1), m(0, 0) + m(1, 1));
  return Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
}

}  // namespace

void CorrectionGateOptions::Check() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument(what); };
  if (dof != 4 && dof != 6) fail("correction_dof must be 4 or 6, got " + std::to_string(dof));
  if (!(gate_probability > 0 && gate_probability < 1)) {
    fail("gate_probability must be in (0, 1), got " + std::to_string(gate_probability));
  }
  if (agreement_frames < 1) {
    fail("correction_agreement_frames must be at least 1, got " + std::to_string(agreement_frames));
  }
  if (!(agreement_min_seconds >= 0) || !std::isfinite(agreement_min_seconds)) {
    fail("correction_agreement_min_seconds must be finite and >= 0");
  }
  if (!(first_correction_confidence >= 0)) {
    fail("first_correction_confidence must be >= 0 (above 1: always wait for agreement)");
  }
  if (!(vio_drift_rate >= 0) || !(vio_rotation_drift_rate >= 0)) {
    fail("vio_drift_rate and vio_rotation_drift_rate must be >= 0");
  }
  if (!(min_position_sigma > 0) || !(min_rotation_sigma_deg > 0)) {
    fail("gate_min_position_sigma and gate_min_rotation_sigma_deg must be > 0");
  }
}

double CorrectionGateOptions::Threshold() const {
  return boost::math::quantile(boost::math::chi_squared(dof), gate_probability);
}

const char* GateStatusName(GateStatus status) {
  return status == GateStatus::kAccepted ? "accepted" : "candidate";
}

CorrectionGate::CorrectionGate(const CorrectionGateOptions& options)
    : options_(options), threshold_((options.Check(), options.Threshold())) {}

void CorrectionGate::Reset() {
  has_correction_ = false;
  current_ = Hypothesis();
  candidates_.clear();
  has_odom_ = false;
  odometer_ = 0;
}

Rigid3d CorrectionGate::CorrectionFrom(const Rigid3d& map_from_camera,
                                       const Rigid3d& odom_from_camera) const {
  Rigid3d map_from_odom = map_from_camera * odom_from_camera.Inverse();
  if (options_.dof == 4) {
    // Keep the camera's localised position; the VIO's roll and pitch stay.
    map_from_odom.rotation = YawOnly(map_from_odom.rotation);
    map_from_odom.translation =
        map_from_camera.translation - map_from_odom.rotation * odom_from_camera.translation;
  }
  return map_from_odom;
}

Matrix6d CorrectionGate::Floored(const Matrix6d& covariance, bool valid) const {
  const double min_rotation = options_.min_rotation_sigma_deg * M_PI / 180;
  Matrix6d floored = valid ? covariance : Matrix6d::Zero();
  for (int i = 0; i < 3; ++i) {
    floored(i, i) = std::max(floored(i, i), min_rotation * min_rotation);
    floored(i + 3, i + 3) =
        std::max(floored(i + 3, i + 3), options_.min_position_sigma * options_.min_position_sigma);
  }
  return floored;
}

CorrectionGate::Hypothesis CorrectionGate::MakeHypothesis(const GateInput& input) const {
  Hypothesis h;
  h.map_from_odom = CorrectionFrom(input.map_from_camera, input.odom_from_camera);
  h.anchor_position = input.map_from_camera.translation;
  h.anchor_covariance = Floored(input.covariance, input.covariance_valid);
  if (options_.dof == 4) {
    // Only the yaw of the pose reaches a 4-DoF correction.
    h.anchor_covariance.block<2, 6>(0, 0).setZero();
    h.anchor_covariance.block<6, 2>(0, 0).setZero();
  }
  h.odometer = odometer_;
  h.stamp = input.stamp;
  return h;
}

Matrix6d CorrectionGate::PredictionCovariance(const Hypothesis& hypothesis,
                                              const Rigid3d& predicted, double odometer) const {
  const double travelled = std::max(0.0, odometer - hypothesis.odometer);
  Matrix6d covariance = MoveCovariance(hypothesis.anchor_covariance,
                                       predicted.translation - hypothesis.anchor_position);
  const double rotation_drift = options_.vio_rotation_drift_rate * travelled;
  const double position_drift = options_.vio_drift_rate * travelled;
  covariance.diagonal().head<3>().array() += rotation_drift * rotation_drift;
  covariance.diagonal().tail<3>().array() += position_drift * position_drift;
  return covariance;
}

bool CorrectionGate::Predict(const Rigid3d& odom_from_camera, Rigid3d* map_from_camera,
                             Matrix6d* covariance) const {
  if (!has_correction_) return false;
  *map_from_camera = current_.map_from_odom * odom_from_camera;
  // The distance to this frame counts too, without moving the odometer (const).
  const double odometer =
      odometer_ + (has_odom_ ? (odom_from_camera.translation - last_odom_position_).norm() : 0.0);
  *covariance = PredictionCovariance(current_, *map_from_camera, odometer);
  return true;
}

double CorrectionGate::Distance2(const Hypothesis& hypothesis, const GateInput& input) const {
  const Rigid3d predicted = hypothesis.map_from_odom * input.odom_from_camera;
  const Matrix6d combined = Floored(input.covariance, input.covariance_valid) +
                            PredictionCovariance(hypothesis, predicted, odometer_);
  if (options_.dof == 4) {
    // Roll and pitch are the VIO's: only yaw and position are tested.
    const Eigen::Matrix<double, 6, 1> residual = PoseDifference(input.map_from_camera, predicted);
    const Eigen::Vector4d r(residual(2), residual(3), residual(4), residual(5));
    const Eigen::Matrix4d c = combined.block<4, 4>(2, 2);
    return r.dot(c.ldlt().solve(r));
  }
  return PoseMahalanobis2(input.map_from_camera, predicted, combined);
}

void CorrectionGate::Travel(const GateInput& input) {
  const Eigen::Vector3d position = input.odom_from_camera.translation;
  if (has_odom_) odometer_ += (position - last_odom_position_).norm();
  last_odom_position_ = position;
  has_odom_ = true;
}

GateDecision CorrectionGate::Jump(const Hypothesis& hypothesis, const std::string& why) {
  current_ = hypothesis;
  has_correction_ = true;
  candidates_.clear();
  GateDecision d;
  d.status = GateStatus::kAccepted;
  d.reason = why;
  d.map_from_odom = current_.map_from_odom;
  return d;
}

GateDecision CorrectionGate::Candidate(const GateInput& input, double mahalanobis2,
                                       const std::string& why) {
  const bool consistent =
      std::all_of(candidates_.begin(), candidates_.end(),
                  [&](const Hypothesis& c) { return Distance2(c, input) <= threshold_; });
  std::string reason = why;
  if (!consistent) {
    reason += "; disagrees with the held candidates, which are dropped";
    candidates_.clear();
  }
  candidates_.push_back(MakeHypothesis(input));
  const int held = static_cast<int>(candidates_.size());
  const double span = candidates_.back().stamp - candidates_.front().stamp;
  const bool lasted = !has_correction_ || span >= options_.agreement_min_seconds;
  if (held >= options_.agreement_frames && lasted) {
    GateDecision d = Jump(candidates_.back(), reason + "; " + std::to_string(held) +
                                                  " consecutive candidates agree: correction "
                                                  "jumps");
    d.mahalanobis2 = mahalanobis2;
    return d;
  }
  GateDecision d;
  d.status = GateStatus::kCandidate;
  d.reason = reason + "; candidate " + std::to_string(held) + " of " +
             std::to_string(options_.agreement_frames) + " needed";
  if (held >= options_.agreement_frames)
    d.reason +=
        Format(", agreeing for %.2f s of %.2f s needed", span, options_.agreement_min_seconds);
  d.map_from_odom = current_.map_from_odom;
  d.mahalanobis2 = mahalanobis2;
  d.agreeing = held;
  return d;
}

GateDecision CorrectionGate::Offer(const GateInput& input) {
  Travel(input);
  if (!has_correction_) {
    if (input.confidence >= options_.first_correction_confidence) {
      return Jump(MakeHypothesis(input),
                  Format("first correction: confidence %.3f >= first_correction_confidence %.3f",
                         input.confidence, options_.first_correction_confidence));
    }
    return Candidate(input, -1, "no correction yet");
  }
  const double d2 = Distance2(current_, input);
  if (d2 <= threshold_) {
    GateDecision d =
        Jump(MakeHypothesis(input),
             Format("inside the gate (squared Mahalanobis %.2f <= %.2f)", d2, threshold_));
    d.small_change = true;
    d.mahalanobis2 = d2;
    return d;
  }
  return Candidate(input, d2,
                   Format("outside the gate (squared Mahalanobis %.2f > %.2f)", d2, threshold_));
}

GateDecision CorrectionGate::Force(const GateInput& input) {
  Travel(input);
  GateDecision d = Jump(MakeHypothesis(input), "forced (~relocalise apply_correction)");
  return d;
}

Rigid3d BlendRigid(const Rigid3d& from, const Rigid3d& to, double fraction) {
  const double f = std::clamp(fraction, 0.0, 1.0);
  return Rigid3d(from.rotation.slerp(f, to.rotation),
                 from.translation + f * (to.translation - from.translation));
}

}  // namespace air_hloc
