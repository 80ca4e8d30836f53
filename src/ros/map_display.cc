#include "air_hloc/ros/map_display.h"

#include <sensor_msgs/point_cloud2_iterator.h>

#include <algorithm>
#include <array>

namespace air_hloc {
namespace {

geometry_msgs::Point ToPoint(const Eigen::Vector3d& p) {
  geometry_msgs::Point point;
  point.x = p.x();
  point.y = p.y();
  point.z = p.z();
  return point;
}

}  // namespace

sensor_msgs::PointCloud2 MapPointsToCloud(const Map& map, int max_points,
                                          const std::string& frame_id) {
  const size_t total = map.points3d.size();
  const size_t count = std::min(total, static_cast<size_t>(std::max(max_points, 0)));
  sensor_msgs::PointCloud2 cloud;
  cloud.header.frame_id = frame_id;
  sensor_msgs::PointCloud2Modifier modifier(cloud);
  modifier.setPointCloud2FieldsByString(1, "xyz");
  modifier.resize(count);
  sensor_msgs::PointCloud2Iterator<float> x(cloud, "x"), y(cloud, "y"), z(cloud, "z");
  for (size_t i = 0; i < count; ++i, ++x, ++y, ++z) {
    // i * total / count spreads the picks evenly over the whole map.
    const Eigen::Vector3d& p = map.points3d[i * total / count].xyz;
    *x = static_cast<float>(p.x());
    *y = static_cast<float>(p.y());
    *z = static_cast<float>(p.z());
  }
  return cloud;
}

visualization_msgs::MarkerArray MapCamerasToMarkers(const Map& map, double scale,
                                                    const std::string& frame_id) {
  visualization_msgs::MarkerArray markers;
  visualization_msgs::Marker clear;
  clear.header.frame_id = frame_id;
  clear.action = visualization_msgs::Marker::DELETEALL;
  markers.markers.push_back(clear);

  visualization_msgs::Marker lines;
  lines.header.frame_id = frame_id;
  lines.ns = "map_cameras";
  lines.id = 0;
  lines.type = visualization_msgs::Marker::LINE_LIST;
  lines.action = visualization_msgs::Marker::ADD;
  lines.pose.orientation.w = 1;
  lines.scale.x = 0.02 * scale;  // line width
  lines.color.r = 0.1f;
  lines.color.g = 0.6f;
  lines.color.b = 1.0f;
  lines.color.a = 1.0f;
  for (const MapImage& image : map.images) {
    const Camera& camera = map.cameras.at(image.camera_id);
    const Rigid3d map_from_camera = image.cam_from_world.Inverse();
    const std::array<Eigen::Vector2d, 4> pixels = {
        Eigen::Vector2d(0, 0), Eigen::Vector2d(camera.width, 0),
        Eigen::Vector2d(camera.width, camera.height), Eigen::Vector2d(0, camera.height)};
    std::array<Eigen::Vector3d, 4> corners;
    const Eigen::Matrix3d k_inverse = camera.K().inverse();
    for (int c = 0; c < 4; ++c) {
      corners[c] = map_from_camera * (scale * (k_inverse * pixels[c].homogeneous()));
    }
    const geometry_msgs::Point apex = ToPoint(map_from_camera.translation);
    for (int c = 0; c < 4; ++c) {
      lines.points.push_back(apex);
      lines.points.push_back(ToPoint(corners[c]));
      lines.points.push_back(ToPoint(corners[c]));
      lines.points.push_back(ToPoint(corners[(c + 1) % 4]));
    }
  }
  if (!lines.points.empty()) markers.markers.push_back(lines);
  return markers;
}

}  // namespace air_hloc
