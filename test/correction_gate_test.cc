#include "air_hloc/tracking/correction_gate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "air_hloc/geometry/pose_covariance.h"

namespace air_hloc {
namespace {

// A robot driving along x in a map whose odom frame is offset by `map_from_odom`.
struct Scenario {
  Rigid3d map_from_odom =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())),
              Eigen::Vector3d(5, -2, 0.1));
  Rigid3d OdomFromCamera(int i) const {
    return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.01 * i, Eigen::Vector3d::UnitZ())),
                   Eigen::Vector3d(0.25 * i, 0, 1.2));
  }
  GateInput Frame(int i, double confidence = 0.9) const {
    GateInput in;
    in.stamp = 0.25 * i;
    in.odom_from_camera = OdomFromCamera(i);
    in.map_from_camera = map_from_odom * in.odom_from_camera;
    in.covariance = Matrix6d::Identity() * 1e-6;
    in.covariance_valid = true;
    in.confidence = confidence;
    return in;
  }
};

Rigid3d Shifted(const Rigid3d& pose, const Eigen::Vector3d& by) {
  return Rigid3d(pose.rotation, pose.translation + by);
}

double Distance(const Rigid3d& a, const Rigid3d& b) { return PoseDifference(a, b).norm(); }

TEST(CorrectionGate, CheckRejectsBadOptions) {
  CorrectionGateOptions o;
  o.dof = 5;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = CorrectionGateOptions();
  o.agreement_frames = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = CorrectionGateOptions();
  o.gate_probability = 1;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = CorrectionGateOptions();
  o.min_position_sigma = 0;
  EXPECT_THROW(CorrectionGate gate(o), std::invalid_argument);
  EXPECT_NO_THROW(CorrectionGateOptions().Check());
}

TEST(CorrectionGate, ThresholdIsTheChiSquareQuantile) {
  CorrectionGateOptions o;
  o.gate_probability = 0.95;
  EXPECT_NEAR(o.Threshold(), 12.592, 1e-3);  // 6 DoF
  o.dof = 4;
  EXPECT_NEAR(o.Threshold(), 9.488, 1e-3);
}

TEST(CorrectionGate, ConfidentFirstPoseCorrectsAtOnce) {
  Scenario s;
  CorrectionGate gate{CorrectionGateOptions()};
  const GateDecision d = gate.Offer(s.Frame(0, 0.999));
  EXPECT_EQ(d.status, GateStatus::kAccepted);
  EXPECT_TRUE(gate.HasCorrection());
  EXPECT_LT(Distance(d.map_from_odom, s.map_from_odom), 1e-9);
}

TEST(CorrectionGate, FirstCorrectionNeedsAgreementBelowTheFloor) {
  Scenario s;
  CorrectionGate gate{CorrectionGateOptions()};
  const GateDecision first = gate.Offer(s.Frame(0));
  EXPECT_EQ(first.status, GateStatus::kCandidate);
  EXPECT_FALSE(gate.HasCorrection());
  EXPECT_EQ(first.agreeing, 1);
  const GateDecision second = gate.Offer(s.Frame(1));
  EXPECT_EQ(second.status, GateStatus::kAccepted);
  EXPECT_FALSE(second.small_change);
  EXPECT_LT(Distance(gate.map_from_odom(), s.map_from_odom), 1e-9);
}

TEST(CorrectionGate, TwoDisagreeingFirstPosesDoNotCorrect) {
  Scenario s;
  CorrectionGate gate{CorrectionGateOptions()};
  gate.Offer(s.Frame(0));
  GateInput wrong = s.Frame(1);
  wrong.map_from_camera = Shifted(wrong.map_from_camera, Eigen::Vector3d(3, 0, 0));
  const GateDecision d = gate.Offer(wrong);
  EXPECT_EQ(d.status, GateStatus::kCandidate);
  EXPECT_FALSE(gate.HasCorrection());
  EXPECT_EQ(d.agreeing, 1);  // the first one was dropped
}

TEST(CorrectionGate, OneWrongPoseDoesNotMoveTheCorrection) {
  Scenario s;
  CorrectionGate gate{CorrectionGateOptions()};
  gate.Offer(s.Frame(0, 0.999));
  for (int i = 1; i < 20; ++i) {
    GateInput in = s.Frame(i);
    const bool wrong = i % 4 == 0;
    if (wrong) in.map_from_camera = Shifted(in.map_from_camera, Eigen::Vector3d(0, 1.5, 0));
    const GateDecision d = gate.Offer(in);
    EXPECT_EQ(d.status, wrong ? GateStatus::kCandidate : GateStatus::kAccepted) << "frame " << i;
    EXPECT_LT(Distance(gate.map_from_odom(), s.map_from_odom), 1e-6) << "frame " << i;
  }
}

