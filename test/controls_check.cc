// rostest checker for test/controls.test: initialpose, ~reset, ~set_enabled, ~load_map and
// the latched map display, against a running air_hloc_node.
#include <geometry_msgs/PoseWithCovarianceStamped.h>
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_srvs/SetBool.h>
#include <std_srvs/Trigger.h>
#include <tf2_msgs/TFMessage.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_broadcaster.h>
#include <tf2_ros/transform_listener.h>
#include <visualization_msgs/MarkerArray.h>

#include <atomic>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <limits>
#include <mutex>
#include <thread>
#include <vector>

#include "air_hloc/LoadMap.h"
#include "air_hloc/LocalisationResult.h"
#include "air_hloc/Relocalise.h"
#include "air_hloc/ros/tf_bridge.h"
#include "ros_test_util.h"

namespace air_hloc {
namespace {

// The robot's pose the operator gives through initialpose, and the VIO's odom -> base_link.
const Rigid3d kMapFromBase(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ())),
                           Eigen::Vector3d(1.5, -2.0, 0.1));
const Rigid3d kOdomFromBase(Eigen::Quaterniond(Eigen::AngleAxisd(-0.3, Eigen::Vector3d::UnitZ())),
                            Eigen::Vector3d(0.4, 0.2, 0.0));

class ControlsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ros::NodeHandle pnh("~");
    pnh.param<std::string>("dataset", dataset_, "");
    pnh.param<std::string>("map", map_, "");
    pnh.param<std::string>("small_map", small_map_, "");
    pnh.param("map_points_max", map_points_max_, 0);
    std::string error;
    ASSERT_TRUE(test::LoadQueryFrame(dataset_, 3, &frame_, &error)) << error;
    ASSERT_TRUE(ros::service::waitForService("/air_hloc/relocalise", ros::Duration(120)));
    // The VIO: odom -> base_link, stamped now, 20 Hz.
    vio_ = std::thread([this] {
      tf2_ros::TransformBroadcaster broadcaster;
      while (!stop_ && ros::ok()) {
        geometry_msgs::TransformStamped t;
        t.header.stamp = ros::Time::now();
        t.header.frame_id = "odom";
        t.child_frame_id = "base_link";
        t.transform = ToTransformMsg(kOdomFromBase);
        broadcaster.sendTransform(t);
        ros::WallDuration(0.05).sleep();
      }
    });
    tf_sub_ = nh_.subscribe<tf2_msgs::TFMessage>(
        "/tf", 100, [this](const tf2_msgs::TFMessageConstPtr& msg) {
          for (const auto& t : msg->transforms) {
            if (t.header.frame_id == "map" && t.child_frame_id == "odom") ++map_odom_count_;
          }
        });
    result_sub_ = nh_.subscribe<air_hloc::LocalisationResult>(
        "/air_hloc/result", 10, [this](const air_hloc::LocalisationResultConstPtr& msg) {
          ++result_count_;
          std::lock_guard<std::mutex> lock(prior_mutex_);
          prior_used_.push_back(msg->prior_used);
        });
  }

  void TearDown() override {
    stop_ = true;
    if (vio_.joinable()) vio_.join();
  }

  geometry_msgs::PoseWithCovarianceStamped InitialPose(const Rigid3d& map_from_base,
                                                       const std::string& frame) {
    geometry_msgs::PoseWithCovarianceStamped msg;
    msg.header.frame_id = frame;
    msg.header.stamp = ros::Time::now();
    msg.pose.pose = ToPoseMsg(map_from_base);
    return msg;
  }

  // Publishes initialpose until map -> base_link through tf is kMapFromBase.
  bool Seed() {
    ros::Publisher pub = nh_.advertise<geometry_msgs::PoseWithCovarianceStamped>("/initialpose", 1);
    return test::WaitFor(
        [&] {
          if (pub.getNumSubscribers() == 0) return false;
          pub.publish(InitialPose(kMapFromBase, "map"));
          ros::WallDuration(0.3).sleep();
          return MapFromBaseIs(kMapFromBase);
        },
        20);
  }

  bool MapFromBaseIs(const Rigid3d& expected) {
    Rigid3d map_from_base;
    if (!LookupRigid(buffer_, "map", "base_link", ros::Time(0), ros::Duration(0), &map_from_base,
                     nullptr)) {
      return false;
    }
    return (map_from_base.translation - expected.translation).norm() < 1e-3 &&
           map_from_base.rotation.angularDistance(expected.rotation) < 1e-3;
  }

  // Publishes the fixture frame as a live camera for `seconds` (in frame_id's frame when
  // one is given).
  void PublishFrames(double seconds, const std::string& frame_id = "") {
    ros::Publisher image_pub = nh_.advertise<sensor_msgs::Image>("/camera/image_raw", 1);
    ros::Publisher info_pub = nh_.advertise<sensor_msgs::CameraInfo>("/camera/camera_info", 1);
    test::WaitFor([&] { return image_pub.getNumSubscribers() > 0; }, 10);
    const ros::WallTime end = ros::WallTime::now() + ros::WallDuration(seconds);
    while (ros::ok() && ros::WallTime::now() < end) {
      sensor_msgs::CameraInfo info = frame_.camera_info;
      sensor_msgs::Image image = frame_.image;
      info.header.stamp = image.header.stamp = ros::Time::now();
      if (!frame_id.empty()) info.header.frame_id = image.header.frame_id = frame_id;
      info_pub.publish(info);
      image_pub.publish(image);
      ros::WallDuration(0.25).sleep();
    }
  }

  air_hloc::Relocalise Relocalise() {
    air_hloc::Relocalise srv;
    srv.request.image = frame_.image;
    srv.request.camera_info = frame_.camera_info;
    EXPECT_TRUE(ros::service::call("/air_hloc/relocalise", srv));
    return srv;
  }

  air_hloc::LoadMap LoadMap(const std::string& path) {
    air_hloc::LoadMap srv;
    srv.request.path = path;
    EXPECT_TRUE(ros::service::call("/air_hloc/load_map", srv));
    printf("load_map %s: success=%d '%s'\n", path.c_str(), srv.response.success,
           srv.response.message.c_str());
    return srv;
  }

  // Cameras on the latched ~map_cameras as it is now (a fresh subscription gets the latched
  // message); -1 when none comes.
  int MapCameraCount() {
    std::mutex mutex;
    int count = -1;
    ros::Subscriber sub = nh_.subscribe<visualization_msgs::MarkerArray>(
        "/air_hloc/map_cameras", 1, [&](const visualization_msgs::MarkerArrayConstPtr& msg) {
          std::lock_guard<std::mutex> lock(mutex);
          count = 0;
          for (const auto& m : msg->markers) {
            if (m.type == visualization_msgs::Marker::LINE_LIST) count += m.points.size() / 16;
          }
        });
    test::WaitFor(
        [&] {
          std::lock_guard<std::mutex> lock(mutex);
          return count >= 0;
        },
        10);
    std::lock_guard<std::mutex> lock(mutex);
    return count;
  }

  bool SetEnabled(bool enabled) {
    std_srvs::SetBool srv;
    srv.request.data = enabled;
    return ros::service::call("/air_hloc/set_enabled", srv) && srv.response.success;
  }

  ros::NodeHandle nh_;
  std::string dataset_, map_, small_map_;
  int map_points_max_ = 0;
  test::FixtureFrame frame_;
  tf2_ros::Buffer buffer_{ros::Duration(30)};
  tf2_ros::TransformListener listener_{buffer_, nh_};
  std::thread vio_;
  std::atomic<bool> stop_{false};
  ros::Subscriber tf_sub_, result_sub_;
  std::atomic<int> map_odom_count_{0};
  std::atomic<int> result_count_{0};
  std::mutex prior_mutex_;
  std::vector<bool> prior_used_;  // of each ~result, in order
};

TEST_F(ControlsTest, MapDisplayIsLatched) {
  std::mutex mutex;
  sensor_msgs::PointCloud2 cloud;
  visualization_msgs::MarkerArray markers;
  ros::Subscriber points = nh_.subscribe<sensor_msgs::PointCloud2>(
      "/air_hloc/map_points", 1, [&](const sensor_msgs::PointCloud2ConstPtr& msg) {
        std::lock_guard<std::mutex> lock(mutex);
        cloud = *msg;
      });
  ros::Subscriber cameras = nh_.subscribe<visualization_msgs::MarkerArray>(
      "/air_hloc/map_cameras", 1, [&](const visualization_msgs::MarkerArrayConstPtr& msg) {
        std::lock_guard<std::mutex> lock(mutex);
        markers = *msg;
      });
  ASSERT_TRUE(test::WaitFor(
      [&] {
        std::lock_guard<std::mutex> lock(mutex);
        return cloud.width > 0 && !markers.markers.empty();
      },
      20))
      << "no latched map display";
  std::lock_guard<std::mutex> lock(mutex);
  EXPECT_EQ(cloud.header.frame_id, "map");
  EXPECT_LE(cloud.width, static_cast<uint32_t>(map_points_max_));  // subsampled
  ASSERT_EQ(markers.markers.size(), 2u);
  const visualization_msgs::Marker& lines = markers.markers[1];
  EXPECT_EQ(lines.type, visualization_msgs::Marker::LINE_LIST);
  EXPECT_EQ(lines.points.size(), 80u * 16u);  // the fixture's 2 x 40 mapping frames
}

