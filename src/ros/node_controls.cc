// LocaliserNode's operator controls, as amcl and isaac_ros_visual_slam offer them:
// initialpose (rviz's 2D Pose Estimate), ~reset, ~set_enabled, ~load_map, and the latched
// map display for rviz. Scheduling and conversion only, like the rest of the node.
#include <cmath>
#include <cstdio>
#include <exception>
#include <utility>

#include "air_hloc/ros/map_display.h"
#include "air_hloc/ros/msg_conversion.h"
#include "air_hloc/ros/node.h"
#include "air_hloc/util/timer.h"

namespace air_hloc {
namespace {

bool FinitePose(const geometry_msgs::Pose& pose) {
  const geometry_msgs::Point& p = pose.position;
  const geometry_msgs::Quaternion& q = pose.orientation;
  const double q_norm = std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
  return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z) && std::isfinite(q_norm) &&
         q_norm > 1e-6;
}

// Why an operator's initialpose cannot be used, or empty.
std::string InitialPoseProblem(const geometry_msgs::PoseWithCovarianceStamped& pose,
                               const std::string& map_frame, const std::string& base_frame) {
  std::string frame = pose.header.frame_id;
  if (!frame.empty() && frame[0] == '/') frame = frame.substr(1);
  if (!frame.empty() && frame != map_frame) {
    return "it is in frame '" + frame + "', it must be in the map frame '" + map_frame + "'";
  }
  if (!FinitePose(pose.pose.pose)) return "not a finite pose with a non-zero quaternion";
  if (base_frame.empty()) return "it is a pose of ~base_frame, which is empty";
  return "";
}

}  // namespace

void LocaliserNode::AdvertiseControls() {
  ros::NodeHandle load_map_nh(private_nh_);
  load_map_nh.setCallbackQueue(&load_map_queue_);
  load_map_srv_ = load_map_nh.advertiseService("load_map", &LocaliserNode::LoadMapService, this);
  load_map_spinner_ = std::make_unique<ros::AsyncSpinner>(1, &load_map_queue_);
  load_map_spinner_->start();
  // Quick controls: on the node's own callback threads.
  reset_srv_ = private_nh_.advertiseService("reset", &LocaliserNode::ResetService, this);
  set_enabled_srv_ =
      private_nh_.advertiseService("set_enabled", &LocaliserNode::SetEnabledService, this);
}

void LocaliserNode::InitialPoseCallback(
    const geometry_msgs::PoseWithCovarianceStampedConstPtr& pose) {
  const std::string problem = InitialPoseProblem(*pose, options_.tf.map_frame, options_.base_frame);
  if (!problem.empty()) {
    ROS_WARN("ignoring initialpose: %s", problem.c_str());
    return;
  }
  // The operator's pose of the base frame goes through the gate as a forced pose, so that
  // the next localised poses are gated against it: map_from_odom = map_from_base *
  // inverse(odom_from_base). Its covariance (rviz: 0.5 m, 15 deg) is the anchor's; the gate
  // floors the zero entries (z, roll, pitch).
  GateInput seed;
  seed.stamp = pose->header.stamp.toSec();
  seed.map_from_camera = FromPoseMsg(pose->pose.pose);  // map_from_base here
  seed.covariance = CovarianceFromRos(pose->pose.covariance);
  seed.covariance_valid =
      seed.covariance.allFinite() && (seed.covariance.diagonal().array() >= 0).all();
  seed.confidence = 1;
  // A zero stamp looks up the latest odom -> base.
  const CorrectionVerdict verdict =
      tf_bridge_->Gate(seed, options_.base_frame, pose->header.stamp, tf_bridge_->Timeline(), true);
  if (!verdict.corrected) {
    ROS_WARN("initialpose not applied: %s", verdict.reason.c_str());
    return;
  }
  {
    MutexLock lock(&mutex_);
    stats_.last_seed = pose->header.stamp.isZero() ? ros::Time::now() : pose->header.stamp;
    stats_.failure_streak = 0;
  }
  const Eigen::Vector3d& t = seed.map_from_camera.translation;
  ROS_INFO("initialpose: %s seeded at (%.2f, %.2f, %.2f) in %s", options_.base_frame.c_str(), t.x(),
           t.y(), t.z(), options_.tf.map_frame.c_str());
}

