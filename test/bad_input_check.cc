// rostest checker for test/bad_input.test: feeds air_hloc_node bad input and checks that it
// says so on /rosout, keeps running and still answers afterwards. No tf is published in
// this test, so a localised frame also exercises the missing-tf path.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <rosgraph_msgs/Log.h>
#include <sensor_msgs/image_encodings.h>
#include <sys/wait.h>
#include <tf2_ros/buffer.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <mutex>
#include <thread>
#include <vector>

#include "air_hloc/LocalisationResult.h"
#include "air_hloc/Relocalise.h"
#include "air_hloc/ros/tf_bridge.h"
#include "ros_test_util.h"

namespace air_hloc {
namespace {

class BadInputTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    ros::NodeHandle pnh("~");
    std::string dataset;
    pnh.param<std::string>("dataset", dataset, "");
    pnh.param<std::string>("node", node_, "/air_hloc");
    std::string error;
    ASSERT_TRUE(test::LoadQueryFrame(dataset, 5, &frame_, &error)) << error;
    ros::NodeHandle nh;
    rosout_sub_ = nh.subscribe("/rosout", 1000, &BadInputTest::OnLog);
    result_sub_ = nh.subscribe(node_ + "/result", 10, &BadInputTest::OnResult);
    diagnostics_sub_ = nh.subscribe("/diagnostics", 10, &BadInputTest::OnDiagnostics);
    image_pub_ = nh.advertise<sensor_msgs::Image>("/camera/image_raw", 1);
    info_pub_ = nh.advertise<sensor_msgs::CameraInfo>("/camera/camera_info", 1);
    ASSERT_TRUE(ros::service::waitForService(node_ + "/relocalise", ros::Duration(120)));
    ASSERT_TRUE(test::WaitFor(
        [] {
          return image_pub_.getNumSubscribers() > 0 && info_pub_.getNumSubscribers() > 0 &&
                 rosout_sub_.getNumPublishers() > 0 && result_sub_.getNumPublishers() > 0;
        },
        30));
    ros::WallDuration(0.5).sleep();  // the node's side of the connections
  }
  static void OnLog(const rosgraph_msgs::LogConstPtr& m) {
    if (m->name != node_ || m->level < rosgraph_msgs::Log::WARN) return;
    std::lock_guard<std::mutex> lock(mutex_);
    warnings_.push_back(m->msg);
  }
  static void OnResult(const air_hloc::LocalisationResultConstPtr& m) {
    std::lock_guard<std::mutex> lock(mutex_);
    results_.push_back(*m);
  }
  static void OnDiagnostics(const diagnostic_msgs::DiagnosticArrayConstPtr& m) {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& s : m->status) {
      if (s.name.find("localisation") != std::string::npos) diagnostics_.push_back(s);
    }
  }
  static void TearDownTestSuite() {
    rosout_sub_.shutdown();
    result_sub_.shutdown();
    diagnostics_sub_.shutdown();
    image_pub_.shutdown();
    info_pub_.shutdown();
  }

  // Waits for a warning from the node containing `needle`.
  static bool Warned(const std::string& needle, double timeout = 10) {
    return test::WaitFor(
        [&] {
          std::lock_guard<std::mutex> lock(mutex_);
          for (const std::string& w : warnings_) {
            if (w.find(needle) != std::string::npos) return true;
          }
          return false;
        },
        timeout);
  }
  static std::string AllWarnings() {
    std::lock_guard<std::mutex> lock(mutex_);
    std::string all;
    for (const std::string& w : warnings_) all += "  " + w + "\n";
    return all;
  }
  static void PublishInfo() {
    sensor_msgs::CameraInfo info = frame_.camera_info;
    info.header.stamp = ros::Time::now();
    info_pub_.publish(info);
    ros::WallDuration(0.2).sleep();
  }
  static sensor_msgs::Image Stamped(sensor_msgs::Image image, const ros::Time& t) {
    image.header.stamp = t;
    return image;
  }
  // Waits for a ~result of the image stamped `stamp` (a successful one if need_success).
  static bool GotResult(const ros::Time& stamp, bool need_success = false) {
    return test::WaitFor(
        [&] {
          std::lock_guard<std::mutex> lock(mutex_);
          for (const auto& r : results_) {
            if (r.header.stamp == stamp && (r.success || !need_success)) return true;
          }
          return false;
        },
        20);
  }
  static bool NodeAnswers() {
    air_hloc::Relocalise srv;
    srv.request.image = frame_.image;
    srv.request.camera_info = frame_.camera_info;
    return ros::service::call(node_ + "/relocalise", srv) && srv.response.success;
  }

  static std::string node_;
  static test::FixtureFrame frame_;
  static std::mutex mutex_;
  static std::vector<std::string> warnings_;
  static std::vector<air_hloc::LocalisationResult> results_;
  static std::vector<diagnostic_msgs::DiagnosticStatus> diagnostics_;
  static ros::Subscriber rosout_sub_, result_sub_, diagnostics_sub_;
  static ros::Publisher image_pub_, info_pub_;
};