TEST(CorrectionGate, FollowsAVioJumpOnceTwoFramesAgree) {
  Scenario s;
  CorrectionGateOptions frames_alone;
  frames_alone.agreement_min_seconds = 0;
  CorrectionGate gate{frames_alone};
  gate.Offer(s.Frame(0, 0.999));
  gate.Offer(s.Frame(1));
  // The VIO jumps 2 m: the same map poses now come with odom shifted, i.e. a new correction.
  Scenario jumped = s;
  jumped.map_from_odom =
      s.map_from_odom * Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(2, 0, 0));
  const GateDecision a = gate.Offer(jumped.Frame(2));
  EXPECT_EQ(a.status, GateStatus::kCandidate);
  EXPECT_GT(a.mahalanobis2, gate.options().Threshold());
  EXPECT_LT(Distance(gate.map_from_odom(), s.map_from_odom), 1e-6);
  const GateDecision b = gate.Offer(jumped.Frame(3));
  EXPECT_EQ(b.status, GateStatus::kAccepted);
  EXPECT_FALSE(b.small_change);
  EXPECT_LT(Distance(gate.map_from_odom(), jumped.map_from_odom), 1e-6);
  // And the next one is inside the new gate.
  const GateDecision c = gate.Offer(jumped.Frame(4));
  EXPECT_EQ(c.status, GateStatus::kAccepted);
  EXPECT_TRUE(c.small_change);
}

TEST(CorrectionGate, AJumpAwayFromACorrectionNeedsTheAgreementToLast) {
  Scenario s;
  CorrectionGate gate{CorrectionGateOptions()};  // 2 frames over 0.5 s; frames 0.25 s apart
  gate.Offer(s.Frame(0, 0.999));
  gate.Offer(s.Frame(1));
  // Two consecutive views of a picture that hangs twice: the same wrong pose, agreeing with
  // each other, then a view of the place again. The correction never moves.
  for (int i = 2; i <= 3; ++i) {
    GateInput in = s.Frame(i);
    in.map_from_camera = Shifted(in.map_from_camera, Eigen::Vector3d(1.5, 1.0, 0));
    const GateDecision d = gate.Offer(in);
    EXPECT_EQ(d.status, GateStatus::kCandidate) << "frame " << i;
    EXPECT_LT(Distance(gate.map_from_odom(), s.map_from_odom), 1e-6) << "frame " << i;
    if (i == 3)
      EXPECT_NE(d.reason.find("agreeing for 0.25 s of 0.50 s"), std::string::npos) << d.reason;
  }
  EXPECT_EQ(gate.Offer(s.Frame(4)).status, GateStatus::kAccepted);
  EXPECT_LT(Distance(gate.map_from_odom(), s.map_from_odom), 1e-6);
  // A VIO jump that lasts is followed once the agreement spans 0.5 s: at the third frame.
  Scenario jumped = s;
  jumped.map_from_odom =
      s.map_from_odom * Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(2, 0, 0));
  EXPECT_EQ(gate.Offer(jumped.Frame(5)).status, GateStatus::kCandidate);
  EXPECT_EQ(gate.Offer(jumped.Frame(6)).status, GateStatus::kCandidate);
  const GateDecision followed = gate.Offer(jumped.Frame(7));
  EXPECT_EQ(followed.status, GateStatus::kAccepted) << followed.reason;
  EXPECT_FALSE(followed.small_change);
  EXPECT_LT(Distance(gate.map_from_odom(), jumped.map_from_odom), 1e-6);
  CorrectionGateOptions bad;
  bad.agreement_min_seconds = -1;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
}

TEST(CorrectionGate, DriftWidensTheGateWithDistance) {
  Scenario s;
  CorrectionGateOptions o;
  o.vio_drift_rate = 0.05;
  CorrectionGate near_gate(o), far_gate(o);
  near_gate.Offer(s.Frame(0, 0.999));
  far_gate.Offer(s.Frame(0, 0.999));
  // 0.5 m off after 1 m of travel is outside; after 40 m it is inside.
  GateInput near_in = s.Frame(4);
  near_in.map_from_camera = Shifted(near_in.map_from_camera, Eigen::Vector3d(0, 0.5, 0));
  EXPECT_EQ(near_gate.Offer(near_in).status, GateStatus::kCandidate);
  for (int i = 1; i < 160; i += 20) {
    GateInput unseen = s.Frame(i);  // travelling without localising: odometry only
    unseen.map_from_camera = Shifted(unseen.map_from_camera, Eigen::Vector3d(0, 2.0 * i, 0));
    far_gate.Offer(unseen);  // wrong and mutually inconsistent: never corrects
  }
  EXPECT_LT(Distance(far_gate.map_from_odom(), s.map_from_odom), 1e-6);
  GateInput far_in = s.Frame(160);
  far_in.map_from_camera = Shifted(far_in.map_from_camera, Eigen::Vector3d(0, 0.5, 0));
  EXPECT_EQ(far_gate.Offer(far_in).status, GateStatus::kAccepted);
}

