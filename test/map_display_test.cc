#include "air_hloc/ros/map_display.h"

#include <gtest/gtest.h>
#include <sensor_msgs/point_cloud2_iterator.h>

#include <fstream>
#include <iterator>
#include <string>

namespace air_hloc {
namespace {

Map TestMap(int num_points) {
  Map map;
  map.cameras.push_back(Camera::Pinhole(640, 480, 500, 500, 320, 240));
  for (int i = 0; i < num_points; ++i) {
    MapPoint p;
    p.xyz = Eigen::Vector3d(i, 2.0 * i, -i);
    map.points3d.push_back(p);
  }
  MapImage image;
  image.camera_id = 0;
  // Camera centre at (1, 2, 3), looking along map x (optical z = map x).
  Eigen::Matrix3d map_from_camera_r;
  map_from_camera_r.col(0) = Eigen::Vector3d(0, -1, 0);
  map_from_camera_r.col(1) = Eigen::Vector3d(0, 0, -1);
  map_from_camera_r.col(2) = Eigen::Vector3d(1, 0, 0);
  image.cam_from_world =
      Rigid3d(Eigen::Quaterniond(map_from_camera_r), Eigen::Vector3d(1, 2, 3)).Inverse();
  map.images.push_back(image);
  map.images.push_back(image);
  return map;
}

TEST(MapDisplay, CloudIsAnEvenSubsample) {
  const Map map = TestMap(1000);
  const sensor_msgs::PointCloud2 cloud = MapPointsToCloud(map, 100, "map");
  EXPECT_EQ(cloud.header.frame_id, "map");
  ASSERT_EQ(cloud.width * cloud.height, 100u);
  sensor_msgs::PointCloud2ConstIterator<float> x(cloud, "x"), y(cloud, "y"), z(cloud, "z");
  for (int i = 0; i < 100; ++i, ++x, ++y, ++z) {
    // Every 10th point: the subsample spans the whole map, not its first tenth.
    EXPECT_EQ(*x, 10.0f * i);
    EXPECT_EQ(*y, 20.0f * i);
    EXPECT_EQ(*z, -10.0f * i);
  }
  EXPECT_EQ(MapPointsToCloud(map, 5000, "map").width, 1000u);  // all when fewer
  EXPECT_EQ(MapPointsToCloud(TestMap(0), 100, "map").width, 0u);
}

TEST(MapDisplay, FrustumsStartAtTheCameraCentres) {
  const Map map = TestMap(0);
  const visualization_msgs::MarkerArray markers = MapCamerasToMarkers(map, 0.5, "map");
  ASSERT_EQ(markers.markers.size(), 2u);
  EXPECT_EQ(markers.markers[0].action, visualization_msgs::Marker::DELETEALL);
  const visualization_msgs::Marker& lines = markers.markers[1];
  EXPECT_EQ(lines.type, visualization_msgs::Marker::LINE_LIST);
  EXPECT_EQ(lines.header.frame_id, "map");
  ASSERT_EQ(lines.points.size(), 2u * 16u);
  // The apex is the camera centre; the image corners lie 0.5 m ahead along map x, the
  // top-left one (pixel 0, 0) left (+y) and up (+z) of the axis.
  EXPECT_DOUBLE_EQ(lines.points[0].x, 1);
  EXPECT_DOUBLE_EQ(lines.points[0].y, 2);
  EXPECT_DOUBLE_EQ(lines.points[0].z, 3);
  EXPECT_NEAR(lines.points[1].x, 1.5, 1e-12);
  EXPECT_NEAR(lines.points[1].y, 2 + 0.5 * 320 / 500.0, 1e-12);
  EXPECT_NEAR(lines.points[1].z, 3 + 0.5 * 240 / 500.0, 1e-12);
}

TEST(MapDisplay, RvizConfigShowsTheNodesTopics) {
  std::ifstream in(std::string(AIR_HLOC_SOURCE_DIR) + "/rviz/air_hloc.rviz");
  ASSERT_TRUE(in.good());
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (const char* needle : {"Topic: /air_hloc/map_points", "Marker Topic: /air_hloc/map_cameras",
                             "Topic: /air_hloc/pose", "Topic: /initialpose", "Fixed Frame: map"}) {
    EXPECT_NE(text.find(needle), std::string::npos) << needle;
  }
}

}  // namespace
}  // namespace air_hloc