std::string BadInputTest::node_;
test::FixtureFrame BadInputTest::frame_;
std::mutex BadInputTest::mutex_;
std::vector<std::string> BadInputTest::warnings_;
std::vector<air_hloc::LocalisationResult> BadInputTest::results_;
std::vector<diagnostic_msgs::DiagnosticStatus> BadInputTest::diagnostics_;
ros::Subscriber BadInputTest::rosout_sub_, BadInputTest::result_sub_,
    BadInputTest::diagnostics_sub_;
ros::Publisher BadInputTest::image_pub_, BadInputTest::info_pub_;

// The tests run in this order; each leaves the node in use for the next.
TEST_F(BadInputTest, ImagesBeforeCameraInfo) {
  // The node holds one image for the first camera_info (they race on separate
  // connections); the ones after it are dropped with a warning.
  for (int i = 0; i < 3; ++i) {
    image_pub_.publish(Stamped(frame_.image, ros::Time::now()));
    ros::WallDuration(0.1).sleep();
  }
  EXPECT_TRUE(Warned("no camera_info")) << AllWarnings();
  EXPECT_TRUE(NodeAnswers());
}

TEST_F(BadInputTest, UnsupportedEncoding) {
  PublishInfo();
  sensor_msgs::Image depth;
  depth.header.frame_id = "camera_optical";
  depth.header.stamp = ros::Time::now();
  depth.width = frame_.image.width;
  depth.height = frame_.image.height;
  depth.encoding = sensor_msgs::image_encodings::TYPE_32FC1;
  depth.step = depth.width * 4;
  depth.data.assign(depth.step * depth.height, 0);
  image_pub_.publish(depth);
  EXPECT_TRUE(Warned("32FC1")) << AllWarnings();
  EXPECT_TRUE(NodeAnswers());
}

TEST_F(BadInputTest, SizeNotMatchingCameraInfo) {
  PublishInfo();
  image_pub_.publish(
      Stamped(MatToImage(cv::Mat(60, 80, CV_8UC3, cv::Scalar(1, 2, 3)), "camera_optical"),
              ros::Time::now()));
  EXPECT_TRUE(Warned("does not match camera_info")) << AllWarnings();
  EXPECT_TRUE(NodeAnswers());
}

TEST_F(BadInputTest, MissingTfIsReportedAndNotGated) {
  PublishInfo();
  const ros::Time stamp = ros::Time::now();
  image_pub_.publish(Stamped(frame_.image, stamp));
  ASSERT_TRUE(GotResult(stamp));
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto& r = results_.back();
    EXPECT_TRUE(r.success) << r.message;
    EXPECT_FALSE(r.corrected);  // nobody publishes odom->camera_optical here
    // Nothing to gate against: accepted alone only when as confident as a first correction.
    EXPECT_NE(r.status_reason.find("no VIO pose to gate against"), std::string::npos)
        << r.status_reason;
    EXPECT_NE(r.status, air_hloc::LocalisationResult::STATUS_CANDIDATE);
  }
  EXPECT_TRUE(Warned("no map->odom correction")) << AllWarnings();
  // The diagnostic says why, too.
  EXPECT_TRUE(test::WaitFor(
      [] {
        std::lock_guard<std::mutex> lock(mutex_);
        return !diagnostics_.empty() &&
               diagnostics_.back().level == diagnostic_msgs::DiagnosticStatus::WARN &&
               diagnostics_.back().message.find("correction") != std::string::npos;
      },
      10));
}

TEST_F(BadInputTest, StampJitterBackDoesNotReset) {
  // Two publishers or a jittery driver: 1 ms back is not a looping bag, and cleared the
  // tf buffer and the correction.
  PublishInfo();
  const ros::Time t = ros::Time::now();
  image_pub_.publish(Stamped(frame_.image, t));
  ros::WallDuration(0.3).sleep();
  image_pub_.publish(Stamped(frame_.image, t - ros::Duration(0.001)));
  EXPECT_FALSE(Warned("went backwards", 2.0)) << AllWarnings();
}

TEST_F(BadInputTest, StampsGoingBackwards) {
  PublishInfo();
  image_pub_.publish(Stamped(frame_.image, ros::Time::now() - ros::Duration(100)));
  EXPECT_TRUE(Warned("went backwards")) << AllWarnings();
  // And it keeps localising live frames after the reset.
  PublishInfo();
  const ros::Time stamp = ros::Time::now();
  image_pub_.publish(Stamped(frame_.image, stamp));
  EXPECT_TRUE(GotResult(stamp, true));
}

