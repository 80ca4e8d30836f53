#include "air_hloc/ros/node.h"

#include <geometry_msgs/PoseWithCovarianceStamped.h>
#include <image_transport/transport_hints.h>
#include <sensor_msgs/PointCloud2.h>
#include <visualization_msgs/MarkerArray.h>

#include <algorithm>
#include <exception>
#include <functional>
#include <numeric>
#include <utility>

#include "air_hloc/LocalisationResult.h"
#include "air_hloc/geometry/pose_covariance.h"
#include "air_hloc/ros/msg_conversion.h"
#include "air_hloc/ros/time_util.h"
#include "air_hloc/util/timer.h"

namespace air_hloc {
namespace {

constexpr double kRateWindowSec = 5.0;  // input rate averaged over this
constexpr size_t kKStarWindow = 20;     // mean k* over the last attempts
constexpr double kStaleSuccessSec = 10.0;

std::string Seconds(double s) {
  char buf[32];
  snprintf(buf, sizeof(buf), "%.3f", s);
  return buf;
}

}  // namespace

LocaliserNode::LocaliserNode(ros::NodeHandle nh, ros::NodeHandle private_nh,
                             const NodeOptions& options, std::shared_ptr<const Map> map)
    : options_(options),
      nh_(nh),
      private_nh_(private_nh),
      tf_buffer_(ros::Duration(30.0)),
      image_transport_(nh_),
      diagnostics_(nh_, private_nh_) {
  options_.Check();
  if (!map) throw std::invalid_argument("LocaliserNode: no map");
  auto loaded = std::make_shared<LoadedMap>();
  loaded->map = std::move(map);
  loaded->localiser = std::make_unique<Localiser>(*loaded->map, options_.localiser);
  loaded->path = options_.map_path;
  {
    MutexLock lock(&map_mutex_);
    loaded_ = loaded;
  }

  tf_listener_ = std::make_unique<tf2_ros::TransformListener>(tf_buffer_, nh_);
  tf_bridge_ = std::make_unique<TfBridge>(nh_, options_.tf, &tf_buffer_);

  pose_pub_ = private_nh_.advertise<geometry_msgs::PoseWithCovarianceStamped>("pose", 10);
  result_pub_ = private_nh_.advertise<air_hloc::LocalisationResult>("result", 10);
  if (options_.map_points_max > 0) {
    map_points_pub_ = private_nh_.advertise<sensor_msgs::PointCloud2>("map_points", 1, true);
  }
  if (options_.map_camera_scale > 0) {
    map_cameras_pub_ =
        private_nh_.advertise<visualization_msgs::MarkerArray>("map_cameras", 1, true);
  }
  PublishMapDisplay(*loaded->map);

  // Everything that can throw (a transport without a plugin throws here) comes before the
  // threads: a constructor that throws with a thread running ends in std::terminate. The
  // callbacks only queue frames until the worker starts. Queue size 1 on both: an old
  // frame is worth nothing to a live localiser.
  camera_info_sub_ = nh_.subscribe("camera_info", 1, &LocaliserNode::CameraInfoCallback, this);
  SubscribeImages(DecodeCompressedHere());
  // rviz's "2D Pose Estimate" publishes on initialpose (global, as amcl listens).
  initial_pose_sub_ = nh_.subscribe("initialpose", 1, &LocaliserNode::InitialPoseCallback, this);

  diagnostics_.setHardwareID("air_hloc");
  diagnostics_.add("localisation", this, &LocaliserNode::Diagnose);
  diagnostics_timer_ =
      nh_.createTimer(ros::Duration(0.5), &LocaliserNode::OnDiagnosticsTimer, this);

  worker_ = std::thread(&LocaliserNode::WorkerLoop, this);

  // Last: the service reads the subscribers, so it must not be called before they exist.
  ros::NodeHandle service_nh(private_nh_);
  service_nh.setCallbackQueue(&service_queue_);
  relocalise_srv_ =
      service_nh.advertiseService("relocalise", &LocaliserNode::RelocaliseService, this);
  service_spinner_ = std::make_unique<ros::AsyncSpinner>(1, &service_queue_);
  service_spinner_->start();
  AdvertiseControls();
}

LocaliserNode::~LocaliserNode() {
  image_sub_.shutdown();
  compressed_sub_.shutdown();
  initial_pose_sub_.shutdown();
  camera_info_sub_.shutdown();
  reset_srv_.shutdown();
  set_enabled_srv_.shutdown();
  diagnostics_timer_.stop();
  {
    MutexLock lock(&mutex_);
    stop_ = true;
  }
  frame_cv_.notify_all();
  if (worker_.joinable()) worker_.join();
  service_spinner_->stop();
  load_map_spinner_->stop();
  relocalise_srv_.shutdown();
  load_map_srv_.shutdown();
}

void LocaliserNode::CameraInfoCallback(const sensor_msgs::CameraInfoConstPtr& info) {
  Camera camera;
  std::string error;
  const bool ok = CameraFromCameraInfo(*info, &camera, &error);
  Rejection rejection = Rejection::kNone;
  std::string why;
  bool offered = false;
  {
    MutexLock lock(&mutex_);
    have_camera_ = ok;
    if (ok) {
      camera_ = camera;
      camera_error_.clear();
      // The image that beat the first camera_info to the node (different connections, so
      // no order between them) is not lost.
      if (awaiting_camera_) {
        rejection = Offer(std::move(awaiting_camera_), &why);
        offered = true;
      }
    } else {
      camera_error_ = error;
    }
  }
  if (!ok) ROS_WARN_THROTTLE(5.0, "rejecting camera_info: %s", error.c_str());
  if (offered) LogRejection(rejection, why);
  if (offered && rejection == Rejection::kNone) frame_cv_.notify_all();
}

LocaliserNode::Rejection LocaliserNode::Offer(sensor_msgs::ImageConstPtr image, std::string* why) {
  std::string error;
  if (!CheckImageEncoding(image->encoding, &error)) {
    *why = error;
    ++stats_.rejected;
    stats_.last_input_error = *why;
    return Rejection::kEncoding;
  }
  if (static_cast<int>(image->width) != camera_.width ||
      static_cast<int>(image->height) != camera_.height) {
    *why = "image size " + std::to_string(image->width) + "x" + std::to_string(image->height) +
           " does not match camera_info's " + std::to_string(camera_.width) + "x" +
           std::to_string(camera_.height);
    ++stats_.rejected;
    stats_.last_input_error = *why;
    return Rejection::kSize;
  }
  const ros::Time stamp = image->header.stamp;
  if (options_.max_rate > 0 && !last_accepted_stamp_.isZero() &&
      SecondsBetween(stamp, last_accepted_stamp_) < 0.999 / options_.max_rate) {
    ++stats_.throttled;
    return Rejection::kNone;
  }
  last_accepted_stamp_ = stamp;
  if (pending_) ++stats_.dropped;  // the worker is busy: the older frame goes
  auto frame = std::make_unique<Frame>();
  frame->image = std::move(image);
  frame->camera = camera_;
  frame->sequence = ++frame_sequence_;
  frame->timeline = tf_bridge_->Timeline();
  latest_ = std::make_shared<const Frame>(*frame);
  pending_ = std::move(frame);
  return Rejection::kNone;
}

void LocaliserNode::LogRejection(Rejection rejection, const std::string& why) const {
  // One call site per cause, so that each cause is logged at once (then at most every few
  // seconds) and one does not hide another.
  switch (rejection) {
    case Rejection::kNone:
      break;
    case Rejection::kNoCamera:
      ROS_WARN_THROTTLE(5.0, "dropping image: %s", why.c_str());
      break;
    case Rejection::kEncoding:
      ROS_WARN_THROTTLE(5.0, "dropping image: %s", why.c_str());
      break;
    case Rejection::kSize:
      ROS_WARN_THROTTLE(5.0, "dropping image: %s", why.c_str());
      break;
    case Rejection::kDecode:
      ROS_WARN_THROTTLE(5.0, "dropping image: %s", why.c_str());
      break;
  }
}

void LocaliserNode::ImageCallback(const sensor_msgs::ImageConstPtr& image) {
  // Cheap checks only: this must never block the subscriber.
  const ros::Time stamp = image->header.stamp;
  const ros::Time now = ros::Time::now();
  Rejection rejection = Rejection::kNone;
  std::string why;
  bool jumped = false;
  ros::Time jumped_from;
  {
    MutexLock lock(&mutex_);
    ++stats_.received;
    if (IsClockJumpBack(last_stamp_, stamp, options_.time_jump_threshold)) {
      jumped = true;
      jumped_from = last_stamp_;
      // Under mutex_, so that no frame accepted after this carries the old timeline.
      tf_bridge_->Reset();
    }
    // The newest stamp: jitter back does not lower it, so small steps back that add up to
    // a real jump are caught.
    if (jumped || stamp > last_stamp_) last_stamp_ = stamp;
    if (!stats_.arrivals.empty() && now < stats_.arrivals.back()) stats_.arrivals.clear();
    stats_.arrivals.push_back(now);
    while (!stats_.arrivals.empty() &&
           SecondsBetween(now, stats_.arrivals.front()) > kRateWindowSec) {
      stats_.arrivals.pop_front();
    }
    if (jumped) {
      last_accepted_stamp_ = ros::Time();
      pending_.reset();
      stats_.last_success = ros::Time();
      stats_.last_seed = ros::Time();
    }
    if (!enabled_) {
      ++stats_.paused;
    } else if (!have_camera_) {
      // Hold the newest image for the first camera_info; warn once images are being lost.
      if (awaiting_camera_) {
        rejection = Rejection::kNoCamera;
        why = camera_error_.empty()
                  ? "no camera_info received yet on " + camera_info_sub_.getTopic()
                  : "no usable camera_info (" + camera_error_ + ")";
        ++stats_.rejected;
        stats_.last_input_error = why;
      }
      awaiting_camera_ = image;
    } else {
      rejection = Offer(image, &why);
    }
  }
  if (jumped) ResetForTimeJump(jumped_from, stamp);
  LogRejection(rejection, why);
  if (rejection == Rejection::kNone) frame_cv_.notify_all();
}

void LocaliserNode::CompressedImageCallback(
    const sensor_msgs::CompressedImageConstPtr& compressed) {
  auto image = boost::make_shared<sensor_msgs::Image>();
  std::string error;
  if (DecodeCompressedImage(*compressed, image.get(), &error)) {
    ImageCallback(image);
    return;
  }
  {
    MutexLock lock(&mutex_);
    ++stats_.received;
    ++stats_.rejected;
    stats_.last_input_error = error;
  }
  LogRejection(Rejection::kDecode, error);
}

void LocaliserNode::ResetForTimeJump(const ros::Time& from, const ros::Time& to) {
  // A looping bag or a restarted camera: the buffered tf and the correction belong to the
  // old timeline (the bridge was reset under mutex_ already).
  tf_buffer_.clear();
  ROS_WARN(
      "image stamps went backwards from %.3f to %.3f (more than ~time_jump_threshold = %.3f "
      "s; looping bag?): cleared the tf buffer and the map->odom correction",
      from.toSec(), to.toSec(), options_.time_jump_threshold);
}

void LocaliserNode::WorkerLoop() {
  while (true) {
    std::unique_ptr<Frame> frame;
    {
      MutexLock lock(&mutex_);
      while (!stop_ && pending_ == nullptr) frame_cv_.wait(mutex_);
      if (stop_) return;
      frame = std::move(pending_);
      processing_ = true;
    }
    try {
      Process(*frame);
    } catch (const std::exception& e) {
      // The core does not throw on data; this is a last line so that one frame cannot
      // take the node down.
      ROS_ERROR_THROTTLE(5.0, "localisation failed with an exception: %s", e.what());
    }
    {
      MutexLock lock(&mutex_);
      processing_ = false;
    }
    frame_cv_.notify_all();  // ~set_enabled false waits for this
  }
}

std::shared_ptr<const LocaliserNode::LoadedMap> LocaliserNode::CurrentMap() const {
  MutexLock lock(&map_mutex_);
  return loaded_;
}

bool LocaliserNode::VioHealthy(const std::string& camera_frame, const ros::Time& stamp) const {
  if (!tf_bridge_->HasCorrection()) return false;
  {
    MutexLock lock(&mutex_);
    if (stats_.last_success.isZero() ||
        SecondsBetween(stamp, stats_.last_success) > options_.skip_hard_max_age) {
      return false;
    }
  }
  Rigid3d odom_from_camera;
  return tf_bridge_->LookupOdomFromCamera(camera_frame, stamp, &odom_from_camera, nullptr);
}

std::optional<PosePrior> LocaliserNode::VioPrior(const std::string& camera_frame,
                                                 const ros::Time& stamp) const {
  if (!options_.prior_retrieval && !options_.localiser.trust.prior_support) return std::nullopt;
  {
    MutexLock lock(&mutex_);
    const ros::Time anchor = std::max(stats_.last_success, stats_.last_seed);
    if (anchor.isZero() || SecondsBetween(stamp, anchor) > options_.skip_hard_max_age ||
        stats_.failure_streak >= options_.prior_max_failures) {
      return std::nullopt;
    }
  }
  Rigid3d map_from_camera;
  Matrix6d covariance;
  if (!tf_bridge_->PredictCamera(camera_frame, stamp, &map_from_camera, &covariance))
    return std::nullopt;
  return PosePrior{map_from_camera.Inverse(), covariance};
}

LocaliserNode::Attempt LocaliserNode::Run(const cv::Mat& image, const Camera& camera,
                                          const std::string& camera_frame, const ros::Time& stamp,
                                          int k, bool allow_skip) const {
  Attempt attempt;
  Timer total;
  // Held to the end: a ~load_map meanwhile does not pull the map from under this call.
  const std::shared_ptr<const LoadedMap> loaded = CurrentMap();
  LocaliseOverrides overrides;
  overrides.k = k;
  // The stream's frames only: a ~relocalise call asks where the robot is, from scratch.
  if (allow_skip) overrides.prior = VioPrior(camera_frame, stamp);
  overrides.rerank_by_prior = options_.prior_retrieval;
  LocaliseResult& r = attempt.result;
  std::function<bool(const LocaliseResult&)> after_retrieval;
  if (allow_skip && options_.skip_hard_queries) {
    // Hard queries cost the most; while the VIO is healthy they can wait (the paper's idea).
    after_retrieval = [&](const LocaliseResult& partial) {
      return !(partial.difficulty == Difficulty::kHard && VioHealthy(camera_frame, stamp));
    };
  }
  loaded->localiser->Localise(image, camera, overrides, &r, after_retrieval);
  if (r.status == LocaliseStatus::kSkipped)
    r.message = "hard query skipped while the VIO is healthy (skip_hard_queries)";
  attempt.runtime_ms = total.ElapsedMs();
  return attempt;
}

CorrectionVerdict LocaliserNode::GateResult(const Attempt& attempt, const std_msgs::Header& header,
                                            uint64_t timeline, bool force) {
  const LocaliseResult& r = attempt.result;
  CorrectionVerdict verdict;
  if (!r.localised()) {
    verdict.reason = r.message.empty() ? "not localised" : r.message;
    return verdict;
  }
  GateInput input;
  input.stamp = header.stamp.toSec();
  input.map_from_camera = r.pose.cam_from_world.Inverse();
  input.covariance = r.pose.covariance;
  input.covariance_valid = IsUsableCovariance(r.pose.covariance);
  input.confidence = r.pose.confidence;
  verdict = tf_bridge_->Gate(input, header.frame_id, header.stamp, timeline, force);
  if (verdict.no_vio && r.pose.confidence >= options_.tf.gate.first_correction_confidence) {
    // Without a VIO there is nothing to gate against and no correction to move: a pose as
    // confident as a first correction may go out alone (~pose), like the service's.
    verdict.status = CorrectionVerdict::kAccepted;
    verdict.reason += "; published ungated (confidence >= first_correction_confidence)";
  }
  return verdict;
}

bool LocaliserNode::PublishPose(const LocaliseResult& r, const std_msgs::Header& header,
                                const std::string& camera_frame, std::string* error) {
  const Rigid3d map_from_camera = r.pose.cam_from_world.Inverse();
  geometry_msgs::PoseWithCovarianceStamped pose;
  pose.header = header;
  if (options_.base_frame.empty()) {
    pose.pose = ToPoseWithCovariance(map_from_camera, r.pose.covariance);
  } else {
    // The robot's pose, as estimators read it: map_from_base = map_from_camera *
    // camera_from_base, and the covariance moved to the base origin.
    Rigid3d camera_from_base;
    if (!LookupRigid(tf_buffer_, camera_frame, options_.base_frame, header.stamp,
                     ros::Duration(options_.tf.tf_timeout), &camera_from_base, error)) {
      return false;
    }
    pose.pose = ToPoseWithCovariance(
        map_from_camera * camera_from_base,
        ComposeCovariance(map_from_camera, PublishedCovariance(r.pose.covariance),
                          camera_from_base));
  }
  pose_pub_.publish(pose);
  return true;
}

CorrectionVerdict LocaliserNode::Publish(const Attempt& attempt,
                                         const std_msgs::Header& image_header, uint64_t timeline,
                                         bool force) {
  const LocaliseResult& r = attempt.result;
  std_msgs::Header header;
  header.stamp = image_header.stamp;
  header.frame_id = options_.tf.map_frame;
  CorrectionVerdict verdict = GateResult(attempt, image_header, timeline, force);
  if (verdict.status == CorrectionVerdict::kAccepted) {
    std::string error;
    if (!PublishPose(r, header, image_header.frame_id, &error)) {
      verdict.reason += "; not on ~pose: " + error;
      ROS_WARN_THROTTLE(5.0, "accepted pose not published on ~pose: %s", error.c_str());
    }
  }
  const double delay_ms = image_header.stamp.isZero()
                              ? 0.0
                              : SecondsBetween(ros::Time::now(), image_header.stamp) * 1e3;
  air_hloc::LocalisationResult msg = ToResultMsg(r, header, delay_ms);
  msg.child_frame_id = image_header.frame_id;
  msg.corrected = verdict.corrected && options_.tf.publish_tf;
  msg.status = static_cast<uint8_t>(verdict.status);
  msg.status_reason = verdict.reason;
  msg.gate_mahalanobis2 = verdict.mahalanobis2;
  result_pub_.publish(msg);
  return verdict;
}

void LocaliserNode::Process(const Frame& frame) {
  const std_msgs::Header& header = frame.image->header;
  cv::Mat image;
  Attempt attempt;
  if (!ImageToMat(*frame.image, frame.camera, &image, &attempt.result.message)) {
    attempt.result.status = LocaliseStatus::kBadInput;
    MutexLock lock(&mutex_);
    ++stats_.rejected;
    stats_.last_input_error = attempt.result.message;
  } else {
    attempt = Run(image, frame.camera, header.frame_id, header.stamp, 0, true);
  }
  const LocaliseStatus status = attempt.result.status;
  if (status == LocaliseStatus::kBadInput) {
    ROS_WARN_THROTTLE(5.0, "cannot localise the image at t=%.3f: %s", header.stamp.toSec(),
                      attempt.result.message.c_str());
  }
  const CorrectionVerdict verdict = Publish(attempt, header, frame.timeline, false);
  const bool corrected = verdict.corrected;
  const bool no_vio = verdict.no_vio;
  if (no_vio && options_.tf.publish_tf) {
    ROS_WARN_THROTTLE(5.0, "localised, but no map->odom correction: %s", verdict.reason.c_str());
  }
  if (verdict.status == CorrectionVerdict::kCandidate) {
    ROS_DEBUG("pose at t=%.3f held as a candidate: %s", header.stamp.toSec(),
              verdict.reason.c_str());
  }
  if (attempt.result.localised()) {
    ROS_DEBUG("localised t=%.3f: %d inliers, k*=%d, %.0f ms", header.stamp.toSec(),
              attempt.result.pose.num_inliers, attempt.result.k_star, attempt.runtime_ms);
  } else if (status == LocaliseStatus::kNotLocalised) {
    ROS_DEBUG("not localised t=%.3f: %s", header.stamp.toSec(), attempt.result.message.c_str());
  }

  MutexLock lock(&mutex_);
  if (status == LocaliseStatus::kBadInput) return;
  ++stats_.processed;
  stats_.last_runtime_ms = attempt.runtime_ms;
  stats_.last_delay_ms =
      header.stamp.isZero() ? 0.0 : SecondsBetween(ros::Time::now(), header.stamp) * 1e3;
  if (status == LocaliseStatus::kSkipped) {
    ++stats_.skipped;
    return;
  }
  stats_.recent_k_star.push_back(attempt.result.k_star);
  if (stats_.recent_k_star.size() > kKStarWindow) stats_.recent_k_star.pop_front();
  stats_.last_inliers = attempt.result.pose.num_inliers;
  stats_.failure_streak = attempt.result.localised() ? 0 : stats_.failure_streak + 1;
  if (attempt.result.localised()) {
    ++stats_.localised;
    stats_.last_success = header.stamp;
    if (corrected) stats_.last_tf_error.clear();
    if (no_vio && options_.tf.publish_tf) stats_.last_tf_error = verdict.reason;
  }
}

bool LocaliserNode::RelocaliseService(air_hloc::Relocalise::Request& request,
                                      air_hloc::Relocalise::Response& response) {
  Timer timer;
  response.success = false;
  response.pose.header.frame_id = options_.tf.map_frame;
  response.pose.pose.pose.orientation.w = 1;
  auto finish = [&](const std::string& message) {
    response.message = message;
    response.runtime_ms = timer.ElapsedMs();
    return true;  // the call itself worked; success says whether it localised
  };

  // request.k is unsigned: 2^32 - 1 would be -1 as an int, and each retrieved image may be
  // matched, so the override is bounded.
  if (request.k > static_cast<uint32_t>(options_.relocalise_max_k)) {
    return finish("k = " + std::to_string(request.k) +
                  " exceeds ~relocalise_max_k = " + std::to_string(options_.relocalise_max_k));
  }
  {
    MutexLock lock(&mutex_);
    if (!enabled_) return finish("localisation is paused (~set_enabled false)");
  }
  std_msgs::Header image_header;
  cv::Mat image;
  Camera camera;
  std::string error;
  uint64_t timeline = tf_bridge_->Timeline();
  if (request.image.data.empty()) {
    // Use the next frame that passes the input checks.
    std::shared_ptr<const Frame> frame;
    {
      MutexLock lock(&mutex_);
      const uint64_t after = frame_sequence_;
      const auto deadline = std::chrono::steady_clock::now() +
                            std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                std::chrono::duration<double>(options_.relocalise_timeout));
      while (!stop_ && frame_sequence_ <= after &&
             frame_cv_.wait_until(mutex_, deadline) == std::cv_status::no_timeout) {
      }
      if (stop_ || frame_sequence_ <= after) {
        return finish("no usable image on " + ImageTopic() + " within " +
                      Seconds(options_.relocalise_timeout) +
                      " s (send one in the request, or check the topic and camera_info)");
      }
      frame = latest_;
    }
    image_header = frame->image->header;
    camera = frame->camera;
    timeline = frame->timeline;
    if (!ImageToMat(*frame->image, camera, &image, &error)) return finish("bad image: " + error);
  } else {
    image_header = request.image.header;
    if (request.camera_info.K[0] != 0) {
      if (!CameraFromCameraInfo(request.camera_info, &camera, &error)) {
        return finish("bad camera_info: " + error);
      }
    } else {
      MutexLock lock(&mutex_);
      if (!have_camera_) {
        return finish("no camera_info in the request and none received on " +
                      camera_info_sub_.getTopic());
      }
      camera = camera_;
    }
    if (!ImageToMat(request.image, camera, &image, &error)) return finish("bad image: " + error);
  }

