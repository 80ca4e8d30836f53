// rostest checker for test/service.test: one-shot relocalisation through ~relocalise.
#include <gtest/gtest.h>
#include <ros/ros.h>

#include <atomic>
#include <limits>
#include <random>
#include <thread>

#include "air_hloc/Relocalise.h"
#include "ros_test_util.h"

namespace air_hloc {
namespace {

class ServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ros::NodeHandle pnh("~");
    std::string dataset;
    pnh.param<std::string>("dataset", dataset, "");
    pnh.param<std::string>("node", node_, "/air_hloc");
    std::string error;
    ASSERT_TRUE(test::LoadQueryFrame(dataset, 3, &frame_, &error)) << error;
    ASSERT_TRUE(ros::service::waitForService(node_ + "/relocalise", ros::Duration(120)))
        << node_ << "/relocalise never appeared";
    client_ = nh_.serviceClient<air_hloc::Relocalise>(node_ + "/relocalise");
  }

  air_hloc::Relocalise Call(const sensor_msgs::Image& image, bool with_camera_info, int k = 0) {
    air_hloc::Relocalise srv;
    srv.request.image = image;
    if (with_camera_info) srv.request.camera_info = frame_.camera_info;
    srv.request.k = k;
    EXPECT_TRUE(client_.call(srv)) << "service call failed";
    printf("relocalise: success=%d message='%s'\n", srv.response.success,
           srv.response.message.c_str());
    return srv;
  }

  ros::NodeHandle nh_;
  std::string node_;
  test::FixtureFrame frame_;
  ros::ServiceClient client_;
};

TEST_F(ServiceTest, InMapImageSucceeds) {
  const air_hloc::Relocalise srv = Call(frame_.image, true);
  ASSERT_TRUE(srv.response.success) << srv.response.message;
  EXPECT_FALSE(srv.response.message.empty());
  EXPECT_GE(srv.response.inliers, 20u);
  EXPECT_GE(srv.response.k_star, 1u);
  EXPECT_GT(srv.response.runtime_ms, 0);
  EXPECT_EQ(srv.response.pose.header.frame_id, "map");
  const Rigid3d map_from_camera = FromPoseMsg(srv.response.pose.pose.pose);
  EXPECT_LT((map_from_camera.translation - frame_.map_from_camera.translation).norm(), 0.10);
  // A covariance in REP-103 order: positive variances on the diagonal.
  for (int i = 0; i < 6; ++i) EXPECT_GT(srv.response.pose.pose.covariance[7 * i], 0) << i;
}

TEST_F(ServiceTest, KOverrideIsHonoured) {
  const air_hloc::Relocalise srv = Call(frame_.image, true, 2);
  EXPECT_LE(srv.response.k_star, 2u);
}

TEST_F(ServiceTest, KOverrideIsBounded) {
  // 2^32 - 1 was -1 as an int and silently ignored; k up to relocalise_max_k is clamped to
  // the map's images and localises.
  air_hloc::Relocalise srv;
  srv.request.image = frame_.image;
  srv.request.camera_info = frame_.camera_info;
  srv.request.k = std::numeric_limits<uint32_t>::max();
  ASSERT_TRUE(client_.call(srv));
  EXPECT_FALSE(srv.response.success);
  EXPECT_NE(srv.response.message.find("relocalise_max_k"), std::string::npos)
      << srv.response.message;
  srv.request.k = 100;  // the default relocalise_max_k, above the fixture map's images
  ASSERT_TRUE(client_.call(srv));
  EXPECT_TRUE(srv.response.success) << srv.response.message;
}

TEST_F(ServiceTest, BlankImageFailsWithMessage) {
  const sensor_msgs::Image blank =
      MatToImage(cv::Mat(frame_.mat.size(), CV_8UC3, cv::Scalar(0, 0, 0)), "camera_optical");
  const air_hloc::Relocalise srv = Call(blank, true);
  EXPECT_FALSE(srv.response.success);
  EXPECT_FALSE(srv.response.message.empty());
}

TEST_F(ServiceTest, NoiseImageFailsWithMessage) {
  cv::Mat noise(frame_.mat.size(), CV_8UC3);
  cv::randu(noise, cv::Scalar::all(0), cv::Scalar::all(255));
  const air_hloc::Relocalise srv = Call(MatToImage(noise, "camera_optical"), true);
  EXPECT_FALSE(srv.response.success) << srv.response.message;
  EXPECT_FALSE(srv.response.message.empty());
}

TEST_F(ServiceTest, EmptyRequestUsesTheNextFrame) {
  ros::Publisher image_pub = nh_.advertise<sensor_msgs::Image>("/camera/image_raw", 1);
  ros::Publisher info_pub = nh_.advertise<sensor_msgs::CameraInfo>("/camera/camera_info", 1);
  ASSERT_TRUE(test::WaitFor(
      [&] { return image_pub.getNumSubscribers() > 0 && info_pub.getNumSubscribers() > 0; }, 20));
  std::atomic<bool> stop{false};
  std::thread camera([&] {
    while (!stop && ros::ok()) {
      sensor_msgs::CameraInfo info = frame_.camera_info;
      sensor_msgs::Image image = frame_.image;
      info.header.stamp = image.header.stamp = ros::Time::now();
      info_pub.publish(info);
      ros::WallDuration(0.05).sleep();
      image_pub.publish(image);
      ros::WallDuration(0.25).sleep();
    }
  });
  const air_hloc::Relocalise srv = Call(sensor_msgs::Image(), false);
  stop = true;
  camera.join();
  EXPECT_TRUE(srv.response.success) << srv.response.message;
  EXPECT_FALSE(srv.response.pose.header.stamp.isZero());  // the frame's stamp

  // No frame coming: the request times out (relocalise_timeout) with a message.
  const air_hloc::Relocalise none = Call(sensor_msgs::Image(), false);
  EXPECT_FALSE(none.response.success);
  EXPECT_NE(none.response.message.find("no usable image"), std::string::npos)
      << none.response.message;
}

TEST_F(ServiceTest, WrongSizeImageFailsWithMessage) {
  const sensor_msgs::Image small =
      MatToImage(cv::Mat(32, 32, CV_8UC3, cv::Scalar(9, 9, 9)), "camera_optical");
  const air_hloc::Relocalise srv = Call(small, true);
  EXPECT_FALSE(srv.response.success);
  EXPECT_NE(srv.response.message.find("does not match"), std::string::npos) << srv.response.message;
}

}  // namespace
}  // namespace air_hloc

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "service_check");
  ros::AsyncSpinner spinner(2);
  spinner.start();
  return RUN_ALL_TESTS();
}
