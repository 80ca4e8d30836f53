#include "air_hloc/dataset/cambridge.h"

#include <cmath>
#include <map>
#include <opencv2/imgcodecs.hpp>

#include "air_hloc/util/file_util.h"
#include "air_hloc/util/text_parse.h"

namespace air_hloc {
namespace {

std::string At(int line) { return "line " + std::to_string(line) + ": "; }

// The next line that is not blank, or false at the end.
bool NextLine(const std::vector<std::string>& lines, size_t* i, std::vector<std::string>* tokens) {
  while (*i < lines.size()) {
    *tokens = SplitWhitespace(lines[(*i)++]);
    if (!tokens->empty()) return true;
  }
  return false;
}

bool ParseHeader(const std::vector<std::string>& tokens, std::vector<double>* fixed_k,
                 std::string* error) {
  if (tokens[0] != "NVM_V3") {
    *error = At(1) + "not an NVM_V3 model (found '" + tokens[0] +
             "'; NVM_V3_R9T and other variants are not supported)";
    return false;
  }
  if (tokens.size() == 1) return true;
  std::vector<double> k(4);
  if (tokens.size() != 7 || tokens[1] != "FixedK" || !ParseDouble(tokens[2], &k[0]) ||
      !ParseDouble(tokens[3], &k[1]) || !ParseDouble(tokens[4], &k[2]) ||
      !ParseDouble(tokens[5], &k[3]) || k[0] <= 0 || k[2] <= 0) {
    *error = At(1) + "expected \"NVM_V3\" or \"NVM_V3 FixedK fx cx fy cy r\"";
    return false;
  }
  if (fixed_k) *fixed_k = k;
  return true;
}

bool ParseCamera(const std::vector<std::string>& t, int line, NvmCamera* camera,
                 std::string* error) {
  double v[9];
  bool ok = t.size() == 11;
  for (int i = 0; ok && i < 9; ++i) ok = ParseDouble(t[i + 1], &v[i]);
  ok = ok && ParseDouble(t[9], &camera->radial);
  if (!ok) {
    *error = At(line) + "expected \"<name> <focal> <qw qx qy qz> <cx cy cz> <radial> 0\"";
    return false;
  }
  if (v[0] <= 0) {
    *error = At(line) + "focal length must be > 0, got " + t[1];
    return false;
  }
  const Eigen::Quaterniond q(v[1], v[2], v[3], v[4]);
  if (std::abs(q.norm() - 1.0) > 1e-3) {
    *error =
        At(line) + "quaternion of " + t[0] + " is not unit (norm " + std::to_string(q.norm()) + ")";
    return false;
  }
  camera->name = t[0];
  camera->focal = v[0];
  camera->cam_from_world.rotation = q.normalized();
  const Eigen::Vector3d centre(v[5], v[6], v[7]);
  camera->cam_from_world.translation = -(camera->cam_from_world.rotation * centre);
  return true;
}

std::string Stem(const std::string& name) {
  const size_t dot = name.rfind('.');
  const size_t slash = name.rfind('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return name;
  return name.substr(0, dot);
}

// The image names of a split file: three header lines, then "<name> x y z qw qx qy qz".
bool ReadSplitNames(const std::string& path, std::vector<std::string>* names, std::string* error) {
  std::string text;
  if (!FileExists(path)) {
    *error = "missing split file " + path;
    return false;
  }
  if (!ReadFileToString(path, &text, error)) return false;
  const std::vector<std::string> lines = SplitLines(text);
  for (size_t i = 3; i < lines.size(); ++i) {
    const std::vector<std::string> t = SplitWhitespace(lines[i]);
    if (t.empty()) continue;
    double unused;
    bool ok = t.size() == 8;
    for (size_t j = 1; ok && j < 8; ++j) ok = ParseDouble(t[j], &unused);
    if (!ok) {
      *error = path + ":" + std::to_string(i + 1) + ": expected \"<image> x y z qw qx qy qz\"";
      return false;
    }
    names->push_back(t[0]);
  }
  if (names->empty()) {
    *error = path + ": lists no images";
    return false;
  }
  return true;
}

bool ReadModel(const std::string& root, std::map<std::string, NvmCamera>* by_stem,
               std::vector<double>* fixed_k, std::string* error) {
  const std::string path = JoinPath(root, "reconstruction.nvm");
  std::string text;
  if (!FileExists(path)) {
    *error = "missing " + path + " (the Cambridge poses are read from the model)";
    return false;
  }
  std::vector<NvmCamera> cameras;
  if (!ReadFileToString(path, &text, error) || !ParseNvmCameras(text, &cameras, fixed_k, error)) {
    *error = path + ": " + *error;
    return false;
  }
  for (NvmCamera& camera : cameras) {
    const std::string stem = Stem(camera.name);
    if (!by_stem->emplace(stem, std::move(camera)).second) {
      *error = path + ": image " + stem + " appears twice";
      return false;
    }
  }
  if (by_stem->empty()) {
    *error = path + ": the model has no cameras";
    return false;
  }
  return true;
}

// The first listed image's size: the model does not store one.
bool FirstImageSize(const std::string& root, const std::string& name, int* width, int* height,
                    std::string* error) {
  const std::string path = JoinPath(root, name);
  const cv::Mat image = cv::imread(path, cv::IMREAD_GRAYSCALE);
  if (image.empty()) {
    *error = "cannot read image " + path + " (needed for the principal point)";
    return false;
  }
  *width = image.cols;
  *height = image.rows;
  return true;
}

// One camera per distinct focal length (the model has one per image); a FixedK header
// overrides them all.
int CameraFor(double focal, const std::vector<double>& fixed_k, int width, int height,
              PosedImageSet* set, std::map<std::pair<double, double>, int>* ids) {
  const double fx = fixed_k.empty() ? focal : fixed_k[0];
  const double fy = fixed_k.empty() ? focal : fixed_k[2];
  const auto found = ids->find({fx, fy});
  if (found != ids->end()) return found->second;
  // The image centre in this project's pixel convention (integer pixel centres).
  const double cx = fixed_k.empty() ? (width - 1) / 2.0 : fixed_k[1];
  const double cy = fixed_k.empty() ? (height - 1) / 2.0 : fixed_k[3];
  set->cameras.push_back(Camera::Pinhole(width, height, fx, fy, cx, cy));
  const int id = static_cast<int>(set->cameras.size()) - 1;
  ids->emplace(std::make_pair(fx, fy), id);
  return id;
}

}  // namespace

bool ParseNvmCameras(const std::string& text, std::vector<NvmCamera>* cameras,
                     std::vector<double>* fixed_k, std::string* error) {
  const std::vector<std::string> lines = SplitLines(text);
  size_t i = 0;
  std::vector<std::string> t;
  if (!NextLine(lines, &i, &t)) {
    *error = "empty model";
    return false;
  }
  if (!ParseHeader(t, fixed_k, error)) return false;
  int count = 0;
  if (!NextLine(lines, &i, &t) || t.size() != 1 || !ParseInt(t[0], &count) || count < 0) {
    *error = At(static_cast<int>(i)) + "expected the number of cameras";
    return false;
  }
  // Each camera takes a line: a count beyond the lines left is a corrupt file, not a
  // reason to reserve memory.
  if (static_cast<size_t>(count) > lines.size() - i) {
    *error = "the model says " + t[0] + " cameras but has " + std::to_string(lines.size() - i) +
             " lines left";
    return false;
  }
  cameras->clear();
  cameras->reserve(count);
  for (int c = 0; c < count; ++c) {
    NvmCamera camera;
    if (!NextLine(lines, &i, &t)) {
      *error =
          "the model ends after " + std::to_string(c) + " of " + std::to_string(count) + " cameras";
      return false;
    }
    if (!ParseCamera(t, static_cast<int>(i), &camera, error)) return false;
    cameras->push_back(std::move(camera));
  }
  return true;
}

bool IsCambridgeLayout(const std::string& root) {
  return FileExists(JoinPath(root, "dataset_train.txt")) ||
         FileExists(JoinPath(root, "dataset_test.txt"));
}

bool ReadCambridge(const std::string& root, Split split, PosedImageSet* set, int* skipped,
                   std::string* error) {
  std::string why;
  if (!DirectoryExists(root)) {
    if (error) *error = "dataset folder " + root + " does not exist";
    return false;
  }
  std::vector<std::string> names;
  std::map<std::string, NvmCamera> model;
  std::vector<double> fixed_k;
  Camera intrinsics;
  const std::string intrinsics_path = JoinPath(root, "intrinsics.txt");
  const bool has_intrinsics = FileExists(intrinsics_path);
  const std::string split_path =
      JoinPath(root, split == Split::kTrain ? "dataset_train.txt" : "dataset_test.txt");
  int width = 0, height = 0;
  if (!ReadSplitNames(split_path, &names, &why) || !ReadModel(root, &model, &fixed_k, &why) ||
      (has_intrinsics && !ReadSevenScenesIntrinsics(intrinsics_path, &intrinsics, &why)) ||
      (!has_intrinsics && !FirstImageSize(root, names[0], &width, &height, &why))) {
    if (error) *error = why;
    return false;
  }
  PosedImageSet result;
  result.root = root;
  if (has_intrinsics) result.cameras.push_back(intrinsics);
  std::map<std::pair<double, double>, int> camera_ids;
  int left_out = 0;
  for (const std::string& name : names) {
    const auto found = model.find(Stem(name));
    if (found == model.end()) {
      ++left_out;
      continue;
    }
    PosedImage image;
    image.name = name;
    image.image_path = JoinPath(root, name);
    image.has_pose = true;
    image.cam_from_world = found->second.cam_from_world;
    if (!has_intrinsics) {
      image.camera_id =
          CameraFor(found->second.focal, fixed_k, width, height, &result, &camera_ids);
    }
    result.images.push_back(std::move(image));
  }
  if (result.images.empty()) {
    if (error) *error = split_path + ": none of its images is in reconstruction.nvm";
    return false;
  }
  if (skipped) *skipped = left_out;
  *set = std::move(result);
  return true;
}

}  // namespace air_hloc
