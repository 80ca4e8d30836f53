// COLMAP's text model files: '#' comment lines, one camera / 3D point per line, two lines per
// image (the second, its points2D, may be empty).
#include <cerrno>
#include <cstdlib>
#include <iomanip>
#include <limits>
#include <sstream>

#include "air_hloc/io/colmap_model.h"
#include "air_hloc/util/file_util.h"
#include "air_hloc/util/text_parse.h"

namespace air_hloc {
namespace {

bool ParseInt64(const std::string& token, int64_t* value) {
  if (token.empty()) return false;
  errno = 0;
  char* end = nullptr;
  const long long v = std::strtoll(token.c_str(), &end, 10);
  if (end != token.c_str() + token.size() || errno == ERANGE) return false;
  *value = v;
  return true;
}

bool ParseUint32(const std::string& token, uint32_t* value) {
  int64_t v = 0;
  if (!ParseInt64(token, &v) || v < 0 || v > std::numeric_limits<uint32_t>::max()) return false;
  *value = static_cast<uint32_t>(v);
  return true;
}

struct TextFile {
  std::string path;
  std::vector<std::string> lines;
  bool Fail(size_t line, const std::string& what, std::string* error) const {
    *error = path + ":" + std::to_string(line + 1) + ": " + what;
    return false;
  }
};

bool Load(const std::string& path, TextFile* file, std::string* error) {
  std::string text;
  if (!ReadFileToString(path, &text, error)) return false;
  file->path = path;
  file->lines = SplitLines(text);
  return true;
}

bool ParseCamera(const TextFile& f, size_t i, ColmapCamera* c, std::string* error) {
  const std::vector<std::string> t = SplitWhitespace(f.lines[i]);
  if (t.size() < 4) return f.Fail(i, "expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS...", error);
  if (!ParseUint32(t[0], &c->camera_id)) return f.Fail(i, "bad CAMERA_ID '" + t[0] + "'", error);
  if (!CameraModelFromName(t[1], &c->camera.model) || ColmapModelId(c->camera.model) < 0)
    return f.Fail(i, "camera model " + t[1] + " is not one air_hloc supports", error);
  if (!ParseInt(t[2], &c->camera.width) || !ParseInt(t[3], &c->camera.height))
    return f.Fail(i, "bad WIDTH or HEIGHT", error);
  const size_t n = CameraModelNumParams(c->camera.model);
  if (t.size() != 4 + n) {
    return f.Fail(i,
                  t[1] + " takes " + std::to_string(n) + " parameters, the line has " +
                      std::to_string(t.size() - 4),
                  error);
  }
  c->camera.params.resize(n);
  for (size_t k = 0; k < n; ++k) {
    if (!ParseDouble(t[4 + k], &c->camera.params[k]))
      return f.Fail(i, "bad parameter '" + t[4 + k] + "'", error);
  }
  return true;
}

bool ParseImage(const TextFile& f, size_t i, ColmapImage* im, std::string* error) {
  const std::vector<std::string> t = SplitWhitespace(f.lines[i]);
  if (t.size() != 10)
    return f.Fail(i, "expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME", error);
  double v[7];
  if (!ParseUint32(t[0], &im->image_id)) return f.Fail(i, "bad IMAGE_ID '" + t[0] + "'", error);
  for (int k = 0; k < 7; ++k) {
    if (!ParseDouble(t[1 + k], &v[k])) return f.Fail(i, "bad pose value '" + t[1 + k] + "'", error);
  }
  if (!ParseUint32(t[8], &im->camera_id)) return f.Fail(i, "bad CAMERA_ID '" + t[8] + "'", error);
  im->name = t[9];
  im->cam_from_world =
      Rigid3d(Eigen::Quaterniond(v[0], v[1], v[2], v[3]), Eigen::Vector3d(v[4], v[5], v[6]));
  return true;
}

bool ParsePoints2D(const TextFile& f, size_t i, ColmapImage* im, std::string* error) {
  const std::vector<std::string> t = SplitWhitespace(f.lines[i]);
  if (t.size() % 3 != 0) return f.Fail(i, "points2D need X Y POINT3D_ID triples", error);
  im->points2d.resize(t.size() / 3);
  im->point3d_ids.resize(t.size() / 3);
  for (size_t k = 0; k < t.size() / 3; ++k) {
    if (!ParseDouble(t[3 * k], &im->points2d[k].x()) ||
        !ParseDouble(t[3 * k + 1], &im->points2d[k].y()) ||
        !ParseInt64(t[3 * k + 2], &im->point3d_ids[k])) {
      return f.Fail(i, "bad point2D " + std::to_string(k), error);
    }
  }
  return true;
}

bool ParsePoint(const TextFile& f, size_t i, ColmapPoint3D* p, std::string* error) {
  const std::vector<std::string> t = SplitWhitespace(f.lines[i]);
  if (t.size() < 8 || (t.size() - 8) % 2 != 0)
    return f.Fail(i, "expected POINT3D_ID X Y Z R G B ERROR (IMAGE_ID POINT2D_IDX)...", error);
  if (!ParseInt64(t[0], &p->point3d_id)) return f.Fail(i, "bad POINT3D_ID '" + t[0] + "'", error);
  for (int k = 0; k < 3; ++k) {
    if (!ParseDouble(t[1 + k], &p->xyz[k])) return f.Fail(i, "bad coordinate", error);
    int c = 0;
    if (!ParseInt(t[4 + k], &c) || c < 0 || c > 255) return f.Fail(i, "bad colour", error);
    p->rgb[k] = static_cast<uint8_t>(c);
  }
  if (!ParseDouble(t[7], &p->error)) return f.Fail(i, "bad ERROR '" + t[7] + "'", error);
  p->track.resize((t.size() - 8) / 2);
  for (size_t k = 0; k < p->track.size(); ++k) {
    if (!ParseUint32(t[8 + 2 * k], &p->track[k].image_id) ||
        !ParseUint32(t[9 + 2 * k], &p->track[k].point2d_idx)) {
      return f.Fail(i, "bad track element " + std::to_string(k), error);
    }
  }
  return true;
}

std::string Num(double v) {
  std::ostringstream s;
  s << std::setprecision(17) << v;
  return s.str();
}

}  // namespace

bool ReadColmapText(const std::string& dir, ColmapModel* model, std::string* error) {
  TextFile f;
  if (!Load(JoinPath(dir, "cameras.txt"), &f, error)) return false;
  for (size_t i = 0; i < f.lines.size(); ++i) {
    if (IsBlankOrComment(f.lines[i])) continue;
    model->cameras.emplace_back();
    if (!ParseCamera(f, i, &model->cameras.back(), error)) return false;
  }
  if (!Load(JoinPath(dir, "images.txt"), &f, error)) return false;
  for (size_t i = 0; i < f.lines.size(); ++i) {
    if (IsBlankOrComment(f.lines[i])) continue;
    model->images.emplace_back();
    if (!ParseImage(f, i, &model->images.back(), error)) return false;
    // The points2D line follows unconditionally, and may be empty; a last image may also
    // have none at all.
    if (++i < f.lines.size() && !ParsePoints2D(f, i, &model->images.back(), error)) return false;
  }
  if (!Load(JoinPath(dir, "points3D.txt"), &f, error)) return false;
  for (size_t i = 0; i < f.lines.size(); ++i) {
    if (IsBlankOrComment(f.lines[i])) continue;
    model->points3d.emplace_back();
    if (!ParsePoint(f, i, &model->points3d.back(), error)) return false;
  }
  return true;
}

bool WriteColmapText(const std::string& dir, const ColmapModel& model, std::string* error) {
  std::ostringstream cameras;
  cameras << "# Camera list with one line of data per camera:\n"
          << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
          << "# Number of cameras: " << model.cameras.size() << "\n";
  for (const ColmapCamera& c : model.cameras) {
    cameras << c.camera_id << " " << CameraModelName(c.camera.model) << " " << c.camera.width << " "
            << c.camera.height;
    for (double p : c.camera.params) cameras << " " << Num(p);
    cameras << "\n";
  }
  std::ostringstream images;
  size_t observations = 0;
  for (const ColmapImage& im : model.images) {
    for (int64_t id : im.point3d_ids) observations += id != kColmapNoPoint3D;
  }
  images << "# Image list with two lines of data per image:\n"
         << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
         << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
         << "# Number of images: " << model.images.size() << ", mean observations per image: "
         << (model.images.empty() ? 0.0 : static_cast<double>(observations) / model.images.size())
         << "\n";
  for (const ColmapImage& im : model.images) {
    const Eigen::Quaterniond& q = im.cam_from_world.rotation;
    const Eigen::Vector3d& t = im.cam_from_world.translation;
    images << im.image_id << " " << Num(q.w()) << " " << Num(q.x()) << " " << Num(q.y()) << " "
           << Num(q.z()) << " " << Num(t.x()) << " " << Num(t.y()) << " " << Num(t.z()) << " "
           << im.camera_id << " " << im.name << "\n";
    for (size_t k = 0; k < im.points2d.size(); ++k) {
      images << (k ? " " : "") << Num(im.points2d[k].x()) << " " << Num(im.points2d[k].y()) << " "
             << im.point3d_ids[k];
    }
    images << "\n";
  }
  std::ostringstream points;
  double track_sum = 0;
  for (const ColmapPoint3D& p : model.points3d) track_sum += p.track.size();
  points << "# 3D point list with one line of data per point:\n"
         << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
         << "# Number of points: " << model.points3d.size() << ", mean track length: "
         << (model.points3d.empty() ? 0.0 : track_sum / model.points3d.size()) << "\n";
  for (const ColmapPoint3D& p : model.points3d) {
    points << p.point3d_id << " " << Num(p.xyz.x()) << " " << Num(p.xyz.y()) << " "
           << Num(p.xyz.z()) << " " << int(p.rgb[0]) << " " << int(p.rgb[1]) << " " << int(p.rgb[2])
           << " " << Num(p.error);
    for (const ColmapTrackElement& t : p.track) points << " " << t.image_id << " " << t.point2d_idx;
    points << "\n";
  }
  return WriteFileAtomically(JoinPath(dir, "cameras.txt"), cameras.str(), error) &&
         WriteFileAtomically(JoinPath(dir, "images.txt"), images.str(), error) &&
         WriteFileAtomically(JoinPath(dir, "points3D.txt"), points.str(), error);
}

}  // namespace air_hloc
