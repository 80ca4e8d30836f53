// The air_hloc node: images in, ~pose, ~result and the map->odom correction out, plus the
// ~relocalise service. Scheduling only: the image callback stores the newest frame and
// returns; one worker thread localises whatever frame is newest when it gets free, so
// frames that arrive faster than they are processed are dropped, never queued. The same
// class runs in the standalone node (node_main.cc) and in the nodelet (nodelet.cc); its
// start-up is node_start.cc, its operator controls node_controls.cc.
#pragma once

#include <diagnostic_updater/diagnostic_updater.h>
#include <geometry_msgs/PoseWithCovarianceStamped.h>
#include <image_transport/image_transport.h>
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <std_srvs/SetBool.h>
#include <std_srvs/Trigger.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "air_hloc/LoadMap.h"
#include "air_hloc/Relocalise.h"
#include "air_hloc/localiser.h"
#include "air_hloc/map/map.h"
#include "air_hloc/ros/node_options.h"
#include "air_hloc/ros/tf_bridge.h"
#include "air_hloc/util/mutex.h"

namespace air_hloc {

// Reads and validates a map file as the options ask (memory-mapped or copied, checksum or
// not). Never throws (a huge corrupt size field gives std::bad_alloc inside); false with a
// message naming the file. *warning: why a mapped map is not protected against an
// in-place overwrite, or empty.
bool LoadNodeMap(const std::string& path, const NodeOptions& options,
                 std::shared_ptr<const Map>* map, std::string* warning, std::string* error);

class LocaliserNode {
 public:
  // nh: topics in (image, camera_info, initialpose, remapped by the launch file);
  // private_nh: ~pose, ~result, the services and the map display. Throws
  // std::invalid_argument if the localiser rejects the options or the map, or
  // ~image_transport names a transport without a plugin (other than "compressed").
  LocaliserNode(ros::NodeHandle nh, ros::NodeHandle private_nh, const NodeOptions& options,
                std::shared_ptr<const Map> map);
  ~LocaliserNode();

  // What the standalone node and the nodelet both do: reads the options from private_nh,
  // loads their map and starts. Null with one line in *error on any start-up problem.
  static std::unique_ptr<LocaliserNode> Start(ros::NodeHandle nh, ros::NodeHandle private_nh,
                                              std::string* error);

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

  // A map and the localiser over it. Swapped whole by ~load_map; whoever is localising
  // holds its shared_ptr, so the old map lives until its last call is done.
  struct LoadedMap {
    std::shared_ptr<const Map> map;
    std::unique_ptr<Localiser> localiser;  // refers to *map, so declared after it
    std::string path;
  };

  enum class Rejection { kNone, kNoCamera, kEncoding, kSize, kDecode };

  // Whether ~image_transport asks for compressed images and no plugin provides them;
  // throws std::invalid_argument for another transport without a plugin.
  bool DecodeCompressedHere() const;
  void SubscribeImages(bool decode_compressed);
  std::string ImageTopic() const;
  void ImageCallback(const sensor_msgs::ImageConstPtr& image);
  // Without an image_transport plugin for "compressed": decodes here, then as ImageCallback.
  void CompressedImageCallback(const sensor_msgs::CompressedImageConstPtr& compressed);
  // Checks an image against the current camera and max_rate and makes it the pending frame.
  Rejection Offer(sensor_msgs::ImageConstPtr image, std::string* why) REQUIRES(mutex_);
  void LogRejection(Rejection rejection, const std::string& why) const;
  void CameraInfoCallback(const sensor_msgs::CameraInfoConstPtr& info);
  void WorkerLoop();
  void Process(const Frame& frame);
  // Localises one image; k > 0 overrides the configured k. allow_skip: the live path.
  Attempt Run(const cv::Mat& image, const Camera& camera, const std::string& camera_frame,
              const ros::Time& stamp, int k, bool allow_skip) const;
  std::shared_ptr<const LoadedMap> CurrentMap() const EXCLUDES(map_mutex_);
  bool VioHealthy(const std::string& camera_frame, const ros::Time& stamp) const;
  // The camera pose that the correction and the VIO predict at the stamp, for retrieval
  // (prior_retrieval) and trust_prior_support; none while the robot may be lost, so that it
  // relocalises globally and on the map's evidence alone.
  std::optional<PosePrior> VioPrior(const std::string& camera_frame, const ros::Time& stamp) const;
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
  // Operator controls (node_controls.cc), as amcl and isaac_ros_visual_slam offer them.
  void AdvertiseControls();
  void InitialPoseCallback(const geometry_msgs::PoseWithCovarianceStampedConstPtr& pose);
  bool ResetService(std_srvs::Trigger::Request& request, std_srvs::Trigger::Response& response);
  bool SetEnabledService(std_srvs::SetBool::Request& request,
                         std_srvs::SetBool::Response& response);
  bool LoadMapService(air_hloc::LoadMap::Request& request, air_hloc::LoadMap::Response& response);
  // Loads, validates and swaps in a map; false with the reason (the old map stays).
  bool SwapMap(const std::string& path, std::string* message);
  void PublishMapDisplay(const Map& map);
  void Diagnose(diagnostic_updater::DiagnosticStatusWrapper& status);
  void OnDiagnosticsTimer(const ros::TimerEvent& event);

