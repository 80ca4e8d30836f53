// The air_hloc node: images in, ~pose, ~result and the map->odom correction out, plus the
// ~relocalise service. Scheduling only: the image callback stores the newest frame and
// returns; one worker thread localises whatever frame is newest when it gets free, so
// frames that arrive faster than they are processed are dropped, never queued.
#pragma once

#include <diagnostic_updater/diagnostic_updater.h>
#include <image_transport/image_transport.h>
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <thread>

#include "air_hloc/Relocalise.h"
#include "air_hloc/localiser.h"
#include "air_hloc/map/map.h"
#include "air_hloc/ros/node_options.h"
#include "air_hloc/ros/tf_bridge.h"
#include "air_hloc/util/mutex.h"

namespace air_hloc {

class LocaliserNode {
 public:
  // nh: topics in (image, camera_info, remapped by the launch file); private_nh: ~pose,
  // ~result, ~relocalise. Throws std::invalid_argument if the localiser rejects the
  // options or the map.
  LocaliserNode(ros::NodeHandle nh, ros::NodeHandle private_nh, const NodeOptions& options,
                std::shared_ptr<const Map> map);
  ~LocaliserNode();

  LocaliserNode(const LocaliserNode&) = delete;
  LocaliserNode& operator=(const LocaliserNode&) = delete;

 private:
  // A frame that passed the input checks.
  struct Frame {
    sensor_msgs::ImageConstPtr image;
    Camera camera;
    uint64_t sequence = 0;  // counts accepted frames, for the service's "next frame"
    uint64_t timeline = 0;  // TfBridge::Timeline() when accepted
  };

  // Outcome of one attempt, for publishing and diagnostics.
  struct Attempt {
    LocaliseResult result;  // result.status: bad input, skipped, not localised or localised
    double runtime_ms = 0;
  };

  enum class Rejection { kNone, kNoCamera, kEncoding, kSize };

  void ImageCallback(const sensor_msgs::ImageConstPtr& image);
  // Checks an image against the current camera and max_rate and makes it the pending frame.
  Rejection Offer(sensor_msgs::ImageConstPtr image, std::string* why) REQUIRES(mutex_);
  void LogRejection(Rejection rejection, const std::string& why) const;
  void CameraInfoCallback(const sensor_msgs::CameraInfoConstPtr& info);
  void WorkerLoop();
  void Process(const Frame& frame);
  // Localises one image; k > 0 overrides the configured k. allow_skip: the live path.
  Attempt Run(const cv::Mat& image, const Camera& camera, const std::string& camera_frame,
              const ros::Time& stamp, int k, bool allow_skip) const;
  bool VioHealthy(const std::string& camera_frame, const ros::Time& stamp) const;
  // Gates a localised pose against the correction (force: ~relocalise apply_correction),
  // publishes it on ~pose when accepted and ~result always. Returns the gate's verdict.
  // timeline: TfBridge::Timeline() when the image was accepted.
  CorrectionVerdict Publish(const Attempt& attempt, const std_msgs::Header& image_header,
                            uint64_t timeline, bool force);
  CorrectionVerdict GateResult(const Attempt& attempt, const std_msgs::Header& image_header,
                               uint64_t timeline, bool force);
  // ~pose: map_from_base_frame (or map_from_camera with an empty base_frame). False when
  // base_from_camera is not in tf at the stamp.
  bool PublishPose(const LocaliseResult& result, const std_msgs::Header& header,
                   const std::string& camera_frame, std::string* error);
  bool RelocaliseService(air_hloc::Relocalise::Request& request,
                         air_hloc::Relocalise::Response& response);
  void ResetForTimeJump(const ros::Time& from, const ros::Time& to);
  void Diagnose(diagnostic_updater::DiagnosticStatusWrapper& status);
  void OnDiagnosticsTimer(const ros::TimerEvent& event);

  NodeOptions options_;
  std::shared_ptr<const Map> map_;
  std::unique_ptr<Localiser> localiser_;

  ros::NodeHandle nh_;
  ros::NodeHandle private_nh_;
  // The service waits for frames, so it runs on its own queue and thread and never holds
  // up the image callbacks.
  ros::CallbackQueue service_queue_;
  std::unique_ptr<ros::AsyncSpinner> service_spinner_;

  tf2_ros::Buffer tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  std::unique_ptr<TfBridge> tf_bridge_;

  image_transport::ImageTransport image_transport_;
  image_transport::Subscriber image_sub_;
  ros::Subscriber camera_info_sub_;
  ros::Publisher pose_pub_;
  ros::Publisher result_pub_;
  ros::ServiceServer relocalise_srv_;
  diagnostic_updater::Updater diagnostics_;
  ros::Timer diagnostics_timer_;

  mutable Mutex mutex_;
  std::condition_variable_any frame_cv_;
  // Input state.
  bool stop_ GUARDED_BY(mutex_) = false;
  bool have_camera_ GUARDED_BY(mutex_) = false;
  Camera camera_ GUARDED_BY(mutex_);
  std::string camera_error_ GUARDED_BY(mutex_);  // why the last camera_info was rejected
  std::unique_ptr<Frame> pending_ GUARDED_BY(mutex_);
  // The newest image before any camera_info.
  sensor_msgs::ImageConstPtr awaiting_camera_ GUARDED_BY(mutex_);
  // The newest accepted frame, for the service.
  std::shared_ptr<const Frame> latest_ GUARDED_BY(mutex_);
  uint64_t frame_sequence_ GUARDED_BY(mutex_) = 0;
  ros::Time last_stamp_ GUARDED_BY(mutex_);           // newest image stamp seen
  ros::Time last_accepted_stamp_ GUARDED_BY(mutex_);  // for max_rate

  // Statistics for diagnostics.
  struct Stats {
    std::deque<ros::Time> arrivals;  // last few seconds of image arrivals (ROS time)
    uint64_t received = 0;
    uint64_t rejected = 0;
    uint64_t dropped = 0;    // superseded before the worker got to them
    uint64_t throttled = 0;  // by max_rate
    uint64_t processed = 0;
    uint64_t localised = 0;
    uint64_t skipped = 0;
    double last_delay_ms = 0;
    double last_runtime_ms = 0;
    int last_inliers = 0;
    std::deque<int> recent_k_star;
    ros::Time last_success;  // image stamp of the last success
    std::string last_input_error;
    std::string last_tf_error;  // empty after a successful correction
  } stats_ GUARDED_BY(mutex_);

  std::thread worker_;
};

}  // namespace air_hloc
