// Gating of map->odom corrections (no ROS): decides, for every localised frame, whether its
// pose may move the correction that maps the VIO's odom frame into the map.
//
// Once a correction exists, the camera pose it predicts (correction * odom_from_camera) is
// compared with the localised one by a Mahalanobis test on the combined covariance: the new
// pose's, the pose's that set the correction (moved to the new place), and the VIO's drift
// over the distance travelled since. Inside the gate the pose is accepted and the correction
// follows it. Outside, the pose is held as a candidate; the correction jumps only when
// `agreement_frames` consecutive candidates agree with one another over at least
// `agreement_min_seconds` (or on Force), so that one wrong pose, or a moment's view of a
// repeated picture, never teleports the robot while a real VIO jump is still followed.
// The first correction needs the same agreement, or a confidence of at least
// `first_correction_confidence`.
#pragma once

#include <string>
#include <vector>

#include "air_hloc/geometry/rigid3.h"
#include "air_hloc/pose/refine.h"

namespace air_hloc {

struct CorrectionGateOptions {
  // 6: the correction is a full rigid transform. 4: only x, y, z and yaw (about the map's z
  // axis) change and the VIO's gravity-aligned roll and pitch are kept, as in VINS-Fusion's
  // 4-DoF loop closure; needs a gravity-aligned (z up) map and odom frame.
  int dof = 6;
  // Probability mass of the Mahalanobis gate (chi-square with dof degrees of freedom).
  double gate_probability = 0.999;
  // Consecutive, mutually consistent candidates that make the correction jump.
  int agreement_frames = 2;
  // Away from an existing correction, the agreeing candidates must also span this much
  // image time (s), first to last. Frames alone mean little at a high camera rate, and two
  // consecutive views of a picture that hangs twice agree with each other on the same wrong
  // pose; a disagreement that lasts is a VIO jump or a kidnapped robot.
  double agreement_min_seconds = 0.5;
  // A first correction is taken from one pose this confident (pose_confidence.h); below it
  // the first correction needs agreement_frames agreeing poses. Above 1: always agreement.
  // High, because out-of-map frames of a place hung with the same pictures reach 0.98
  // (the foreign scene of test/foreign.test).
  double first_correction_confidence = 0.995;
  // VIO drift since the last accepted correction, as standard deviations per metre
  // travelled (odom frame): position (m/m) and rotation (rad/m).
  double vio_drift_rate = 0.02;
  double vio_rotation_drift_rate = 0.002;
  // Floor under every pose's standard deviations in the gate: the map itself is only this
  // accurate, and a pose's covariance from reprojection residuals alone is too small.
  double min_position_sigma = 0.05;     // m
  double min_rotation_sigma_deg = 0.5;  // deg

  // Throws std::invalid_argument naming the option.
  void Check() const;
  // The gate's threshold on the squared Mahalanobis distance.
  double Threshold() const;
};

struct GateInput {
  double stamp = 0;  // s, the image's
  Rigid3d map_from_camera;
  Matrix6d covariance = Matrix6d::Zero();  // map_from_camera's, refine.h convention
  bool covariance_valid = false;           // false: the floor alone
  double confidence = 0;
  Rigid3d odom_from_camera;  // the VIO at the image stamp
};

enum class GateStatus { kAccepted, kCandidate };
const char* GateStatusName(GateStatus status);

struct GateDecision {
  GateStatus status = GateStatus::kCandidate;
  std::string reason;
  // The correction after this frame (unchanged for a candidate).
  Rigid3d map_from_odom;
  // Accepted inside the gate: a small change, which may be blended in. False for a jump
  // (first correction, agreement, Force).
  bool small_change = false;
  double mahalanobis2 = -1;  // against the correction (-1: none yet)
  int agreeing = 0;          // candidates held after this frame
};

class CorrectionGate {
 public:
  explicit CorrectionGate(const CorrectionGateOptions& options);

  // One localised frame; call in stamp order.
  GateDecision Offer(const GateInput& input);
  // Takes the pose as the correction whatever the gate says (~relocalise apply_correction).
  GateDecision Force(const GateInput& input);
  // Forgets the correction, candidates and travelled distance (a restarted timeline).
  void Reset();

  bool HasCorrection() const { return has_correction_; }
  const Rigid3d& map_from_odom() const { return current_.map_from_odom; }
  // The camera pose that the correction and the VIO predict for odom_from_camera, with its
  // covariance (refine.h's convention): the correcting pose's, moved to the predicted
  // position, plus the VIO drift over the distance travelled since. False without a
  // correction.
  bool Predict(const Rigid3d& odom_from_camera, Rigid3d* map_from_camera,
               Matrix6d* covariance) const;
  // The correction a pose would give on its own, restricted to the options' dof.
  Rigid3d CorrectionFrom(const Rigid3d& map_from_camera, const Rigid3d& odom_from_camera) const;
  const CorrectionGateOptions& options() const { return options_; }

 private:
  // A correction with what is known about it: the pose that made it.
  struct Hypothesis {
    Rigid3d map_from_odom;
    Eigen::Vector3d anchor_position = Eigen::Vector3d::Zero();  // camera centre in the map
    Matrix6d anchor_covariance = Matrix6d::Zero();              // floored
    double odometer = 0;                                        // m travelled at the anchor
    double stamp = 0;                                           // s, the anchoring image's
  };

  Hypothesis MakeHypothesis(const GateInput& input) const;
  // What the hypothesis knows of a pose it predicts, with the odometer at that pose.
  Matrix6d PredictionCovariance(const Hypothesis& hypothesis, const Rigid3d& predicted,
                                double odometer) const;
  // Squared Mahalanobis distance of the input's pose from the one hypothesis predicts.
  double Distance2(const Hypothesis& hypothesis, const GateInput& input) const;
  Matrix6d Floored(const Matrix6d& covariance, bool valid) const;
  GateDecision Candidate(const GateInput& input, double mahalanobis2, const std::string& why);
  GateDecision Jump(const Hypothesis& hypothesis, const std::string& why);
  void Travel(const GateInput& input);

  CorrectionGateOptions options_;
  double threshold_;
  bool has_correction_ = false;
  Hypothesis current_;
  std::vector<Hypothesis> candidates_;
  bool has_odom_ = false;
  Eigen::Vector3d last_odom_position_ = Eigen::Vector3d::Zero();
  double odometer_ = 0;
};

}  // namespace air_hloc

namespace air_hloc {
// from -> to at fraction (clamped to [0, 1]): slerp of the rotation, lerp of the
// translation. For blending a small accepted change in over time.
Rigid3d BlendRigid(const Rigid3d& from, const Rigid3d& to, double fraction);
}  // namespace air_hloc