TEST_F(ControlsTest, InitialPoseSeedsTheCorrection) {
  ASSERT_TRUE(Seed()) << "initialpose never moved map -> base_link to the given pose";
  // One in another frame than map is refused and changes nothing.
  ros::Publisher pub = nh_.advertise<geometry_msgs::PoseWithCovarianceStamped>("/initialpose", 1);
  ASSERT_TRUE(test::WaitFor([&] { return pub.getNumSubscribers() > 0; }, 10));
  // The node's subscription keeps one message: each goes alone.
  pub.publish(InitialPose(Rigid3d(), "odom"));
  ros::WallDuration(0.5).sleep();
  // So are a non-finite one and one whose stamp the VIO has no odom -> base_link for (the
  // buffer keeps 30 s).
  geometry_msgs::PoseWithCovarianceStamped not_finite = InitialPose(Rigid3d(), "map");
  not_finite.pose.pose.position.x = std::numeric_limits<double>::quiet_NaN();
  pub.publish(not_finite);
  ros::WallDuration(0.5).sleep();
  geometry_msgs::PoseWithCovarianceStamped stale = InitialPose(Rigid3d(), "map");
  stale.header.stamp = ros::Time::now() - ros::Duration(100);
  pub.publish(stale);
  ros::WallDuration(1.0).sleep();
  EXPECT_TRUE(MapFromBaseIs(kMapFromBase));
  // A valid one moves it again: the refusals above were not a node that stopped listening.
  const Rigid3d moved(kMapFromBase.rotation, kMapFromBase.translation + Eigen::Vector3d(1, 0, 0));
  EXPECT_TRUE(test::WaitFor(
      [&] {
        pub.publish(InitialPose(moved, "map"));
        ros::WallDuration(0.3).sleep();
        return MapFromBaseIs(moved);
      },
      10));
}

// controls.test turns prior_retrieval on: after ~reset there is no success to trust, so
// only the operator's seed can make the VIO prior re-rank the next frames.
TEST_F(ControlsTest, InitialPoseSeedsTheRetrievalPrior) {
  std_srvs::Trigger reset;
  ASSERT_TRUE(ros::service::call("/air_hloc/reset", reset));
  ros::WallDuration(0.5).sleep();  // a frame in hand finishes
  ASSERT_TRUE(Seed());
  {
    std::lock_guard<std::mutex> lock(prior_mutex_);
    prior_used_.clear();
  }
  // The camera as base_link: the only frame the test's VIO gives odom -> frame for, which
  // the prediction needs.
  std::thread camera([&] { PublishFrames(2.0, "base_link"); });
  const bool answered = test::WaitFor(
      [&] {
        std::lock_guard<std::mutex> lock(prior_mutex_);
        return !prior_used_.empty();
      },
      6.0);
  camera.join();
  ASSERT_TRUE(answered) << "no ~result after the seed";
  std::lock_guard<std::mutex> lock(prior_mutex_);
  EXPECT_TRUE(prior_used_.front()) << "the first frame after the seed retrieved globally";
}

TEST_F(ControlsTest, ResetDropsTheCorrection) {
  ASSERT_TRUE(Seed());
  ASSERT_TRUE(test::WaitFor([&] { return map_odom_count_ > 2; }, 5)) << "no map->odom on /tf";
  std_srvs::Trigger reset;
  ASSERT_TRUE(ros::service::call("/air_hloc/reset", reset));
  EXPECT_TRUE(reset.response.success);
  EXPECT_EQ(reset.response.message, "map->odom correction dropped");
  ros::WallDuration(0.3).sleep();  // broadcasts already on their way
  map_odom_count_ = 0;
  ros::WallDuration(1.0).sleep();
  EXPECT_EQ(map_odom_count_, 0) << "map->odom still published after ~reset";
  ASSERT_TRUE(ros::service::call("/air_hloc/reset", reset));
  EXPECT_EQ(reset.response.message, "there was no correction to drop");
}

