#include "air_hloc/dataset/seven_scenes.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "air_hloc/util/file_util.h"
#include "air_hloc/util/text_parse.h"

namespace air_hloc {
namespace {

namespace fs = std::filesystem;

std::string Where(const std::string& path, int line) {
  return path + ":" + std::to_string(line) + ": ";
}

bool ReadSplit(const std::string& path, std::vector<int>* sequences, std::string* error) {
  std::string text;
  if (!FileExists(path)) {
    if (error) *error = "missing split file " + path;
    return false;
  }
  if (!ReadFileToString(path, &text, error)) return false;
  const std::vector<std::string> lines = SplitLines(text);
  for (size_t i = 0; i < lines.size(); ++i) {
    if (IsBlankOrComment(lines[i])) continue;
    const std::vector<std::string> tokens = SplitWhitespace(lines[i]);
    int sequence = 0;
    if (tokens.size() != 1 || !ParseSequenceName(tokens[0], &sequence)) {
      if (error) {
        *error = Where(path, static_cast<int>(i) + 1) +
                 "expected a sequence name like \"sequence1\", found '" + lines[i] + "'";
      }
      return false;
    }
    if (std::find(sequences->begin(), sequences->end(), sequence) != sequences->end()) {
      if (error) {
        *error = Where(path, static_cast<int>(i) + 1) + "sequence " + std::to_string(sequence) +
                 " listed twice";
      }
      return false;
    }
    sequences->push_back(sequence);
  }
  if (sequences->empty()) {
    if (error) *error = path + ": lists no sequences";
    return false;
  }
  return true;
}

struct QueryInfo {
  std::string condition;
  double distance = -1;
};

bool ReadQueriesFile(const std::string& path, std::map<std::string, QueryInfo>* queries,
                     std::string* error) {
  std::string text;
  if (!ReadFileToString(path, &text, error)) return false;
  const std::vector<std::string> lines = SplitLines(text);
  for (size_t i = 0; i < lines.size(); ++i) {
    if (IsBlankOrComment(lines[i])) continue;
    const int line_no = static_cast<int>(i) + 1;
    const std::vector<std::string> tokens = SplitWhitespace(lines[i]);
    if (tokens.size() < 2 || tokens.size() > 3) {
      if (error) {
        *error = Where(path, line_no) + "expected \"name condition [distance]\", found " +
                 std::to_string(tokens.size()) + " fields";
      }
      return false;
    }
    QueryInfo info;
    info.condition = tokens[1];
    if (tokens.size() == 3 && (!ParseDouble(tokens[2], &info.distance) || info.distance < 0)) {
      if (error) *error = Where(path, line_no) + "bad distance '" + tokens[2] + "'";
      return false;
    }
    (*queries)[tokens[0]] = info;
  }
  return true;
}

// "seq-01/frame-000000.color.jpg" -> "seq-01/frame-000000", the key used by queries.txt.
std::string FrameKey(const std::string& name) {
  const size_t pos = name.rfind(".color.");
  return pos == std::string::npos ? name : name.substr(0, pos);
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// The sequence's frame-*.color.{jpg,png} file names. Steps with increment(ec): a range-for
// would use operator++, which throws filesystem_error on a read error mid-listing.
bool ListFrames(const std::string& seq_dir, std::vector<std::string>* frames, std::string* error) {
  std::error_code ec;
  for (fs::directory_iterator it(seq_dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string file = it->path().filename().string();
    if (file.rfind("frame-", 0) == 0 &&
        (EndsWith(file, ".color.jpg") || EndsWith(file, ".color.png"))) {
      frames->push_back(file);
    }
  }
  if (ec) {
    if (error) *error = "cannot list " + seq_dir + ": " + ec.message();
    return false;
  }
  return true;
}

}  // namespace

Camera SevenScenesDefaultCamera() {
  Camera camera;
  camera.model = CameraModel::kPinhole;
  camera.width = 640;
  camera.height = 480;
  camera.params = {585.0, 585.0, 320.0, 240.0};
  return camera;
}

bool ReadSevenScenesIntrinsics(const std::string& path, Camera* camera, std::string* error) {
  std::string text;
  if (!ReadFileToString(path, &text, error)) return false;
  const std::vector<std::string> lines = SplitLines(text);
  bool found = false;
  for (size_t i = 0; i < lines.size(); ++i) {
    if (IsBlankOrComment(lines[i])) continue;
    const int line_no = static_cast<int>(i) + 1;
    if (found) {
      if (error) *error = Where(path, line_no) + "unexpected second intrinsics line";
      return false;
    }
    const std::vector<std::string> tokens = SplitWhitespace(lines[i]);
    if (tokens.size() != 6) {
      if (error) {
        *error = Where(path, line_no) + "expected \"width height fx fy cx cy\" (6 values), found " +
                 std::to_string(tokens.size());
      }
      return false;
    }
    int width = 0, height = 0;
    double values[4];
    if (!ParseInt(tokens[0], &width) || !ParseInt(tokens[1], &height) || width <= 0 ||
        height <= 0) {
      if (error) *error = Where(path, line_no) + "width and height must be positive integers";
      return false;
    }
    for (int k = 0; k < 4; ++k) {
      if (!ParseDouble(tokens[2 + k], &values[k])) {
        if (error) *error = Where(path, line_no) + "not a finite number: '" + tokens[2 + k] + "'";
        return false;
      }
    }
    if (values[0] <= 0 || values[1] <= 0) {
      if (error) *error = Where(path, line_no) + "focal lengths must be positive";
      return false;
    }
    camera->model = CameraModel::kPinhole;
    camera->width = width;
    camera->height = height;
    camera->params = {values[0], values[1], values[2], values[3]};
    found = true;
  }
  if (!found) {
    if (error) *error = path + ": no intrinsics line (\"width height fx fy cx cy\")";
    return false;
  }
  return true;
}

bool ParseSequenceName(const std::string& token, int* sequence) {
  std::string digits;
  if (token.rfind("sequence", 0) == 0) {
    digits = token.substr(8);
  } else if (token.rfind("seq-", 0) == 0) {
    digits = token.substr(4);
  } else {
    digits = token;
  }
  if (digits.empty() || digits.size() > 6) return false;
  for (char c : digits) {
    if (!std::isdigit(static_cast<unsigned char>(c))) return false;
  }
  *sequence = std::stoi(digits);
  return true;
}

bool ReadPoseFile(const std::string& path, Rigid3d* world_from_cam, std::string* error) {
  std::string text;
  if (!ReadFileToString(path, &text, error)) return false;
  const std::vector<std::string> lines = SplitLines(text);
  Eigen::Matrix4d m;
  int row = 0;
  for (size_t i = 0; i < lines.size(); ++i) {
    if (IsBlankOrComment(lines[i])) continue;
    const int line_no = static_cast<int>(i) + 1;
    const std::vector<std::string> tokens = SplitWhitespace(lines[i]);
    if (row >= 4) {
      if (error) *error = Where(path, line_no) + "more than 4 rows in a 4x4 pose matrix";
      return false;
    }
    if (tokens.size() != 4) {
      if (error) {
        *error = Where(path, line_no) + "expected 4 numbers per row, found " +
                 std::to_string(tokens.size());
      }
      return false;
    }
    for (int c = 0; c < 4; ++c) {
      if (!ParseDouble(tokens[c], &m(row, c))) {
        if (error) *error = Where(path, line_no) + "not a finite number: '" + tokens[c] + "'";
        return false;
      }
    }
    ++row;
  }
  if (row != 4) {
    if (error) {
      *error = path + ": expected a 4x4 matrix (4 rows), found " + std::to_string(row) + " rows";
    }
    return false;
  }
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  const double orthogonality =
      (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const Eigen::RowVector4d last = m.row(3);
  // Loose tolerance: 7-Scenes' KinectFusion poses are only orthonormal to a few 1e-4.
  if (orthogonality > 1e-2 || r.determinant() <= 0 ||
      (last - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-6) {
    if (error) {
      *error = path +
               ": not a rigid transform (rotation block not orthonormal with det +1, or "
               "last row not 0 0 0 1)";
    }
    return false;
  }
  // Project to the nearest rotation so small numerical drift does not leak into poses.
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d rotation = svd.matrixU() * svd.matrixV().transpose();
  world_from_cam->rotation = Eigen::Quaterniond(rotation).normalized();
  world_from_cam->translation = m.block<3, 1>(0, 3);
  return true;
}

bool ReadSevenScenes(const std::string& root, Split split, PosedImageSet* set, std::string* error) {
  if (!DirectoryExists(root)) {
    if (error) *error = "dataset folder " + root + " does not exist";
    return false;
  }
  PosedImageSet result;
  result.root = root;

  Camera camera = SevenScenesDefaultCamera();
  const std::string intrinsics_path = JoinPath(root, "intrinsics.txt");
  if (FileExists(intrinsics_path) && !ReadSevenScenesIntrinsics(intrinsics_path, &camera, error)) {
    return false;
  }
  result.cameras.push_back(camera);

  const std::string split_path =
      JoinPath(root, split == Split::kTrain ? "TrainSplit.txt" : "TestSplit.txt");
  std::vector<int> sequences;
  if (!ReadSplit(split_path, &sequences, error)) return false;

  std::map<std::string, QueryInfo> queries;
  const std::string queries_path = JoinPath(root, "queries.txt");
  if (FileExists(queries_path) && !ReadQueriesFile(queries_path, &queries, error)) return false;

  for (int sequence : sequences) {
    char seq_name[32];
    std::snprintf(seq_name, sizeof(seq_name), "seq-%02d", sequence);
    const std::string seq_dir = JoinPath(root, seq_name);
    if (!DirectoryExists(seq_dir)) {
      if (error) *error = split_path + ": sequence folder " + seq_dir + " does not exist";
      return false;
    }
    std::vector<std::string> frames;
    if (!ListFrames(seq_dir, &frames, error)) return false;
    if (frames.empty()) {
      if (error) *error = seq_dir + ": no frame-*.color.jpg images";
      return false;
    }
    std::sort(frames.begin(), frames.end());
    for (const std::string& file : frames) {
      PosedImage image;
      image.name = std::string(seq_name) + "/" + file;
      image.image_path = JoinPath(root, image.name);
      image.camera_id = 0;
      const std::string stem = file.substr(0, file.rfind(".color."));
      const std::string pose_path = JoinPath(seq_dir, stem + ".pose.txt");
      if (FileExists(pose_path)) {
        Rigid3d world_from_cam;
        if (!ReadPoseFile(pose_path, &world_from_cam, error)) return false;
        image.cam_from_world = world_from_cam.Inverse();
        image.has_pose = true;
      } else if (split == Split::kTrain) {
        if (error) *error = "missing pose file " + pose_path + " for a mapping frame";
        return false;
      }
      const std::string depth_path = JoinPath(seq_dir, stem + ".depth.png");
      if (FileExists(depth_path)) image.depth_path = depth_path;
      const auto query = queries.find(FrameKey(image.name));
      if (query != queries.end()) {
        image.condition = query->second.condition;
        image.distance_to_map_m = query->second.distance;
      }
      result.images.push_back(std::move(image));
    }
  }
  *set = std::move(result);
  return true;
}

}  // namespace air_hloc
