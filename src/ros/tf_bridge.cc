#include "air_hloc/ros/tf_bridge.h"

#include <geometry_msgs/TransformStamped.h>
#include <tf2/exceptions.h>

#include <cstdio>

#include "air_hloc/ros/msg_conversion.h"
#include "air_hloc/ros/time_util.h"

namespace air_hloc {

Rigid3d MapFromOdom(const Rigid3d& map_from_camera, const Rigid3d& odom_from_camera) {
  return map_from_camera * odom_from_camera.Inverse();
}

ros::Time NextCorrectionStamp(const ros::Time& now, const ros::Duration& tolerance,
                              const ros::Time& previous) {
  // Saturating: now + tolerance near the end of ros::Time's range must not throw in a timer.
  const ros::Time candidate = AddSeconds(now, tolerance.toSec());
  if (previous.isZero() || candidate > previous) return candidate;
  // A clock that jumped back by more than a second is a restarted bag, not jitter: start
  // again from the new time instead of stamping into the old future.
  if (SecondsBetween(previous, candidate) > 1.0) return candidate;
  return AddSeconds(previous, 1e-6);
}

TfBridge::TfBridge(ros::NodeHandle nh, const TfBridgeOptions& options, tf2_ros::Buffer* buffer)
    : options_(options), buffer_(buffer), gate_(options.gate) {
  if (options_.publish_tf && options_.republish_rate > 0) {
    timer_ = nh.createTimer(ros::Duration(1.0 / options_.republish_rate), &TfBridge::OnTimer, this);
  }
}

bool LookupRigid(const tf2_ros::Buffer& buffer, const std::string& target,
                 const std::string& source, const ros::Time& stamp, const ros::Duration& timeout,
                 Rigid3d* target_from_source, std::string* error) {
  if (source.empty()) {
    if (error)
      *error = "no source frame (empty frame_id), so " + target + "->? cannot be looked up";
    return false;
  }
  // Polls against the wall clock instead of passing the timeout to tf2: tf2 measures it in
  // ROS time, which stands still when a replayed bag is paused or has ended.
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(timeout.toSec());
  while (true) {
    try {
      const geometry_msgs::TransformStamped t = buffer.lookupTransform(target, source, stamp);
      *target_from_source = FromTransformMsg(t.transform);
      return true;
    } catch (const tf2::TransformException& e) {
      if (ros::WallTime::now() >= deadline || !ros::ok()) {
        if (error) {
          char when[64];
          snprintf(when, sizeof(when), "%.3f within %.3f s", stamp.toSec(), timeout.toSec());
          *error = "no tf " + target + "->" + source + " at t=" + when + ": " + e.what();
        }
        return false;
      }
    }
    ros::WallDuration(0.005).sleep();
  }
}

bool TfBridge::LookupOdomFromCamera(const std::string& camera_frame, const ros::Time& stamp,
                                    Rigid3d* odom_from_camera, std::string* error) const {
  return LookupRigid(*buffer_, options_.odom_frame, camera_frame, stamp,
                     ros::Duration(options_.tf_timeout), odom_from_camera, error);
}

bool TfBridge::PredictCamera(const std::string& camera_frame, const ros::Time& stamp,
                             Rigid3d* map_from_camera, Matrix6d* covariance) const {
  Rigid3d odom_from_camera;
  if (!LookupOdomFromCamera(camera_frame, stamp, &odom_from_camera, nullptr)) return false;
  MutexLock lock(&mutex_);
  return gate_.Predict(odom_from_camera, map_from_camera, covariance);
}

CorrectionVerdict TfBridge::Gate(const GateInput& pose, const std::string& camera_frame,
                                 const ros::Time& stamp, uint64_t timeline, bool force) {
  CorrectionVerdict verdict;
  GateInput input = pose;
  std::string error;
  if (!LookupOdomFromCamera(camera_frame, stamp, &input.odom_from_camera, &error)) {
    verdict.reason = "no VIO pose to gate against: " + error;
    verdict.no_vio = true;
    return verdict;
  }
  MutexLock lock(&mutex_);
  // Checked under the lock that Reset takes: a pose from before a clock jump back must
  // neither move the new timeline's correction nor feed its gate.
  if (timeline != timeline_) {
    verdict.reason =
        "the clock jumped back (or ~reset was called) since the image was taken; pose not used "
        "for map->odom";
    return verdict;
  }
  const GateDecision d = force ? gate_.Force(input) : gate_.Offer(input);
  verdict.reason = d.reason;
  verdict.mahalanobis2 = d.mahalanobis2;
  if (d.status == GateStatus::kCandidate) {
    verdict.status = CorrectionVerdict::kCandidate;
    return verdict;
  }
  verdict.status = CorrectionVerdict::kAccepted;
  verdict.corrected = true;
  const ros::Time now = ros::Time::now();
  if (d.small_change && has_correction_ && options_.blend_time > 0 && !now.isZero()) {
    blend_from_ = BlendedCorrection(now);
    blend_start_ = now;
    blend_duration_ = options_.blend_time;
  } else {
    blend_duration_ = 0;
  }
  map_from_odom_ = d.map_from_odom;
  has_correction_ = true;
  Broadcast();
  return verdict;
}

uint64_t TfBridge::Timeline() const {
  MutexLock lock(&mutex_);
  return timeline_;
}

void TfBridge::Reset() {
  MutexLock lock(&mutex_);
  has_correction_ = false;
  gate_.Reset();
  blend_duration_ = 0;
  last_stamp_ = ros::Time();
  ++timeline_;
}

Rigid3d TfBridge::BlendedCorrection(const ros::Time& now) const {
  if (blend_duration_ <= 0) return map_from_odom_;
  return BlendRigid(blend_from_, map_from_odom_,
                    SecondsBetween(now, blend_start_) / blend_duration_);
}

bool TfBridge::HasCorrection() const {
  MutexLock lock(&mutex_);
  return has_correction_;
}

void TfBridge::Broadcast() {
  if (!options_.publish_tf || !has_correction_) return;
  const ros::Time now = ros::Time::now();
  if (now.isZero()) return;  // simulated time before the first /clock
  geometry_msgs::TransformStamped t;
  t.header.stamp =
      NextCorrectionStamp(now, ros::Duration(options_.transform_tolerance), last_stamp_);
  t.header.frame_id = options_.map_frame;
  t.child_frame_id = options_.odom_frame;
  t.transform = ToTransformMsg(BlendedCorrection(now));
  last_stamp_ = t.header.stamp;
  broadcaster_.sendTransform(t);
}

void TfBridge::OnTimer(const ros::TimerEvent&) {
  MutexLock lock(&mutex_);
  Broadcast();
}

}  // namespace air_hloc
