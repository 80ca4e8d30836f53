#include "air_hloc/ros/tf_bridge.h"

#include <gtest/gtest.h>
#include <tf2_ros/buffer.h>

#include <cmath>
#include <random>

#include "air_hloc/ros/msg_conversion.h"

namespace air_hloc {
namespace {

Rigid3d Yaw(double degrees, const Eigen::Vector3d& t) {
  return Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(degrees * M_PI / 180, Eigen::Vector3d::UnitZ())), t);
}

void ExpectNear(const Rigid3d& a, const Rigid3d& b, double tol = 1e-9) {
  EXPECT_LT((a.translation - b.translation).norm(), tol)
      << a.translation.transpose() << " vs " << b.translation.transpose();
  EXPECT_LT(a.rotation.angularDistance(b.rotation), tol);
}

TEST(TfBridge, MapFromOdomHandComputed) {
  // The camera is localised at (1, 2, 0) in the map, turned 90 degrees left. The VIO puts
  // it at (1, 0, 0) in odom, not turned. So odom is turned 90 degrees in the map, and its
  // origin is 1 m behind the camera along the camera's (map) heading, which is +y:
  // map_from_odom = (Rz(90), (1, 2, 0) - Rz(90) (1, 0, 0)) = (Rz(90), (1, 1, 0)).
  const Rigid3d map_from_camera = Yaw(90, Eigen::Vector3d(1, 2, 0));
  const Rigid3d odom_from_camera = Yaw(0, Eigen::Vector3d(1, 0, 0));
  const Rigid3d map_from_odom = MapFromOdom(map_from_camera, odom_from_camera);
  ExpectNear(map_from_odom, Yaw(90, Eigen::Vector3d(1, 1, 0)));
  // A point 1 m ahead of the odom origin (odom +x) is at (1, 2, 0) in the map.
  EXPECT_LT((map_from_odom * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(1, 2, 0)).norm(), 1e-12);
}

TEST(TfBridge, CorrectedChainReproducesTheLocalisedPose) {
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0, 1);
  for (int i = 0; i < 10; ++i) {
    const Rigid3d map_from_camera(Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized(),
                                  Eigen::Vector3d(n(rng), n(rng), n(rng)));
    const Rigid3d odom_from_camera(Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized(),
                                   Eigen::Vector3d(n(rng), n(rng), n(rng)));
    ExpectNear(MapFromOdom(map_from_camera, odom_from_camera) * odom_from_camera, map_from_camera);
  }
}

geometry_msgs::TransformStamped Stamped(const Rigid3d& parent_from_child, double t,
                                        const std::string& parent, const std::string& child) {
  geometry_msgs::TransformStamped ts;
  ts.header.stamp = ros::Time(t);
  ts.header.frame_id = parent;
  ts.child_frame_id = child;
  ts.transform = ToTransformMsg(parent_from_child);
  return ts;
}

TEST(TfBridge, LookupThroughBufferAndBack) {
  // The tree a VIO robot has: odom -> base_link (dynamic), base_link -> camera (static).
  tf2_ros::Buffer buffer(ros::Duration(10));
  const Rigid3d odom_from_base = Yaw(30, Eigen::Vector3d(2, -1, 0));
  Eigen::Matrix3d optical;
  optical << 0, 0, 1, -1, 0, 0, 0, -1, 0;  // base_from_camera rotation: z fwd, x right, y down
  const Rigid3d base_from_camera(Eigen::Quaterniond(optical), Eigen::Vector3d(0.1, 0, 0.25));
  ASSERT_TRUE(buffer.setTransform(Stamped(odom_from_base, 10, "odom", "base_link"), "test"));
  ASSERT_TRUE(buffer.setTransform(Stamped(odom_from_base, 11, "odom", "base_link"), "test"));
  ASSERT_TRUE(
      buffer.setTransform(Stamped(base_from_camera, 0, "base_link", "camera"), "test", true));

  Rigid3d odom_from_camera;
  std::string error;
  ASSERT_TRUE(LookupRigid(buffer, "odom", "camera", ros::Time(10.5), ros::Duration(0),
                          &odom_from_camera, &error))
      << error;
  ExpectNear(odom_from_camera, odom_from_base * base_from_camera);

  // Publishing the correction makes map -> camera through tf equal the localised pose.
  const Rigid3d map_from_camera = Yaw(-45, Eigen::Vector3d(5, 3, 1.2)) * base_from_camera;
  const Rigid3d map_from_odom = MapFromOdom(map_from_camera, odom_from_camera);
  ASSERT_TRUE(buffer.setTransform(Stamped(map_from_odom, 10, "map", "odom"), "test"));
  ASSERT_TRUE(buffer.setTransform(Stamped(map_from_odom, 11, "map", "odom"), "test"));
  Rigid3d map_from_camera_tf;
  ASSERT_TRUE(LookupRigid(buffer, "map", "camera", ros::Time(10.5), ros::Duration(0),
                          &map_from_camera_tf, &error))
      << error;
  ExpectNear(map_from_camera_tf, map_from_camera, 1e-6);
}

TEST(TfBridge, LookupFailureNamesFramesAndStamp) {
  tf2_ros::Buffer buffer(ros::Duration(10));
  Rigid3d out;
  std::string error;
  EXPECT_FALSE(LookupRigid(buffer, "odom", "camera_optical", ros::Time(42), ros::Duration(0.02),
                           &out, &error));
  EXPECT_NE(error.find("odom->camera_optical"), std::string::npos) << error;
  EXPECT_NE(error.find("42.000"), std::string::npos) << error;
  EXPECT_FALSE(LookupRigid(buffer, "odom", "", ros::Time(42), ros::Duration(0), &out, &error));
  EXPECT_NE(error.find("frame_id"), std::string::npos) << error;
}

TEST(TfBridge, CorrectionStampsAreFutureDatedAndIncreasing) {
  const ros::Duration tolerance(0.1);
  const ros::Time first = NextCorrectionStamp(ros::Time(100), tolerance, ros::Time());
  EXPECT_EQ(first, ros::Time(100.1));
  // Same clock reading (coarse simulated clock): still strictly later.
  const ros::Time second = NextCorrectionStamp(ros::Time(100), tolerance, first);
  EXPECT_GT(second, first);
  EXPECT_LT((second - first).toSec(), 1e-3);
  // Normal progress.
  EXPECT_EQ(NextCorrectionStamp(ros::Time(101), tolerance, second), ros::Time(101.1));
  // A bag that restarted: follow the new clock instead of stamping into the old future.
  EXPECT_EQ(NextCorrectionStamp(ros::Time(50), tolerance, ros::Time(101.1)), ros::Time(50.1));
}

TEST(TfBridge, CorrectionStampsNearTheEndOfTimeDoNotThrow) {
  // now + tolerance past 2^32 s threw from ros::Time inside the republication timer.
  const ros::Time late(4294967290u, 0);
  ros::Time stamp;
  EXPECT_NO_THROW(stamp = NextCorrectionStamp(late, ros::Duration(10), ros::Time()));
  EXPECT_GE(stamp, late);
  EXPECT_NO_THROW(NextCorrectionStamp(late, ros::Duration(10), stamp));
  // A previous stamp at the very end and a clock far before it: a jump back.
  EXPECT_EQ(NextCorrectionStamp(ros::Time(10), ros::Duration(0.1), stamp), ros::Time(10.1));
}

}  // namespace
}  // namespace air_hloc
