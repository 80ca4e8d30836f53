// rostest checker for test/replay.test and test/gate.test: the fixture bag is replayed
// through air_hloc_node; this node records the results, ~pose and tf, then compares the
// corrected camera pose (map->odom->base_link->camera_optical through tf) with the ground
// truth at every frame, and ~pose (map_from_base_link) with the base's ground truth.
// gate.test's bag has injected wrong pictures and a VIO jump (air_hloc_make_bag
// --inject-every, --vio-jump-at): injected frames must never be accepted nor move the
// correction, and after the jump the correction must follow once candidates agree.
#include <geometry_msgs/PoseWithCovarianceStamped.h>
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <std_srvs/Empty.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <vector>

#include "air_hloc/LocalisationResult.h"
#include "air_hloc/geometry/pose_covariance.h"
#include "air_hloc/ros/msg_conversion.h"
#include "air_hloc/ros/tf_bridge.h"
#include "ros_test_util.h"

namespace air_hloc {
namespace {

struct GroundTruth {
  ros::Time stamp;
  Rigid3d map_from_camera;
  bool injected = false;  // the image shows another place (make_bag --inject-every)
};

// Stamps compared at the microsecond the CSV keeps.
int64_t Key(const ros::Time& t) { return static_cast<int64_t>(std::llround(t.toSec() * 1e6)); }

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
    gt.injected = f.size() > 18 && f[18] == "1";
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

// ~pose: only accepted poses, of base_frame (against the base's ground truth through the
// static extrinsic), with a usable covariance.
void CheckPoses(const tf2_ros::Buffer& buffer, const std::vector<GroundTruth>& truth,
                const std::vector<geometry_msgs::PoseWithCovarianceStamped>& poses,
                const std::string& camera_frame, const std::string& base_frame) {
  std::map<int64_t, const GroundTruth*> by_stamp;
  for (const GroundTruth& gt : truth) by_stamp[Key(gt.stamp)] = &gt;
  ASSERT_FALSE(poses.empty()) << "nothing on ~pose";
  std::vector<double> errors;
  for (const auto& pose : poses) {
    EXPECT_EQ(pose.header.frame_id, "map");
    const Matrix6d covariance = CovarianceFromRos(pose.pose.covariance);
    EXPECT_TRUE(IsUsableCovariance(covariance)) << "covariance on ~pose:\n" << covariance;
    const auto it = by_stamp.find(Key(pose.header.stamp));
    ASSERT_NE(it, by_stamp.end()) << "~pose at a stamp with no frame: " << pose.header.stamp;
    EXPECT_FALSE(it->second->injected) << "injected wrong pose on ~pose at " << pose.header.stamp;
    Rigid3d camera_from_base;
    std::string error;
    ASSERT_TRUE(LookupRigid(buffer, camera_frame, base_frame, pose.header.stamp, ros::Duration(0),
                            &camera_from_base, &error))
        << error;
    ASSERT_GT(camera_from_base.translation.norm(), 0.1) << "the test needs a real extrinsic";
    const Rigid3d map_from_base = it->second->map_from_camera * camera_from_base;
    errors.push_back((FromPoseMsg(pose.pose.pose).translation - map_from_base.translation).norm());
    EXPECT_LT(RotationDeg(FromPoseMsg(pose.pose.pose), map_from_base), 5.0);
  }
  printf("~pose: %zu poses, median %.4f m from the base's ground truth\n", poses.size(),
         Median(errors));
  testing::Test::RecordProperty("poses", static_cast<int>(poses.size()));
  testing::Test::RecordProperty("pose_median_base_error_m", std::to_string(Median(errors)));
  // The camera sits 27 cm from base_link: a camera pose on ~pose would fail this.
  EXPECT_LT(Median(errors), 0.10);
}

// The correction gate: injected frames never accepted; the corrected camera within
// max_error of the truth at every frame after the first correction, except between a VIO
// jump and the candidates' agreement, which must come.
void CheckGate(const tf2_ros::Buffer& buffer, const std::vector<GroundTruth>& truth,
               const std::vector<air_hloc::LocalisationResult>& results,
               const std::string& camera_frame, double max_error, const ros::Time& jump_at) {
  std::map<int64_t, bool> injected;
  for (const GroundTruth& gt : truth) injected[Key(gt.stamp)] = gt.injected;
  int injected_seen = 0;
  ros::Time followed;  // stamp of the frame whose agreement moved the correction after the jump
  ros::Time followed_in_tf;  // from when tf has it: published, future-dated, republished
  for (const auto& r : results) {
    if (!r.success) {
      printf("not localised at %.3f (prior %s): %s\n", r.header.stamp.toSec(),
             r.prior_used ? "used" : "none", r.message.c_str());
      EXPECT_EQ(r.status, air_hloc::LocalisationResult::STATUS_REJECTED);
      EXPECT_FALSE(r.corrected);
    }
    EXPECT_TRUE(IsUsableCovariance(CovarianceFromRos(r.pose.covariance)));
    EXPECT_FALSE(r.status_reason.empty());
    if (injected[Key(r.header.stamp)] && r.success) {
      ++injected_seen;
      EXPECT_NE(r.status, air_hloc::LocalisationResult::STATUS_ACCEPTED)
          << "injected frame at " << r.header.stamp << ": " << r.status_reason;
      EXPECT_FALSE(r.corrected);
    }
    if (!jump_at.isZero() && followed.isZero() && r.header.stamp >= jump_at && r.corrected) {
      followed = r.header.stamp;
      followed_in_tf = followed + ros::Duration(r.delay_ms / 1e3 + 0.3);
      EXPECT_NE(r.status_reason.find("agree"), std::string::npos)
          << "the first correction after the VIO jump: " << r.status_reason;
    }
  }
  printf("gate: %d injected frames localised; correction followed the VIO jump at %.3f\n",
         injected_seen, followed.toSec());
  int statuses[3] = {0, 0, 0};
  for (const auto& r : results) ++statuses[std::min<int>(r.status, 2)];
  testing::Test::RecordProperty("gate_accepted", statuses[2]);
  testing::Test::RecordProperty("gate_candidates", statuses[1]);
  testing::Test::RecordProperty("gate_rejected", statuses[0]);
  testing::Test::RecordProperty("injected_localised", injected_seen);
  testing::Test::RecordProperty("jump_followed_at", std::to_string(followed.toSec()));
  if (max_error <= 0) return;
  EXPECT_GT(injected_seen, 0) << "no injected frame was localised: the test tests nothing";
  if (!jump_at.isZero()) ASSERT_FALSE(followed.isZero()) << "the correction never followed";
  int checked = 0;
  for (const GroundTruth& gt : truth) {
    if (!jump_at.isZero() && gt.stamp >= jump_at && gt.stamp < followed_in_tf) continue;
    Rigid3d map_from_camera;
    std::string error;
    if (!LookupRigid(buffer, "map", camera_frame, gt.stamp, ros::Duration(0), &map_from_camera,
                     &error)) {
      continue;  // before the first correction
    }
    ++checked;
    EXPECT_LT((map_from_camera.translation - gt.map_from_camera.translation).norm(), max_error)
        << "corrected camera at " << gt.stamp << (gt.injected ? " (injected frame)" : "");
  }
  EXPECT_GE(checked, static_cast<int>(truth.size()) / 2);
}

// The VIO prior: never before the first correction, given to most frames once one
// exists, and dropped after prior_max_failures failures in a row. It re-ranks retrieval
// (prior_used) only with prior_retrieval; with trust_prior_support the localised frames
// carry their distance to it (prior_mahalanobis2) whether or not it re-ranked.
void CheckPrior(const std::vector<air_hloc::LocalisationResult>& results, bool rerank, bool support,
                int max_failures) {
  bool corrected = false;
  int after = 0, used = 0, localised_after = 0, compared = 0, streak = 0;
  for (const auto& r : results) {
    const bool prior = r.prior_used || r.prior_mahalanobis2 >= 0;
    if (!corrected) EXPECT_FALSE(prior) << "a prior before any correction, " << r.header;
    if (streak >= max_failures)
      EXPECT_FALSE(prior) << streak << " failures in a row, yet a prior at " << r.header;
    if (corrected) {
      ++after;
      used += r.prior_used;
      localised_after += r.success;
      compared += r.success && r.prior_mahalanobis2 >= 0;
    }
    corrected = corrected || r.corrected;
    streak = r.success ? 0 : streak + 1;
  }
  printf(
      "prior: re-ranked %d of the %d frames after the first correction; %d of the %d "
      "localised compared with it\n",
      used, after, compared, localised_after);
  testing::Test::RecordProperty("prior_used", used);
  testing::Test::RecordProperty("prior_compared", compared);
  if (!rerank) EXPECT_EQ(used, 0);
  if (rerank && after >= 5) EXPECT_GT(used, after / 2);
  if (!rerank && !support) EXPECT_EQ(compared, 0);
  if ((rerank || support) && localised_after >= 5) EXPECT_GT(compared, localised_after / 2);
}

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
  std::string base_frame;
  pnh.param<std::string>("base_frame", base_frame, "base_link");
  // Every frame after the first correction (but those between a VIO jump and the correction
  // following it) must have its corrected camera this close to the truth; <= 0: not checked.
  double max_corrected_error, jump_at;
  pnh.param("max_corrected_position_error", max_corrected_error, 0.0);
  pnh.param("vio_jump_at_stamp", jump_at, 0.0);
  bool prior_retrieval = false, prior_support = true;  // the node's, as loaded from its config
  int prior_max_failures = 3;
  ros::param::get(node + "/prior_retrieval", prior_retrieval);
  ros::param::get(node + "/trust_prior_support", prior_support);
  ros::param::get(node + "/prior_max_failures", prior_max_failures);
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
  std::vector<geometry_msgs::PoseWithCovarianceStamped> poses;
  ros::Subscriber pose_sub = nh.subscribe<geometry_msgs::PoseWithCovarianceStamped>(
      node + "/pose", 100, [&](const geometry_msgs::PoseWithCovarianceStampedConstPtr& msg) {
        std::lock_guard<std::mutex> lock(mutex);
        poses.push_back(*msg);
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

  CheckPoses(buffer, truth, poses, camera_frame, base_frame);
  CheckGate(buffer, truth, results, camera_frame, max_corrected_error, ros::Time(jump_at));
  CheckPrior(results, prior_retrieval, prior_support, prior_max_failures);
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
