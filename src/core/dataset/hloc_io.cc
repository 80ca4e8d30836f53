#include "air_hloc/dataset/hloc_io.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <unordered_set>

#include "air_hloc/util/file_util.h"
#include "air_hloc/util/text_parse.h"

namespace air_hloc {
namespace {

std::string Where(const std::string& path, int line) {
  return path + ":" + std::to_string(line) + ": ";
}

bool HasWhitespace(const std::string& s) {
  for (char c : s) {
    if (std::isspace(static_cast<unsigned char>(c))) return true;
  }
  return false;
}

}  // namespace

bool ParseQueryLine(const std::string& line, QueryEntry* entry, std::string* error) {
  const std::vector<std::string> tokens = SplitWhitespace(line);
  if (tokens.size() < 4) {
    if (error) *error = "expected \"name MODEL width height params...\", found '" + line + "'";
    return false;
  }
  QueryEntry result;
  result.name = tokens[0];
  CameraModel model;
  if (!CameraModelFromName(tokens[1], &model)) {
    if (error) {
      *error = "unknown camera model '" + tokens[1] +
               "' (expected SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, "
               "FULL_OPENCV or OPENCV_FISHEYE)";
    }
    return false;
  }
  result.camera.model = model;
  if (!ParseInt(tokens[2], &result.camera.width) || !ParseInt(tokens[3], &result.camera.height) ||
      result.camera.width <= 0 || result.camera.height <= 0) {
    if (error)
      *error = "width and height must be positive integers, found '" + tokens[2] + "' '" +
               tokens[3] + "'";
    return false;
  }
  const int expected = CameraModelNumParams(model);
  const int found = static_cast<int>(tokens.size()) - 4;
  if (found != expected) {
    if (error) {
      *error = tokens[1] + " takes " + std::to_string(expected) + " parameters, found " +
               std::to_string(found) + (found > expected ? " (names may not contain spaces)" : "");
    }
    return false;
  }
  for (int i = 0; i < found; ++i) {
    double value;
    if (!ParseDouble(tokens[4 + i], &value)) {
      if (error)
        *error = "parameter " + std::to_string(i + 1) + " is not a finite number: '" +
                 tokens[4 + i] + "'";
      return false;
    }
    result.camera.params.push_back(value);
  }
  std::string why;
  if (!result.camera.IsValid(&why)) {
    if (error) *error = "invalid camera: " + why;
    return false;
  }
  *entry = std::move(result);
  return true;
}

bool ReadQueryList(const std::string& path, std::vector<QueryEntry>* queries, std::string* error) {
  std::string text;
  if (!ReadFileToString(path, &text, error)) return false;
  const std::vector<std::string> lines = SplitLines(text);
  std::vector<QueryEntry> result;
  std::unordered_set<std::string> names;
  for (size_t i = 0; i < lines.size(); ++i) {
    if (IsBlankOrComment(lines[i])) continue;
    const int line_no = static_cast<int>(i) + 1;
    QueryEntry entry;
    std::string line_error;
    if (!ParseQueryLine(lines[i], &entry, &line_error)) {
      if (error) *error = Where(path, line_no) + line_error;
      return false;
    }
    if (!names.insert(entry.name).second) {
      if (error) *error = Where(path, line_no) + "query '" + entry.name + "' listed twice";
      return false;
    }
    result.push_back(std::move(entry));
  }
  if (result.empty()) {
    if (error) *error = path + ": no queries";
    return false;
  }
  *queries = std::move(result);
  return true;
}

bool WriteResults(const std::string& path, const std::vector<PoseResult>& results,
                  std::string* error) {
  std::string text;
  char buffer[512];
  for (const PoseResult& r : results) {
    if (r.name.empty() || HasWhitespace(r.name)) {
      if (error)
        *error = "cannot write " + path + ": result name '" + r.name +
                 "' is empty or contains whitespace";
      return false;
    }
    const Eigen::Quaterniond& q = r.cam_from_world.rotation;
    const Eigen::Vector3d& t = r.cam_from_world.translation;
    // %.17g round-trips doubles exactly.
    std::snprintf(buffer, sizeof(buffer), " %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", q.w(),
                  q.x(), q.y(), q.z(), t.x(), t.y(), t.z());
    text += r.name;
    text += buffer;
  }
  return WriteFileAtomically(path, text, error);
}

bool ReadResults(const std::string& path, std::vector<PoseResult>* results, std::string* error) {
  std::string text;
  if (!ReadFileToString(path, &text, error)) return false;
  const std::vector<std::string> lines = SplitLines(text);
  std::vector<PoseResult> parsed;
  std::unordered_set<std::string> names;
  for (size_t i = 0; i < lines.size(); ++i) {
    if (IsBlankOrComment(lines[i])) continue;
    const int line_no = static_cast<int>(i) + 1;
    const std::vector<std::string> tokens = SplitWhitespace(lines[i]);
    if (tokens.size() != 8) {
      if (error) {
        *error = Where(path, line_no) +
                 "expected \"name qw qx qy qz tx ty tz\" (8 fields), found " +
                 std::to_string(tokens.size());
      }
      return false;
    }
    double v[7];
    for (int k = 0; k < 7; ++k) {
      if (!ParseDouble(tokens[1 + k], &v[k])) {
        if (error) *error = Where(path, line_no) + "not a finite number: '" + tokens[1 + k] + "'";
        return false;
      }
    }
    Eigen::Quaterniond q(v[0], v[1], v[2], v[3]);
    const double norm = q.norm();
    if (norm < 1e-6) {
      if (error) *error = Where(path, line_no) + "zero quaternion";
      return false;
    }
    if (std::abs(norm - 1.0) > 1e-3) {
      if (error) {
        *error = Where(path, line_no) + "quaternion is not unit length (norm " +
                 std::to_string(norm) + ")";
      }
      return false;
    }
    if (!names.insert(tokens[0]).second) {
      if (error) *error = Where(path, line_no) + "result for '" + tokens[0] + "' listed twice";
      return false;
    }
    PoseResult r;
    r.name = tokens[0];
    // Renormalise only what is visibly off, so a written result reads back bit-identical.
    if (std::abs(norm - 1.0) > 1e-12) q.normalize();
    r.cam_from_world = Rigid3d(q, Eigen::Vector3d(v[4], v[5], v[6]));
    parsed.push_back(std::move(r));
  }
  *results = std::move(parsed);
  return true;
}

bool WriteCovariances(const std::string& path, const std::vector<PoseCovariance>& covariances,
                      std::string* error) {
  std::string text;
  char buffer[32];
  for (const PoseCovariance& c : covariances) {
    if (c.name.empty() || HasWhitespace(c.name)) {
      if (error)
        *error = "cannot write " + path + ": name '" + c.name + "' is empty or contains whitespace";
      return false;
    }
    text += c.name;
    for (int r = 0; r < 6; ++r) {
      for (int k = 0; k < 6; ++k) {
        std::snprintf(buffer, sizeof(buffer), " %.17g", c.covariance(r, k));
        text += buffer;
      }
    }
    text += '\n';
  }
  return WriteFileAtomically(path, text, error);
}

bool ReadCovariances(const std::string& path, std::vector<PoseCovariance>* covariances,
                     std::string* error) {
  std::string text;
  if (!ReadFileToString(path, &text, error)) return false;
  const std::vector<std::string> lines = SplitLines(text);
  std::vector<PoseCovariance> parsed;
  std::unordered_set<std::string> names;
  for (size_t i = 0; i < lines.size(); ++i) {
    if (IsBlankOrComment(lines[i])) continue;
    const int line_no = static_cast<int>(i) + 1;
    const std::vector<std::string> tokens = SplitWhitespace(lines[i]);
    if (tokens.size() != 37) {
      if (error) {
        *error = Where(path, line_no) + "expected a name and 36 covariance entries, found " +
                 std::to_string(tokens.size()) + " fields";
      }
      return false;
    }
    PoseCovariance c;
    c.name = tokens[0];
    for (int k = 0; k < 36; ++k) {
      if (!ParseDouble(tokens[1 + k], &c.covariance(k / 6, k % 6))) {
        if (error) *error = Where(path, line_no) + "not a finite number: '" + tokens[1 + k] + "'";
        return false;
      }
    }
    const double asym = (c.covariance - c.covariance.transpose()).cwiseAbs().maxCoeff();
    if (asym > 1e-9 * std::max(1e-300, c.covariance.cwiseAbs().maxCoeff())) {
      if (error) *error = Where(path, line_no) + "covariance is not symmetric";
      return false;
    }
    if (!names.insert(c.name).second) {
      if (error) *error = Where(path, line_no) + "covariance for '" + c.name + "' listed twice";
      return false;
    }
    parsed.push_back(std::move(c));
  }
  *covariances = std::move(parsed);
  return true;
}

}  // namespace air_hloc
