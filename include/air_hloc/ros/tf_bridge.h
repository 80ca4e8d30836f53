// The tf side of the node: turns a map_from_camera pose into the map->odom correction a VIO
// stack expects (REP-105), broadcasts it future-dated, and keeps republishing it.
#pragma once

#include <ros/ros.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_broadcaster.h>

#include <cstdint>
#include <string>

#include "air_hloc/geometry/rigid3.h"
#include "air_hloc/tracking/correction_gate.h"
#include "air_hloc/util/mutex.h"

namespace air_hloc {

// map_from_odom = map_from_camera * inverse(odom_from_camera): the odom frame's pose in the
// map such that the VIO's camera pose, seen through the map, is the localised one.
Rigid3d MapFromOdom(const Rigid3d& map_from_camera, const Rigid3d& odom_from_camera);

// The future-dated stamp for a broadcast at `now`: now + tolerance, but strictly after the
// previous one (tf2 drops repeated stamps and out-of-order samples confuse interpolation).
ros::Time NextCorrectionStamp(const ros::Time& now, const ros::Duration& tolerance,
                              const ros::Time& previous);

// target_from_source from a tf2 buffer (lookupTransform(target, source, stamp)); false with
// a message naming the frames and the stamp. Waits up to timeout (wall clock) for the data.
bool LookupRigid(const tf2_ros::Buffer& buffer, const std::string& target,
                 const std::string& source, const ros::Time& stamp, const ros::Duration& timeout,
                 Rigid3d* target_from_source, std::string* error);

struct TfBridgeOptions {
  std::string map_frame = "map";
  std::string odom_frame = "odom";
  bool publish_tf = true;
  // Broadcasts are stamped this far in the future so that lookups at "now" succeed between
  // republications (as amcl does).
  double transform_tolerance = 0.1;  // s
  // How long to wait for odom->camera at the image stamp.
  double tf_timeout = 0.1;  // s
  // Republication rate of the last correction; 0 disables the timer.
  double republish_rate = 20.0;  // Hz
  CorrectionGateOptions gate;
  double blend_time = 0.0;  // s, small accepted changes are blended in over this
};

// What the gate made of one localised pose, for ~result.
struct CorrectionVerdict {
  enum Status { kRejected, kCandidate, kAccepted };
  Status status = kRejected;
  std::string reason;
  bool corrected = false;    // map->odom now follows this pose
  bool no_vio = false;       // odom->camera was not in tf at the stamp
  double mahalanobis2 = -1;  // against the previous correction (-1: not tested)
};

class TfBridge {
 public:
  // buffer must outlive the bridge (the node owns it, with its listener).
  TfBridge(ros::NodeHandle nh, const TfBridgeOptions& options, tf2_ros::Buffer* buffer);

  // odom_from_camera at the stamp; false with a message naming frames and stamp.
  bool LookupOdomFromCamera(const std::string& camera_frame, const ros::Time& stamp,
                            Rigid3d* odom_from_camera, std::string* error) const;
  // The camera pose that the gate's correction and the VIO predict at the stamp, with its
  // covariance (CorrectionGate::Predict). False without a correction or odom->camera.
  bool PredictCamera(const std::string& camera_frame, const ros::Time& stamp,
                     Rigid3d* map_from_camera, Matrix6d* covariance) const;
  // Gates a localised pose (CorrectionGate) against the correction and the VIO at its
  // stamp; an accepted pose moves the correction (blended when it is a small change). With
  // force, the pose is taken whatever the gate says. No odom->camera: rejected. timeline:
  // Timeline() when the image was accepted; after a Reset since, rejected. camera_frame
  // may be any frame the pose is of: the node's initialpose gates base_frame's pose.
  CorrectionVerdict Gate(const GateInput& pose, const std::string& camera_frame,
                         const ros::Time& stamp, uint64_t timeline, bool force);
  // Forgets the correction, the gate's state and the last stamp, and starts a new timeline
  // (the clock jumped back: a looping bag, a restarted camera; or ~reset).
  void Reset();
  // Counts the resets.
  uint64_t Timeline() const;
  bool HasCorrection() const;
  const TfBridgeOptions& options() const { return options_; }

 private:
  void Broadcast() REQUIRES(mutex_);
  // The correction to broadcast at `now`: the blend towards map_from_odom_ while one runs.
  Rigid3d BlendedCorrection(const ros::Time& now) const REQUIRES(mutex_);
  void OnTimer(const ros::TimerEvent& event);

  TfBridgeOptions options_;
  tf2_ros::Buffer* buffer_;
  tf2_ros::TransformBroadcaster broadcaster_;
  ros::Timer timer_;
  mutable Mutex mutex_;
  bool has_correction_ GUARDED_BY(mutex_) = false;
  Rigid3d map_from_odom_ GUARDED_BY(mutex_);
  CorrectionGate gate_ GUARDED_BY(mutex_);
  Rigid3d blend_from_ GUARDED_BY(mutex_);  // the correction a blend starts from
  ros::Time blend_start_ GUARDED_BY(mutex_);
  double blend_duration_ GUARDED_BY(mutex_) = 0;  // s; 0: no blend running
  ros::Time last_stamp_ GUARDED_BY(mutex_);
  uint64_t timeline_ GUARDED_BY(mutex_) = 0;
};

}  // namespace air_hloc
