// air_hloc_make_bag: a dataset's query sequences (7-Scenes layout) -> a rosbag that looks
// like a robot with a camera and a VIO: /camera/image_raw (or, with --compressed,
// /camera/image_raw/compressed as JPEG or PNG), /camera/camera_info, /tf with
// odom->base_link from a simulated drifting VIO, /tf_static with base_link->camera_optical,
// and the ground truth on /ground_truth/camera_pose and in a side CSV file.
#include <geometry_msgs/PoseStamped.h>
#include <ros/message_traits.h>
#include <rosbag/bag.h>
#include <tf2_msgs/TFMessage.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "air_hloc/dataset/dataset.h"
#include "air_hloc/ros/msg_conversion.h"
#include "air_hloc/util/file_util.h"

namespace air_hloc {
namespace {

struct Options {
  std::string dataset;
  std::string out;
  std::string ground_truth_csv;  // default: the bag's name with .ground_truth.csv
  std::string split = "test";
  double rate = 10.0;   // Hz
  double drift = 0.01;  // position drift per metre travelled (see VioDrift)
  uint64_t seed = 1;
  double gap = 2.0;       // s between sequences
  double start = 1000.0;  // s, stamp of the first frame
  int max_frames = 0;     // per sequence; 0: all
  std::string compression = "lz4";
  // Trust tests: from frame vio_jump_at on (0: never) the VIO's pose jumps by vio_jump
  // metres along odom x, as after a VIO reset; every inject_every-th frame (0: none) shows
  // the picture taken half a sequence away while the VIO and the truth stay put, so that
  // its (correctly localised) pose is a confident wrong pose for the robot.
  int vio_jump_at = 0;
  double vio_jump = 2.0;  // m
  int inject_every = 0;
  // With inject_every: the injected pictures are this dataset's query frames in turn (an
  // out-of-map place, e.g. air_hloc_generate_scene --foreign-layout-seed) instead.
  std::string inject_dataset;
  std::string compressed;  // "", "jpeg" or "png": sensor_msgs/CompressedImage instead
  int jpeg_quality = 90;   // compressed_image_transport's default is 80; 90 keeps SIFT closer
  std::string map_frame = "map";
  std::string odom_frame = "odom";
  std::string base_frame = "base_link";
  std::string camera_frame = "camera_optical";
};

// The camera on the robot: 10 cm ahead of base_link, 25 cm up, 3 cm right, looking along
// base_link's x axis (REP-103 optical frame: z forward, x right, y down).
Rigid3d BaseFromCamera() {
  Eigen::Matrix3d r;
  r.col(0) = Eigen::Vector3d(0, -1, 0);  // optical x (right) = -base y
  r.col(1) = Eigen::Vector3d(0, 0, -1);  // optical y (down) = -base z
  r.col(2) = Eigen::Vector3d(1, 0, 0);   // optical z (forward) = base x
  return Rigid3d(Eigen::Quaterniond(r), Eigen::Vector3d(0.10, -0.03, 0.25));
}

// A VIO's drift: the estimated pose is E * true pose, where the error E (odom_from_map)
// grows with distance travelled. Per metre, the position error grows by `drift` metres in
// a slowly wandering direction (mostly horizontal: gravity keeps z better), and the heading
// by a yaw rate bias of about drift / 10 rad per metre that itself random-walks. Yaw errors
// rotate about the current position, so they bend the path ahead (error growing with the
// square of the distance, as a real VIO's does) instead of swinging the past. Together:
// about `drift` of the distance travelled over the tens of metres of a dataset.
class VioDrift {
 public:
  VioDrift(double drift, uint64_t seed) : drift_(drift), rng_(seed) {
    direction_ = RandomUnit();
    yaw_rate_ = kYawPerDrift * drift_ * Normal();
  }