  Attempt attempt;
  try {
    attempt = Run(image, camera, image_header.frame_id, image_header.stamp,
                  static_cast<int>(request.k), false);
  } catch (const std::exception& e) {
    return finish(std::string("localisation failed: ") + e.what());
  }
  const LocaliseResult& r = attempt.result;
  response.score = r.score;
  response.k_star = std::max(r.k_star, 0);
  response.inliers = std::max(r.pose.num_inliers, 0);
  response.confidence = r.pose.confidence;
  response.difficulty = static_cast<uint8_t>(
      r.difficulty == Difficulty::kEasy     ? air_hloc::LocalisationResult::DIFFICULTY_EASY
      : r.difficulty == Difficulty::kMedium ? air_hloc::LocalisationResult::DIFFICULTY_MEDIUM
                                            : air_hloc::LocalisationResult::DIFFICULTY_HARD);
  if (r.status == LocaliseStatus::kBadInput) return finish("bad input: " + r.message);
  if (!r.localised()) return finish("not localised (out of the map?): " + r.message);

  response.success = true;
  response.pose.header.stamp = image_header.stamp;
  response.pose.pose = ToPoseWithCovariance(r);
  std::string message = "localised with " + std::to_string(r.pose.num_inliers) + " inliers";
  if (request.apply_correction) {
    const CorrectionVerdict verdict = Publish(attempt, image_header, timeline, true);
    if (verdict.corrected) {
      message += "; map->odom correction applied";
    } else {
      message += "; no map->odom correction: " + verdict.reason;
    }
  }
  return finish(message);
}