TEST_F(BadInputTest, StampsMoreThan2To31SecondsApart) {
  // ros::Time differences beyond 2^31 s throw: in the max_rate check (max_rate is set by
  // the launch file), the delay and the diagnostics they ended the node.
  PublishInfo();
  image_pub_.publish(Stamped(frame_.image, ros::Time::now()));
  ros::WallDuration(0.3).sleep();
  const ros::Time far(4000000000u, 0);
  image_pub_.publish(Stamped(frame_.image, far));
  EXPECT_TRUE(GotResult(far));
  ros::WallDuration(1.0).sleep();  // a diagnostics update with the far success
  image_pub_.publish(Stamped(frame_.image, ros::Time::now()));  // and back
  EXPECT_TRUE(Warned("went backwards from 4000000000")) << AllWarnings();
  EXPECT_TRUE(NodeAnswers());
}

TEST_F(BadInputTest, CorrectionFromBeforeAResetIsDropped) {
  // A pose in flight must not reinstall an old-timeline correction after a Reset. A bridge
  // of our own (publishing nothing), its lookup waiting for tf while Reset comes.
  ros::NodeHandle nh;
  tf2_ros::Buffer buffer(ros::Duration(10));
  TfBridgeOptions options;
  options.publish_tf = false;
  options.tf_timeout = 5.0;
  TfBridge bridge(nh, options, &buffer);
  const uint64_t before = bridge.Timeline();
  GateInput pose;
  pose.confidence = 1;
  CorrectionVerdict stale;
  std::thread in_flight(
      [&] { stale = bridge.Gate(pose, "probe_camera", ros::Time(10), before, true); });
  ros::WallDuration(0.3).sleep();
  bridge.Reset();
  geometry_msgs::TransformStamped odom_from_camera;
  odom_from_camera.header.frame_id = "odom";
  odom_from_camera.child_frame_id = "probe_camera";
  odom_from_camera.transform.rotation.w = 1;
  ASSERT_TRUE(buffer.setTransform(odom_from_camera, "test", true));
  in_flight.join();
  EXPECT_EQ(stale.status, CorrectionVerdict::kRejected);
  EXPECT_FALSE(stale.corrected);
  EXPECT_NE(stale.reason.find("jumped back"), std::string::npos) << stale.reason;
  EXPECT_FALSE(bridge.HasCorrection());
  // On the current timeline the same pose is installed.
  const CorrectionVerdict current =
      bridge.Gate(pose, "probe_camera", ros::Time(10), bridge.Timeline(), true);
  EXPECT_TRUE(current.corrected) << current.reason;
  EXPECT_TRUE(bridge.HasCorrection());
}

TEST_F(BadInputTest, MissingTransportPluginEndsTheNodeCleanly) {
  // A node started with a transport whose plugin is not installed: image_transport throws
  // in the constructor, which ended in std::terminate while the worker thread ran.
  ros::NodeHandle pnh("~");
  std::string map;
  pnh.param<std::string>("map", map, "");
  ASSERT_FALSE(map.empty());
  // The node's binary lies next to this checker's (catkin's devel/lib/air_hloc).
  char self[4096] = {0};
  ASSERT_GT(readlink("/proc/self/exe", self, sizeof(self) - 1), 0);
  const std::string node = std::filesystem::path(self).parent_path().string() + "/air_hloc_node";
  const std::string command = "timeout 60 " + node + " __name:=air_hloc_probe _map_path:=" + map +
                              " _image_transport:=no_such_transport 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  char buf[512];
  while (fgets(buf, sizeof(buf), pipe) != nullptr) output += buf;
  const int status = pclose(pipe);
  ASSERT_TRUE(WIFEXITED(status)) << output;
  EXPECT_EQ(WEXITSTATUS(status), 1) << output;
  EXPECT_NE(output.find("cannot start"), std::string::npos) << output;
  EXPECT_NE(output.find("no plugin for 'no_such_transport'"), std::string::npos) << output;
  EXPECT_EQ(output.find("terminate"), std::string::npos) << output;
}

TEST_F(BadInputTest, NodeStillAliveAndAnswering) {
  std::vector<std::string> nodes;
  ASSERT_TRUE(ros::master::getNodes(nodes));
  EXPECT_NE(std::find(nodes.begin(), nodes.end(), node_), nodes.end());
  EXPECT_TRUE(NodeAnswers());
}

}  // namespace
}  // namespace air_hloc

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "bad_input_check");
  ros::AsyncSpinner spinner(2);
  spinner.start();
  return RUN_ALL_TESTS();
}