bool LocaliserNode::ResetService(std_srvs::Trigger::Request&,
                                 std_srvs::Trigger::Response& response) {
  const bool had = tf_bridge_->HasCorrection();
  {
    // Under mutex_, as for a clock jump: a frame accepted before this carries the old
    // timeline, so its pose cannot bring the dropped correction back.
    MutexLock lock(&mutex_);
    tf_bridge_->Reset();
    // The VIO counts as healthy only after a new correction (skip_hard_queries).
    stats_.last_success = ros::Time();
    stats_.last_seed = ros::Time();
  }
  response.success = true;
  response.message = had ? "map->odom correction dropped" : "there was no correction to drop";
  ROS_INFO("~reset: %s", response.message.c_str());
  return true;
}

bool LocaliserNode::SetEnabledService(std_srvs::SetBool::Request& request,
                                      std_srvs::SetBool::Response& response) {
  bool was = false;
  {
    MutexLock lock(&mutex_);
    was = enabled_;
    enabled_ = request.data;
    if (!request.data) {
      // A frame waiting for the worker belongs to the time before the pause, and the one in
      // hand is finished before the answer: after it, no ~result until resumed.
      pending_.reset();
      while (processing_ && !stop_) frame_cv_.wait(mutex_);
    }
  }
  response.success = true;
  response.message = std::string(request.data ? "localisation enabled" : "localisation paused") +
                     (was == request.data ? " (unchanged)" : "") +
                     (tf_bridge_->HasCorrection() ? "; the correction keeps being published" : "");
  ROS_INFO("~set_enabled: %s", response.message.c_str());
  return true;
}

bool LocaliserNode::SwapMap(const std::string& path, std::string* message) {
  Timer timer;
  const std::string keeping = "; keeping the map " + CurrentMap()->path;
  if (path.empty()) {
    *message = "no path given" + keeping;
    return false;
  }
  auto loaded = std::make_shared<LoadedMap>();
  loaded->path = path;
  std::string warning, error;
  if (!LoadNodeMap(path, options_, &loaded->map, &warning, &error)) {
    *message = error + keeping;
    return false;
  }
  try {
    loaded->localiser = std::make_unique<Localiser>(*loaded->map, options_.localiser);
  } catch (const std::exception& e) {
    *message = "the localiser rejects the map " + path + ": " + e.what() + keeping;
    return false;
  }
  std::shared_ptr<const LoadedMap> old;
  {
    MutexLock lock(&map_mutex_);
    old = std::move(loaded_);
    loaded_ = loaded;
  }
  PublishMapDisplay(*loaded->map);
  char ms[32];
  snprintf(ms, sizeof(ms), "%.0f", timer.ElapsedMs());
  *message = "loaded " + path + " (" + std::to_string(loaded->map->NumImages()) + " images, " +
             std::to_string(loaded->map->points3d.size()) + " points) in " + ms +
             " ms, replacing " + old->path + "; the map->odom correction is kept (~reset drops it)";
  if (!warning.empty()) *message += "; warning: " + warning;
  return true;  // `old` goes here unless a localisation still holds it
}

bool LocaliserNode::LoadMapService(air_hloc::LoadMap::Request& request,
                                   air_hloc::LoadMap::Response& response) {
  // On its own thread: the old map keeps serving until the new one is ready.
  response.success = SwapMap(request.path, &response.message);
  if (response.success) {
    ROS_INFO("~load_map: %s", response.message.c_str());
  } else {
    ROS_WARN("~load_map: %s", response.message.c_str());
  }
  return true;  // the call itself worked; success says whether the map changed
}

void LocaliserNode::PublishMapDisplay(const Map& map) {
  if (map_points_pub_) {
    map_points_pub_.publish(MapPointsToCloud(map, options_.map_points_max, options_.tf.map_frame));
  }
  if (map_cameras_pub_) {
    map_cameras_pub_.publish(
        MapCamerasToMarkers(map, options_.map_camera_scale, options_.tf.map_frame));
  }
}

}  // namespace air_hloc