  // Advances the error over `distance` metres at true position p (map frame).
  void Advance(double distance, const Eigen::Vector3d& p) {
    if (!(distance > 0) || drift_ == 0) return;
    const double step = 0.1;
    for (double done = 0; done < distance; done += step) {
      const double d = std::min(step, distance - done);
      direction_ = (direction_ + 0.3 * std::sqrt(d) * RandomUnit()).normalized();
      yaw_rate_ += 0.3 * kYawPerDrift * drift_ * std::sqrt(d) * Normal();
      const Eigen::Vector3d dp = drift_ * d * direction_;
      const double dyaw = yaw_rate_ * d;
      const Eigen::Vector3d p_odom = odom_from_map_ * p;
      const Eigen::Quaterniond rz(Eigen::AngleAxisd(dyaw, Eigen::Vector3d::UnitZ()));
      const Rigid3d delta(rz, p_odom + dp - rz * p_odom);
      odom_from_map_ = delta * odom_from_map_;
    }
  }
  const Rigid3d& odom_from_map() const { return odom_from_map_; }

 private:
  double Normal() { return std::normal_distribution<double>(0, 1)(rng_); }
  Eigen::Vector3d RandomUnit() {
    Eigen::Vector3d v(Normal(), Normal(), 0.3 * Normal());  // VIO z drifts less (gravity)
    return v.norm() > 1e-9 ? v.normalized() : Eigen::Vector3d::UnitX();
  }

  static constexpr double kYawPerDrift = 0.1;  // rad/m of yaw rate per unit of drift

