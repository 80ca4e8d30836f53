// rostest checker for test/startup.test: ~relocalise appears only after the node's image
// and camera_info subscriptions and its publishers are registered with the master. A call
// that arrived before them would read subscribers still being set up on another thread.
#include <gtest/gtest.h>
#include <ros/ros.h>

#include <algorithm>
#include <string>
#include <vector>

#include "air_hloc/Relocalise.h"

namespace air_hloc {
namespace {

// Topics (of the master's system state) on which `node` is a subscriber (which = 1) or a
// publisher (which = 0).
std::vector<std::string> TopicsOf(const std::string& node, int which) {
  XmlRpc::XmlRpcValue request, response, payload;
  request[0] = ros::this_node::getName();
  std::vector<std::string> topics;
  if (!ros::master::execute("getSystemState", request, response, payload, false)) return topics;
  XmlRpc::XmlRpcValue& list = payload[which];
  for (int i = 0; i < list.size(); ++i) {
    for (int j = 0; j < list[i][1].size(); ++j) {
      if (static_cast<std::string>(list[i][1][j]) == node)
        topics.push_back(static_cast<std::string>(list[i][0]));
    }
  }
  return topics;
}

bool Contains(const std::vector<std::string>& v, const std::string& s) {
  return std::find(v.begin(), v.end(), s) != v.end();
}

TEST(Startup, TheServiceAppearsOnlyAfterTheSubscriptions) {
  const std::string node = "/air_hloc";
  const std::string service = node + "/relocalise";
  // The node starts 3 s late: the service must be seen absent first, or the order is not
  // observed at all.
  ASSERT_FALSE(ros::service::exists(service, false)) << "the node came up before the checker";
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(90);
  while (!ros::service::exists(service, false)) {
    ASSERT_LT(ros::WallTime::now(), deadline) << service << " never appeared";
    ros::WallDuration(0.001).sleep();
  }
  // Read at once, before the node could register anything late.
  const std::vector<std::string> subscribed = TopicsOf(node, 1);
  const std::vector<std::string> published = TopicsOf(node, 0);
  EXPECT_TRUE(Contains(subscribed, "/camera/image_raw")) << "no image subscription yet";
  EXPECT_TRUE(Contains(subscribed, "/camera/camera_info")) << "no camera_info subscription yet";
  EXPECT_TRUE(Contains(published, node + "/pose"));
  EXPECT_TRUE(Contains(published, node + "/result"));

  // A call right away is answered (no frame yet: after relocalise_timeout, with a reason).
  ros::NodeHandle nh;
  ros::ServiceClient client = nh.serviceClient<air_hloc::Relocalise>(service);
  air_hloc::Relocalise srv;
  ASSERT_TRUE(client.call(srv));
  EXPECT_FALSE(srv.response.success);
  EXPECT_FALSE(srv.response.message.empty());
}

}  // namespace
}  // namespace air_hloc

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "startup_check");
  ros::AsyncSpinner spinner(1);
  spinner.start();
  return RUN_ALL_TESTS();
}