  NodeOptions options_;
  mutable Mutex map_mutex_;  // held for a pointer copy or swap only
  std::shared_ptr<const LoadedMap> loaded_ GUARDED_BY(map_mutex_);

  ros::NodeHandle nh_;
  ros::NodeHandle private_nh_;
  // The service waits for frames, so it runs on its own queue and thread and never holds
  // up the image callbacks.
  ros::CallbackQueue service_queue_;
  std::unique_ptr<ros::AsyncSpinner> service_spinner_;
  // ~load_map reads a whole map, so it has its own queue and thread too: ~relocalise and
  // the live images keep being served by the old map meanwhile.
  ros::CallbackQueue load_map_queue_;
  std::unique_ptr<ros::AsyncSpinner> load_map_spinner_;

  tf2_ros::Buffer tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  std::unique_ptr<TfBridge> tf_bridge_;

  image_transport::ImageTransport image_transport_;
  image_transport::Subscriber image_sub_;
  ros::Subscriber compressed_sub_;  // instead of image_sub_, see CompressedImageCallback
  ros::Subscriber camera_info_sub_;
  ros::Subscriber initial_pose_sub_;
  ros::Publisher pose_pub_;
  ros::Publisher result_pub_;
  ros::Publisher map_points_pub_;   // latched
  ros::Publisher map_cameras_pub_;  // latched
  ros::ServiceServer relocalise_srv_;
  ros::ServiceServer reset_srv_;
  ros::ServiceServer set_enabled_srv_;
  ros::ServiceServer load_map_srv_;
  diagnostic_updater::Updater diagnostics_;
  ros::Timer diagnostics_timer_;

  mutable Mutex mutex_;
  std::condition_variable_any frame_cv_;
  // Input state.
  bool stop_ GUARDED_BY(mutex_) = false;
  // ~set_enabled: false ignores images and ~relocalise; tf republishing goes on.
  bool enabled_ GUARDED_BY(mutex_) = true;
  bool processing_ GUARDED_BY(mutex_) = false;  // the worker is on a frame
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
    uint64_t paused = 0;     // arrived while ~set_enabled was false
    uint64_t processed = 0;
    uint64_t localised = 0;
    uint64_t skipped = 0;
    double last_delay_ms = 0;
    double last_runtime_ms = 0;
    int last_inliers = 0;
    std::deque<int> recent_k_star;
    ros::Time last_success;  // image stamp of the last success
    int failure_streak = 0;  // attempts not localised since the last success (or seed)
    // Stamp of the last initialpose that seeded the correction: the prior may use it, as an
    // operator's word on where the robot is. It is not a success, so skip_hard_queries
    // still lets the hard queries confirm it.
    ros::Time last_seed;
    std::string last_input_error;
    std::string last_tf_error;  // empty after a successful correction
  } stats_ GUARDED_BY(mutex_);

  std::thread worker_;
};

}  // namespace air_hloc