void LocaliserNode::OnDiagnosticsTimer(const ros::TimerEvent&) { diagnostics_.update(); }

void LocaliserNode::Diagnose(diagnostic_updater::DiagnosticStatusWrapper& status) {
  MutexLock lock(&mutex_);
  const ros::Time now = ros::Time::now();
  const bool receiving =
      !stats_.arrivals.empty() && SecondsBetween(now, stats_.arrivals.back()) <= kRateWindowSec;
  double rate = 0;
  if (receiving && stats_.arrivals.size() >= 2) {
    const double span = SecondsBetween(stats_.arrivals.back(), stats_.arrivals.front());
    if (span > 0) rate = (stats_.arrivals.size() - 1) / span;
  }
  const double mean_k_star =
      stats_.recent_k_star.empty()
          ? 0.0
          : std::accumulate(stats_.recent_k_star.begin(), stats_.recent_k_star.end(), 0.0) /
                stats_.recent_k_star.size();
  const double since_success =
      stats_.last_success.isZero() ? -1.0 : SecondsBetween(now, stats_.last_success);

  status.add("input rate (Hz)", rate);
  status.add("images received", stats_.received);
  status.add("images rejected", stats_.rejected);
  status.add("images dropped (busy)", stats_.dropped);
  status.add("images throttled (max_rate)", stats_.throttled);
  status.add("images paused (~set_enabled)", stats_.paused);
  status.add("images processed", stats_.processed);
  status.add("images localised", stats_.localised);
  status.add("hard queries skipped", stats_.skipped);
  status.add("computation delay (ms)", stats_.last_delay_ms);
  status.add("runtime (ms)", stats_.last_runtime_ms);
  status.add("time since last success (s)",
             since_success < 0 ? std::string("never") : Seconds(since_success));
  status.add("inliers", stats_.last_inliers);
  status.add("mean k*", mean_k_star);
  status.add("tf", stats_.last_tf_error.empty() ? std::string("ok") : stats_.last_tf_error);
  status.add("last input error", stats_.last_input_error);
  status.add("map", CurrentMap()->path);

  if (!enabled_) {
    status.summary(diagnostic_msgs::DiagnosticStatus::WARN, "paused (~set_enabled false)");
  } else if (!have_camera_) {
    status.summary(
        diagnostic_msgs::DiagnosticStatus::WARN,
        camera_error_.empty() ? "no camera_info yet" : "bad camera_info: " + camera_error_);
  } else if (!receiving) {
    status.summary(diagnostic_msgs::DiagnosticStatus::WARN,
                   stats_.received == 0 ? "no images yet" : "no images lately");
  } else if (!stats_.last_tf_error.empty()) {
    status.summary(diagnostic_msgs::DiagnosticStatus::WARN,
                   "localised, but no map->odom correction: " + stats_.last_tf_error);
  } else if (since_success < 0 || since_success > kStaleSuccessSec) {
    status.summary(diagnostic_msgs::DiagnosticStatus::WARN,
                   since_success < 0 ? "not localised yet"
                                     : "not localised for " + Seconds(since_success) + " s");
  } else {
    status.summary(diagnostic_msgs::DiagnosticStatus::OK, "localising");
  }
}

}  // namespace air_hloc