TEST(CorrectionGate, PredictsTheCameraWithAnUncertaintyThatGrowsWithTravel) {
  Scenario s;
  CorrectionGateOptions o;
  o.vio_drift_rate = 0.05;
  CorrectionGate gate(o);
  Rigid3d predicted;
  Matrix6d covariance;
  EXPECT_FALSE(gate.Predict(s.OdomFromCamera(1), &predicted, &covariance)) << "no correction";
  gate.Offer(s.Frame(0, 0.999));
  ASSERT_TRUE(gate.Predict(s.OdomFromCamera(4), &predicted, &covariance));
  EXPECT_LT(Distance(predicted, s.map_from_odom * s.OdomFromCamera(4)), 1e-9);
  const double near_sigma = std::sqrt(covariance(3, 3));
  // 1 m from the correcting pose: its floored std (0.05 m), 0.05 m of drift per metre, and
  // the floored rotation (0.5 deg) over the 1 m lever arm.
  const double lever = 0.5 * M_PI / 180;
  EXPECT_NEAR(near_sigma, std::sqrt(0.05 * 0.05 + 0.05 * 0.05 + lever * lever), 0.002);
  ASSERT_TRUE(gate.Predict(s.OdomFromCamera(40), &predicted, &covariance));
  EXPECT_GT(std::sqrt(covariance(3, 3)), 0.49) << "10 m of travel: 0.5 m of drift";
  // Predicting moves nothing: the next offer sees the gate as it was.
  GateInput in = s.Frame(4);
  in.map_from_camera = Shifted(in.map_from_camera, Eigen::Vector3d(0, 0.5, 0));
  EXPECT_EQ(gate.Offer(in).status, GateStatus::kCandidate);
}

TEST(CorrectionGate, ForceJumpsWhateverTheGateSays) {
  Scenario s;
  CorrectionGate gate{CorrectionGateOptions()};
  gate.Offer(s.Frame(0, 0.999));
  GateInput in = s.Frame(1);
  in.map_from_camera = Shifted(in.map_from_camera, Eigen::Vector3d(4, 0, 0));
  const GateDecision d = gate.Force(in);
  EXPECT_EQ(d.status, GateStatus::kAccepted);
  EXPECT_NEAR((gate.map_from_odom().translation - s.map_from_odom.translation).norm(), 4, 1e-9);
}

TEST(CorrectionGate, FourDofKeepsTheVioRollAndPitch) {
  Scenario s;
  CorrectionGateOptions o;
  o.dof = 4;
  CorrectionGate gate(o);
  GateInput in = s.Frame(0, 0.999);
  // The localised pose is tilted against the VIO's by 3 deg of roll.
  in.map_from_camera.rotation =
      Eigen::Quaterniond(Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitX())) *
      in.map_from_camera.rotation;
  gate.Offer(in);
  const Rigid3d& c = gate.map_from_odom();
  const Eigen::Vector3d up = c.rotation * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(up.z(), 1.0, 1e-12);  // a pure yaw
  // The camera position is still the localised one.
  EXPECT_LT(((c * in.odom_from_camera).translation - in.map_from_camera.translation).norm(), 1e-9);
  const double yaw = Eigen::AngleAxisd(c.rotation).angle();
  EXPECT_NEAR(yaw, 0.3, 0.01);
  // The tilted pose is inside the 4-DoF gate (roll is not tested) ...
  GateInput next = s.Frame(1);
  next.map_from_camera.rotation =
      Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX())) *
      next.map_from_camera.rotation;
  EXPECT_EQ(gate.Offer(next).status, GateStatus::kAccepted);
  // ... but a 6-DoF gate sees the 6 deg roll change.
  CorrectionGate six{CorrectionGateOptions()};
  six.Offer(s.Frame(0, 0.999));
  EXPECT_EQ(six.Offer(next).status, GateStatus::kCandidate);
}

TEST(CorrectionGate, InvalidCovarianceFallsBackToTheFloor) {
  Scenario s;
  CorrectionGate gate{CorrectionGateOptions()};
  gate.Offer(s.Frame(0, 0.999));
  GateInput in = s.Frame(1);
  in.covariance = Matrix6d::Identity() * 1e6;  // huge but flagged invalid: not trusted
  in.covariance_valid = false;
  in.map_from_camera = Shifted(in.map_from_camera, Eigen::Vector3d(1, 0, 0));
  EXPECT_EQ(gate.Offer(in).status, GateStatus::kCandidate);
}

TEST(CorrectionGate, ResetForgetsTheCorrection) {
  Scenario s;
  CorrectionGate gate{CorrectionGateOptions()};
  gate.Offer(s.Frame(0, 0.999));
  gate.Reset();
  EXPECT_FALSE(gate.HasCorrection());
  EXPECT_EQ(gate.Offer(s.Frame(1)).status, GateStatus::kCandidate);
}

TEST(BlendRigid, InterpolatesAndClamps) {
  const Rigid3d a;
  const Rigid3d b(Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ())),
                  Eigen::Vector3d(2, 0, 0));
  const Rigid3d half = BlendRigid(a, b, 0.5);
  EXPECT_NEAR(half.translation.x(), 1, 1e-12);
  EXPECT_NEAR(Eigen::AngleAxisd(half.rotation).angle(), 0.2, 1e-9);
  EXPECT_LT(Distance(BlendRigid(a, b, 3), b), 1e-12);
  EXPECT_LT(Distance(BlendRigid(a, b, -1), a), 1e-12);
}

}  // namespace
}  // namespace air_hloc