TEST_F(ControlsTest, SetEnabledPausesLocalisationButNotTf) {
  ASSERT_TRUE(Seed());
  ASSERT_TRUE(SetEnabled(false));
  ros::WallDuration(0.5).sleep();  // a frame in hand finishes
  result_count_ = 0;
  map_odom_count_ = 0;
  PublishFrames(1.5);
  EXPECT_EQ(result_count_, 0) << "localised while paused";
  EXPECT_GT(map_odom_count_, 5) << "the correction must keep being republished while paused";
  const air_hloc::Relocalise paused = Relocalise();
  EXPECT_FALSE(paused.response.success);
  EXPECT_NE(paused.response.message.find("paused"), std::string::npos) << paused.response.message;

  ASSERT_TRUE(SetEnabled(true));
  std::thread camera([&] { PublishFrames(6.0); });
  const bool resumed = test::WaitFor([&] { return result_count_ > 0; }, 6.0);
  camera.join();
  EXPECT_TRUE(resumed) << "no ~result after ~set_enabled true";
}

TEST_F(ControlsTest, LoadMapKeepsTheOldMapOnBadFiles) {
  const air_hloc::LoadMap missing = LoadMap("/nonexistent/air_hloc.map");
  EXPECT_FALSE(missing.response.success);
  EXPECT_NE(missing.response.message.find("/nonexistent/air_hloc.map"), std::string::npos);
  EXPECT_NE(missing.response.message.find("No such file"), std::string::npos)
      << missing.response.message;
  EXPECT_NE(missing.response.message.find("keeping the map " + map_), std::string::npos)
      << missing.response.message;

  std::ifstream in(map_, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 1000u);
  // A truncated copy (an interrupted transfer) and one with a flipped byte (a bad disk or
  // transfer) fail validation, each with its reason.
  const std::string truncated = "/tmp/air_hloc_controls_truncated.map";
  std::ofstream(truncated, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  const air_hloc::LoadMap cut = LoadMap(truncated);
  EXPECT_FALSE(cut.response.success);
  EXPECT_NE(cut.response.message.find("truncated"), std::string::npos) << cut.response.message;
  EXPECT_NE(cut.response.message.find("keeping the map " + map_), std::string::npos);
  std::remove(truncated.c_str());
  std::string flipped_bytes = bytes;
  flipped_bytes[flipped_bytes.size() * 2 / 3] ^= 0x5a;
  const std::string flipped = "/tmp/air_hloc_controls_flipped.map";
  std::ofstream(flipped, std::ios::binary) << flipped_bytes;
  const air_hloc::LoadMap corrupt = LoadMap(flipped);
  EXPECT_FALSE(corrupt.response.success);
  EXPECT_NE(corrupt.response.message.find("checksum"), std::string::npos)
      << corrupt.response.message;
  std::remove(flipped.c_str());

  const air_hloc::Relocalise after = Relocalise();
  EXPECT_TRUE(after.response.success) << "the old map must still serve: " << after.response.message;
  EXPECT_EQ(MapCameraCount(), 80) << "the display must still show the old map";
}

TEST_F(ControlsTest, LoadMapSwitchesMapsWithoutAGap) {
  ASSERT_EQ(MapCameraCount(), 80);  // the fixture's 2 x 40 mapping frames
  // ~relocalise keeps answering, and localising, while the new map loads.
  std::atomic<bool> loading{true};
  std::atomic<int> calls{0}, failures{0};
  std::thread client([&] {
    do {
      if (!Relocalise().response.success) ++failures;
      ++calls;
    } while (loading && ros::ok());
  });
  const air_hloc::LoadMap swapped = LoadMap(small_map_);
  loading = false;
  client.join();
  ASSERT_TRUE(swapped.response.success) << swapped.response.message;
  EXPECT_NE(swapped.response.message.find("replacing " + map_), std::string::npos)
      << swapped.response.message;
  EXPECT_GE(calls, 1);
  EXPECT_EQ(failures, 0);
  // The new map is the one in use: its 40 images on the republished display, and
  // ~relocalise localises against it.
  EXPECT_TRUE(test::WaitFor([&] { return MapCameraCount() == 40; }, 10))
      << "~map_cameras still shows " << MapCameraCount() << " cameras";
  const air_hloc::Relocalise on_small = Relocalise();
  EXPECT_TRUE(on_small.response.success) << on_small.response.message;
  // And back, for whatever runs after.
  ASSERT_TRUE(LoadMap(map_).response.success);
  EXPECT_TRUE(test::WaitFor([&] { return MapCameraCount() == 80; }, 10));
}

}  // namespace
}  // namespace air_hloc

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "controls_check");
  ros::AsyncSpinner spinner(2);
  spinner.start();
  return RUN_ALL_TESTS();
}
