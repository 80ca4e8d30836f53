// rostest checker for test/replay.test: the fixture bag is replayed through air_hloc_node;
// this node records the results and tf, then compares the corrected camera pose
// (map->odom->base_link->camera_optical through tf) with the ground truth at every frame.
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <std_srvs/Empty.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <mutex>
#include <sstream>
#include <vector>

#include "air_hloc/LocalisationResult.h"
#include "air_hloc/ros/tf_bridge.h"
#include "ros_test_util.h"

namespace air_hloc {
namespace {

struct GroundTruth {
  ros::Time stamp;
  Rigid3d map_from_camera;
};

// Reads the side file of air_hloc_make_bag: stamp, sequence, image, tx ty tz qx qy qz qw, ...
bool ReadGroundTruth(const std::string& path, std::vector<GroundTruth>* out) {
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) f.push_back(cell);
    if (f.size() < 10) return false;
    GroundTruth gt;
    gt.stamp = ros::Time(std::stod(f[0]));
    gt.map_from_camera.translation =
        Eigen::Vector3d(std::stod(f[3]), std::stod(f[4]), std::stod(f[5]));
    gt.map_from_camera.rotation =
        Eigen::Quaterniond(std::stod(f[9]), std::stod(f[6]), std::stod(f[7]), std::stod(f[8]))
            .normalized();
    out->push_back(gt);
  }
  return !out->empty();
}

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

double RotationDeg(const Rigid3d& a, const Rigid3d& b) {
  return a.rotation.angularDistance(b.rotation) * 180 / M_PI;
}

bool Ready(std_srvs::Empty::Request&, std_srvs::Empty::Response&) { return true; }

TEST(Replay, CorrectedPoseBeatsDriftingVio) {
  ros::NodeHandle nh;
  ros::NodeHandle pnh("~");
  std::string csv, node, camera_frame;
  pnh.param<std::string>("ground_truth_csv", csv, "");
  pnh.param<std::string>("node", node, "/air_hloc");
  pnh.param<std::string>("camera_frame", camera_frame, "camera_optical");
  double min_fraction, max_position, max_rotation, timeout;
  pnh.param("min_localised_fraction", min_fraction, 0.8);
  pnh.param("max_median_position_error", max_position, 0.10);
  pnh.param("max_median_rotation_error_deg", max_rotation, 2.0);
  pnh.param("timeout", timeout, 200.0);
  std::vector<GroundTruth> truth;
  ASSERT_TRUE(ReadGroundTruth(csv, &truth)) << "cannot read ground truth " << csv;

  tf2_ros::Buffer buffer(ros::Duration(3600));
  tf2_ros::TransformListener listener(buffer, nh);
  std::mutex mutex;
  std::vector<air_hloc::LocalisationResult> results;
  ros::WallTime last_result = ros::WallTime::now();
  ros::Subscriber sub = nh.subscribe<air_hloc::LocalisationResult>(
      node + "/result", 100, [&](const air_hloc::LocalisationResultConstPtr& msg) {
        std::lock_guard<std::mutex> lock(mutex);
        results.push_back(*msg);
        last_result = ros::WallTime::now();
      });
  // The player waits for this service: everything above is subscribed by then.
  ros::ServiceServer ready = pnh.advertiseService("ready", &Ready);

  // The bag is over once simulated time reaches the last frame (rosbag's /clock stops just
  // short of it), or once the clock, having passed the first frame, stands still for 5 s:
  // a player that falls behind on a busy machine publishes the last frames without the
  // clock ticks between them. Then give the node a moment to finish the frame in hand.
  const ros::Time last_stamp = truth.back().stamp - ros::Duration(0.05);
  ros::Time seen = ros::Time::now();
  ros::WallTime seen_at = ros::WallTime::now();
  ASSERT_TRUE(test::WaitFor(
      [&] {
        const ros::Time now = ros::Time::now();
        if (now >= last_stamp) return true;
        if (now != seen) {
          seen = now;
          seen_at = ros::WallTime::now();
          return false;
        }
        return now >= truth.front().stamp && (ros::WallTime::now() - seen_at).toSec() > 5.0;
      },
      timeout))
      << "the bag did not play to its end (sim time " << ros::Time::now() << ")";
  test::WaitFor(
      [&] {
        std::lock_guard<std::mutex> lock(mutex);
        return (ros::WallTime::now() - last_result).toSec() > 3.0;
      },
      30.0);

  std::lock_guard<std::mutex> lock(mutex);
  int localised = 0;
  std::vector<double> delays;
  for (const auto& r : results) {
    if (r.success) ++localised;
    delays.push_back(r.delay_ms);
  }
  std::vector<double> position, rotation, vio_position, vio_rotation;
  for (const GroundTruth& gt : truth) {
    Rigid3d map_from_camera, odom_from_camera;
    std::string error;
    if (LookupRigid(buffer, "map", camera_frame, gt.stamp, ros::Duration(0), &map_from_camera,
                    &error)) {
      position.push_back((map_from_camera.translation - gt.map_from_camera.translation).norm());
      rotation.push_back(RotationDeg(map_from_camera, gt.map_from_camera));
    }
    if (!LookupRigid(buffer, "odom", camera_frame, gt.stamp, ros::Duration(0), &odom_from_camera,
                     &error)) {
      printf("no VIO pose at %.3f: %s\n", gt.stamp.toSec(), error.c_str());
      continue;
    }
    // The simulated VIO starts at the true pose, so its odom frame is where map would be.
    vio_position.push_back((odom_from_camera.translation - gt.map_from_camera.translation).norm());
    vio_rotation.push_back(RotationDeg(odom_from_camera, gt.map_from_camera));
  }
  const double fraction = static_cast<double>(localised) / truth.size();
  printf(
      "replay: %zu frames, %zu results, %d localised (%.0f%%), %zu with a correction; "
      "median error corrected %.4f m / %.3f deg, VIO %.4f m / %.3f deg; median delay %.0f ms\n",
      truth.size(), results.size(), localised, 100 * fraction, position.size(), Median(position),
      Median(rotation), Median(vio_position), Median(vio_rotation), Median(delays));
  RecordProperty("localised_fraction", std::to_string(fraction));
  RecordProperty("corrected_median_position_m", std::to_string(Median(position)));
  RecordProperty("vio_median_position_m", std::to_string(Median(vio_position)));

  EXPECT_GE(fraction, min_fraction);
  ASSERT_GE(vio_position.size(), truth.size() * 9 / 10) << "the checker missed the bag's tf";
  ASSERT_GE(position.size(), truth.size() / 2) << "too few frames with a map->odom correction";
  EXPECT_LE(Median(position), max_position);
  EXPECT_LE(Median(rotation), max_rotation);
  EXPECT_LT(Median(position), Median(vio_position));
}

}  // namespace
}  // namespace air_hloc

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "replay_check");
  ros::AsyncSpinner spinner(2);
  spinner.start();
  return RUN_ALL_TESTS();
}