  double drift_;
  std::mt19937_64 rng_;
  Eigen::Vector3d direction_;
  double yaw_rate_ = 0;
  Rigid3d odom_from_map_;
};

template <typename M>
boost::shared_ptr<ros::M_string> ConnectionHeader(bool latched) {
  auto header = boost::make_shared<ros::M_string>();
  (*header)["type"] = ros::message_traits::datatype<M>();
  (*header)["md5sum"] = ros::message_traits::md5sum<M>();
  (*header)["message_definition"] = ros::message_traits::definition<M>();
  (*header)["callerid"] = "/air_hloc_make_bag";
  (*header)["latching"] = latched ? "1" : "0";
  return header;
}

geometry_msgs::TransformStamped Stamped(const Rigid3d& parent_from_child, const ros::Time& t,
                                        const std::string& parent, const std::string& child) {
  geometry_msgs::TransformStamped ts;
  ts.header.stamp = t;
  ts.header.frame_id = parent;
  ts.child_frame_id = child;
  ts.transform = ToTransformMsg(parent_from_child);
  return ts;
}

std::string PoseCsv(const Rigid3d& t) {
  char buf[256];
  const Eigen::Quaterniond q = t.rotation.normalized();
  snprintf(buf, sizeof(buf), "%.6f,%.6f,%.6f,%.9f,%.9f,%.9f,%.9f", t.translation.x(),
           t.translation.y(), t.translation.z(), q.x(), q.y(), q.z(), q.w());
  return buf;
}

using Sequences = std::map<int, std::vector<const PosedImage*>>;

// The split's posed images by sequence, in order, frames in name order (at most
// o.max_frames each), and the pictures to inject; false after printing why.
bool ReadSequences(const Options& o, PosedImageSet* set, PosedImageSet* foreign,
                   Sequences* sequences) {
  std::string error;
  const Split split = o.split == "train" ? Split::kTrain : Split::kTest;
  if (!ReadDataset(o.dataset, split, set, &error) ||
      (!o.inject_dataset.empty() &&
       !ReadDataset(o.inject_dataset, Split::kTest, foreign, &error))) {
    std::cerr << "air_hloc_make_bag: " << error << "\n";
    return false;
  }
  for (const PosedImage& image : set->images) {
    if (!image.has_pose) continue;
    int seq = 0;
    const std::string prefix = image.name.substr(0, image.name.find('/'));
    if (!ParseSequenceName(prefix, &seq)) {
      std::cerr << "air_hloc_make_bag: cannot tell the sequence of " << image.name << "\n";
      return false;
    }
    (*sequences)[seq].push_back(&image);
  }
  if (sequences->empty()) {
    std::cerr << "air_hloc_make_bag: no posed images in the " << o.split << " split of "
              << o.dataset << "\n";
    return false;
  }
  for (auto& s : *sequences) {
    std::sort(s.second.begin(), s.second.end(),
              [](const PosedImage* a, const PosedImage* b) { return a->name < b->name; });
    if (o.max_frames > 0 && static_cast<int>(s.second.size()) > o.max_frames) {
      s.second.resize(o.max_frames);
    }
  }
  return true;
}

// The robot's journey so far, carried from frame to frame.
struct Journey {
  Journey(double drift, uint64_t seed) : vio(drift, seed) {}
  VioDrift vio;
  int frames = 0;
  int injected_count = 0;
  double distance = 0;  // m travelled
  double max_vio_error = 0;
  std::ostringstream csv;  // the ground truth file
};

// One frame's messages at time t: the VIO's /tf, the camera info, the picture (raw or
// compressed) and the ground truth. Throws on failure.
void WriteFrameMessages(const Options& o, const Camera& camera, const cv::Mat& mat,
                        const ros::Time& t, const Rigid3d& odom_from_base,
                        const Rigid3d& map_from_camera, rosbag::Bag* bag) {
  tf2_msgs::TFMessage tf;
  tf.transforms.push_back(Stamped(odom_from_base, t, o.odom_frame, o.base_frame));
  bag->write("/tf", t, tf);
  sensor_msgs::CameraInfo info = CameraInfoFromCamera(camera);
  info.header.stamp = t;
  info.header.frame_id = o.camera_frame;
  bag->write("/camera/camera_info", t, info);
  if (o.compressed.empty()) {
    sensor_msgs::Image msg = MatToImage(mat, o.camera_frame);
    msg.header.stamp = t;
    bag->write("/camera/image_raw", t, msg);
  } else {
    sensor_msgs::CompressedImage msg;
    std::string error;
    if (!EncodeCompressedImage(mat, o.compressed, o.jpeg_quality, &msg, &error)) {
      throw std::runtime_error(error);
    }
    msg.header.stamp = t;
    msg.header.frame_id = o.camera_frame;
    bag->write("/camera/image_raw/compressed", t, msg);
  }
  geometry_msgs::PoseStamped gt;
  gt.header.stamp = t;
  gt.header.frame_id = o.map_frame;
  gt.pose = ToPoseMsg(map_from_camera);
  bag->write("/ground_truth/camera_pose", t, gt);
}

// Frame i of sequence `seq` (number seq_id) at t_sec, robot at map_from_base: the VIO's
// pose (with the jump), the picture shown (injected or not), the messages and the ground
// truth line. Throws on failure.
void WriteFrame(const Options& o, const PosedImageSet& set, const PosedImageSet& foreign,
                int seq_id, const std::vector<const PosedImage*>& seq, size_t i, double t_sec,
                const Rigid3d& map_from_base, Journey* journey, rosbag::Bag* bag) {
  const PosedImage* image = seq[i];
  const Rigid3d base_from_camera = BaseFromCamera();
  const Rigid3d map_from_camera = image->cam_from_world.Inverse();
  const Rigid3d jump(
      Eigen::Quaterniond::Identity(),
      Eigen::Vector3d(o.vio_jump_at > 0 && journey->frames >= o.vio_jump_at ? o.vio_jump : 0.0, 0,
                      0));
  const Rigid3d odom_from_base = jump * journey->vio.odom_from_map() * map_from_base;
  const bool injected =
      o.inject_every > 0 && journey->frames % o.inject_every == o.inject_every - 1;
  const PosedImage* shown = image;
  if (injected && !foreign.images.empty()) {
    shown = &foreign.images[journey->injected_count++ % foreign.images.size()];
  } else if (injected) {
    shown = seq[(i + seq.size() / 2) % seq.size()];
  }
  const Rigid3d odom_from_camera = odom_from_base * base_from_camera;
  journey->max_vio_error = std::max(
      journey->max_vio_error, (odom_from_camera.translation - map_from_camera.translation).norm());

  const cv::Mat mat = cv::imread(shown->image_path, cv::IMREAD_COLOR);
  if (mat.empty()) throw std::runtime_error("cannot read " + shown->image_path);
  const Camera& camera = set.cameras.at(image->camera_id);
  if (mat.cols != camera.width || mat.rows != camera.height) {
    throw std::runtime_error(shown->image_path + " is " + std::to_string(mat.cols) + "x" +
                             std::to_string(mat.rows) + ", intrinsics say " +
                             std::to_string(camera.width) + "x" + std::to_string(camera.height));
  }
  const ros::Time t(t_sec);
  WriteFrameMessages(o, camera, mat, t, odom_from_base, map_from_camera, bag);

  char stamp[32];
  snprintf(stamp, sizeof(stamp), "%.6f", t.toSec());
  journey->csv << stamp << "," << seq_id << "," << image->name << "," << PoseCsv(map_from_camera)
               << "," << PoseCsv(odom_from_camera) << "," << journey->distance << ","
               << (injected ? 1 : 0) << "\n";
  ++journey->frames;
}

// The whole bag at `path`: the static transform, then every sequence's frames, the VIO
// drifting along the motion between them. Throws on failure.
void WriteBag(const Options& o, const PosedImageSet& set, const PosedImageSet& foreign,
              const Sequences& sequences, const std::string& path, Journey* journey) {
  const Rigid3d base_from_camera = BaseFromCamera();
  const Rigid3d camera_from_base = base_from_camera.Inverse();
  rosbag::Bag bag;
  bag.open(path, rosbag::bagmode::Write);
  if (o.compression == "lz4") {
    bag.setCompression(rosbag::compression::LZ4);
  } else if (o.compression == "bz2") {
    bag.setCompression(rosbag::compression::BZ2);
  }
  const ros::Time t0(o.start);
  tf2_msgs::TFMessage tf_static;
  tf_static.transforms.push_back(Stamped(base_from_camera, t0, o.base_frame, o.camera_frame));
  bag.write("/tf_static", t0, tf_static, ConnectionHeader<tf2_msgs::TFMessage>(true));

  double t_sec = o.start;
  bool first = true;
  Eigen::Vector3d previous_base;
  for (const auto& s : sequences) {
    if (!first) t_sec += o.gap;
    const std::vector<const PosedImage*>& seq = s.second;
    for (size_t i = 0; i < seq.size(); ++i) {
      const Rigid3d map_from_base = seq[i]->cam_from_world.Inverse() * camera_from_base;
      if (!first) {
        // Between sequences the robot moves unobserved; its VIO keeps drifting.
        const double d = (map_from_base.translation - previous_base).norm();
        journey->vio.Advance(d, map_from_base.translation);
        journey->distance += d;
      }
      first = false;
      previous_base = map_from_base.translation;
      WriteFrame(o, set, foreign, s.first, seq, i, t_sec, map_from_base, journey, &bag);
      t_sec += 1.0 / o.rate;
      // The VIO drifts over the motion up to the next frame.
      if (i + 1 < seq.size()) {
        const Rigid3d next_base = seq[i + 1]->cam_from_world.Inverse() * camera_from_base;
        const double d = (next_base.translation - map_from_base.translation).norm();
        journey->vio.Advance(d, next_base.translation);
        journey->distance += d;
        previous_base = next_base.translation;
      }
    }
  }
  bag.close();
}

int Run(const Options& o) {
  PosedImageSet set, foreign;
  Sequences sequences;
  if (!ReadSequences(o, &set, &foreign, &sequences)) return 1;

  const std::string tmp = o.out + ".tmp";
  const std::string csv_path = !o.ground_truth_csv.empty()
                                   ? o.ground_truth_csv
                                   : (o.out.size() > 4 && o.out.substr(o.out.size() - 4) == ".bag"
                                          ? o.out.substr(0, o.out.size() - 4)
                                          : o.out) +
                                         ".ground_truth.csv";
  Journey journey(o.drift, o.seed);
  journey.csv << "# stamp,sequence,image,map_from_camera (tx,ty,tz,qx,qy,qz,qw),"
                 "vio odom_from_camera (tx,ty,tz,qx,qy,qz,qw),distance_m,injected\n";
  std::string error;
  try {
    WriteBag(o, set, foreign, sequences, tmp, &journey);
  } catch (const std::exception& e) {
    std::remove(tmp.c_str());
    std::cerr << "air_hloc_make_bag: " << e.what() << "\n";
    return 1;
  }
  if (!WriteFileAtomically(csv_path, journey.csv.str(), &error)) {
    std::remove(tmp.c_str());
    std::cerr << "air_hloc_make_bag: " << error << "\n";
    return 1;
  }
  if (std::rename(tmp.c_str(), o.out.c_str()) != 0) {
    std::remove(tmp.c_str());
    std::cerr << "air_hloc_make_bag: cannot rename " << tmp << " to " << o.out << "\n";
    return 1;
  }
  printf(
      "wrote %s: %d frames in %zu sequence(s), %.1f m travelled, VIO drift up to %.3f m; "
      "ground truth in %s\n",
      o.out.c_str(), journey.frames, sequences.size(), journey.distance, journey.max_vio_error,
      csv_path.c_str());
  return 0;
}

}  // namespace
}  // namespace air_hloc

