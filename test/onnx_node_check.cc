// rostest checker for test/onnx_node.test: the node localises through the generated ONNX
// models (dense or sparse local features, ONNX global descriptor), and its start-up
// refuses a model that is not the map's, naming both digests.
#include <gtest/gtest.h>
#include <ros/ros.h>

#include <string>

#include "air_hloc/Relocalise.h"
#include "air_hloc/features/backend.h"
#include "air_hloc/ros/node.h"
#include "ros_test_util.h"

namespace air_hloc {
namespace {

std::string Param(const std::string& name) {
  std::string value;
  ros::NodeHandle("~").param<std::string>(name, value, "");
  return value;
}

class OnnxNodeTest : public ::testing::TestWithParam<const char*> {};

// Every third of the fixture's 24 query frames through ~relocalise.
TEST_P(OnnxNodeTest, QueryFramesLocaliseNearTheGroundTruth) {
  const std::string service = std::string(GetParam()) + "/relocalise";
  ASSERT_TRUE(ros::service::waitForService(service, ros::Duration(60)))
      << service << " never appeared";
  ros::NodeHandle nh;
  ros::ServiceClient client = nh.serviceClient<air_hloc::Relocalise>(service);
  int frames = 0, good = 0;
  for (int i = 0; i < 24; i += 3, ++frames) {
    test::FixtureFrame frame;
    std::string error;
    ASSERT_TRUE(test::LoadQueryFrame(Param("dataset"), i, &frame, &error)) << error;
    air_hloc::Relocalise srv;
    srv.request.image = frame.image;
    srv.request.camera_info = frame.camera_info;
    ASSERT_TRUE(client.call(srv)) << service << " call failed";
    const Rigid3d map_from_camera = FromPoseMsg(srv.response.pose.pose.pose);
    const double error_m = (map_from_camera.translation - frame.map_from_camera.translation).norm();
    std::printf("%s frame %d: success=%d, %.3f m, %u inliers, %.0f ms: %s\n", GetParam(), i,
                srv.response.success, srv.response.success ? error_m : -1.0, srv.response.inliers,
                srv.response.runtime_ms, srv.response.message.c_str());
    good += srv.response.success && error_m < 0.10;
  }
  EXPECT_GE(good, frames - 1) << good << " of " << frames << " within 10 cm";
}

INSTANTIATE_TEST_SUITE_P(Backends, OnnxNodeTest,
                         ::testing::Values("/air_hloc_dense", "/air_hloc_sparse"));

// LocaliserNode::Start, which air_hloc_node runs, with the map's model replaced by another.
std::string StartError(const std::string& ns, const std::string& local_model) {
  ros::NodeHandle private_nh("~" + ns);
  private_nh.setParam("map_path", Param("dense_map"));
  private_nh.setParam("local_model", local_model);
  private_nh.setParam("global_model", Param("models") + "/global.onnx");
  std::string error;
  const std::unique_ptr<LocaliserNode> node =
      LocaliserNode::Start(ros::NodeHandle(), private_nh, &error);
  EXPECT_EQ(node, nullptr) << "the node started with local_model " << local_model;
  return error;
}

TEST(OnnxNodeStartTest, AModelThatIsNotTheMapsIsRefused) {
  const std::string sparse = Param("models") + "/sparse.onnx";
  std::string map_sha, other_sha, error;
  ASSERT_TRUE(FileSha256(Param("models") + "/dense.onnx", &map_sha, &error)) << error;
  ASSERT_TRUE(FileSha256(sparse, &other_sha, &error)) << error;
  error = StartError("wrong_model", sparse);
  EXPECT_EQ(error.rfind("cannot start: ", 0), 0u) << error;
  EXPECT_NE(error.find("the local features model " + sparse + " (SHA-256 " + other_sha +
                       ") is not the one the map was built with (SHA-256 " + map_sha + ")"),
            std::string::npos)
      << error;
  error = StartError("no_model", "");
  EXPECT_NE(error.find("the map's local features come from an ONNX model (SHA-256 " + map_sha +
                       "): give that model (--local-model in the tools, ~local_model in the node)"),
            std::string::npos)
      << error;
}

}  // namespace
}  // namespace air_hloc

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "onnx_node_check");
  ros::AsyncSpinner spinner(2);
  spinner.start();
  return RUN_ALL_TESTS();
}