int main(int argc, char** argv) {
  air_hloc::Options o;
  CLI::App app{"Turn a dataset's query sequences into a rosbag with a drifting VIO on /tf"};
  app.add_option("--dataset", o.dataset, "dataset root (7-Scenes or Cambridge Landmarks layout)")
      ->required();
  app.add_option("--out", o.out, "output bag")->required();
  app.add_option("--ground-truth-csv", o.ground_truth_csv,
                 "side file with ground truth and VIO poses (default: OUT.ground_truth.csv)");
  app.add_option("--split", o.split, "split to replay")
      ->check(CLI::IsMember({"test", "train"}))
      ->capture_default_str();
  app.add_option("--rate", o.rate, "frame rate (Hz)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--drift", o.drift,
                 "VIO drift: position error per metre travelled (yaw: a tenth of it in rad/m)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--seed", o.seed, "seed of the VIO's random walk")->capture_default_str();
  app.add_option("--gap", o.gap, "seconds between sequences")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--start", o.start, "stamp of the first frame (s)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-frames", o.max_frames, "frames per sequence, 0: all")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--compression", o.compression, "bag chunk compression")
      ->check(CLI::IsMember({"none", "lz4", "bz2"}))
      ->capture_default_str();
  app.add_option("--vio-jump-at", o.vio_jump_at,
                 "frame (counted over the bag) from which the VIO is off by --vio-jump; 0: never")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--vio-jump", o.vio_jump, "size of the VIO jump along odom x (m)")
      ->capture_default_str();
  app.add_option("--inject-every", o.inject_every,
                 "every N-th frame shows the picture from half a sequence away (a confident "
                 "wrong pose; marked in the CSV's injected column); 0: none")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--inject-dataset", o.inject_dataset,
                 "with --inject-every: show this dataset's query frames (another place) instead")
      ->check(CLI::ExistingDirectory);
  app.add_option("--compressed", o.compressed,
                 "write the images as sensor_msgs/CompressedImage on "
                 "/camera/image_raw/compressed (jpeg or png) instead of raw")
      ->check(CLI::IsMember({"jpeg", "png"}));
  app.add_option("--jpeg-quality", o.jpeg_quality, "JPEG quality with --compressed jpeg")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  app.add_option("--camera-frame", o.camera_frame)->capture_default_str();
  app.add_option("--base-frame", o.base_frame)->capture_default_str();
  app.add_option("--odom-frame", o.odom_frame)->capture_default_str();
  app.add_option("--map-frame", o.map_frame)->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  return air_hloc::Run(o);
}
