// COLMAP's binary model files: little-endian, counts as uint64, ids as uint32 (cameras,
// images) or uint64 (3D points), names NUL-terminated.
#include <cstring>
#include <type_traits>

#include "air_hloc/io/colmap_model.h"
#include "air_hloc/util/file_util.h"

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "colmap_binary.cc reads COLMAP's little-endian files by memcpy: add byte swapping"
#endif

namespace air_hloc {
namespace {

// Bounds-checked reads; every count is checked against the bytes left before anything is
// allocated, so a corrupt count fails as "truncated" instead of exhausting memory.
class Reader {
 public:
  explicit Reader(const std::string& bytes) : bytes_(bytes) {}
  template <typename T>
  bool Get(T* value) {
    static_assert(std::is_trivially_copyable<T>::value, "plain values only");
    if (bytes_.size() - pos_ < sizeof(T)) return false;
    std::memcpy(value, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool GetName(std::string* name) {
    const size_t end = bytes_.find('\0', pos_);
    if (end == std::string::npos) return false;
    *name = bytes_.substr(pos_, end - pos_);
    pos_ = end + 1;
    return true;
  }
  // True when count records of at least record_bytes each can still follow.
  bool CanHold(uint64_t count, uint64_t record_bytes) const {
    return record_bytes == 0 || count <= (bytes_.size() - pos_) / record_bytes;
  }
  bool AtEnd() const { return pos_ == bytes_.size(); }

 private:
  const std::string& bytes_;
  size_t pos_ = 0;
};

class Writer {
 public:
  template <typename T>
  void Put(T value) {
    static_assert(std::is_trivially_copyable<T>::value, "plain values only");
    bytes_.append(reinterpret_cast<const char*>(&value), sizeof(T));
  }
  void PutName(const std::string& name) {
    bytes_.append(name);
    bytes_.push_back('\0');
  }
  const std::string& bytes() const { return bytes_; }

 private:
  std::string bytes_;
};

bool Fail(const std::string& path, const std::string& what, std::string* error) {
  *error = path + ": " + what;
  return false;
}

bool ReadCameras(const std::string& path, ColmapModel* model, std::string* error) {
  std::string bytes;
  if (!ReadFileToString(path, &bytes, error)) return false;
  Reader r(bytes);
  uint64_t count = 0;
  if (!r.Get(&count) || !r.CanHold(count, 24)) return Fail(path, "truncated", error);
  model->cameras.resize(count);
  for (ColmapCamera& c : model->cameras) {
    int32_t model_id = 0;
    uint64_t width = 0, height = 0;
    if (!r.Get(&c.camera_id) || !r.Get(&model_id) || !r.Get(&width) || !r.Get(&height))
      return Fail(path, "truncated", error);
    std::string name;
    if (!CameraModelFromColmapId(model_id, &c.camera.model, &name)) {
      return Fail(path,
                  "camera " + std::to_string(c.camera_id) + " uses COLMAP model " + name +
                      ", which air_hloc does not support",
                  error);
    }
    if (width == 0 || height == 0 || width > (1u << 30) || height > (1u << 30))
      return Fail(path, "camera " + std::to_string(c.camera_id) + " has a bad size", error);
    c.camera.width = static_cast<int>(width);
    c.camera.height = static_cast<int>(height);
    c.camera.params.resize(CameraModelNumParams(c.camera.model));
    for (double& p : c.camera.params) {
      if (!r.Get(&p)) return Fail(path, "truncated", error);
    }
  }
  if (!r.AtEnd()) return Fail(path, "has bytes after its last camera", error);
  return true;
}

bool ReadImages(const std::string& path, ColmapModel* model, std::string* error) {
  std::string bytes;
  if (!ReadFileToString(path, &bytes, error)) return false;
  Reader r(bytes);
  uint64_t count = 0;
  if (!r.Get(&count) || !r.CanHold(count, 73)) return Fail(path, "truncated", error);
  model->images.resize(count);
  for (ColmapImage& im : model->images) {
    double q[4], t[3];
    if (!r.Get(&im.image_id)) return Fail(path, "truncated", error);
    for (double& v : q)
      if (!r.Get(&v)) return Fail(path, "truncated", error);
    for (double& v : t)
      if (!r.Get(&v)) return Fail(path, "truncated", error);
    uint64_t num_points = 0;
    if (!r.Get(&im.camera_id) || !r.GetName(&im.name) || !r.Get(&num_points) ||
        !r.CanHold(num_points, 24)) {
      return Fail(path, "truncated", error);
    }
    im.cam_from_world =
        Rigid3d(Eigen::Quaterniond(q[0], q[1], q[2], q[3]), Eigen::Vector3d(t[0], t[1], t[2]));
    im.points2d.resize(num_points);
    im.point3d_ids.resize(num_points);
    for (uint64_t k = 0; k < num_points; ++k) {
      if (!r.Get(&im.points2d[k].x()) || !r.Get(&im.points2d[k].y()) || !r.Get(&im.point3d_ids[k]))
        return Fail(path, "truncated", error);
    }
  }
  if (!r.AtEnd()) return Fail(path, "has bytes after its last image", error);
  return true;
}

bool ReadPoints(const std::string& path, ColmapModel* model, std::string* error) {
  std::string bytes;
  if (!ReadFileToString(path, &bytes, error)) return false;
  Reader r(bytes);
  uint64_t count = 0;
  if (!r.Get(&count) || !r.CanHold(count, 51)) return Fail(path, "truncated", error);
  model->points3d.resize(count);
  for (ColmapPoint3D& p : model->points3d) {
    uint64_t track_length = 0;
    if (!r.Get(&p.point3d_id) || !r.Get(&p.xyz.x()) || !r.Get(&p.xyz.y()) || !r.Get(&p.xyz.z()) ||
        !r.Get(&p.rgb[0]) || !r.Get(&p.rgb[1]) || !r.Get(&p.rgb[2]) || !r.Get(&p.error) ||
        !r.Get(&track_length) || !r.CanHold(track_length, 8)) {
      return Fail(path, "truncated", error);
    }
    p.track.resize(track_length);
    for (ColmapTrackElement& t : p.track) {
      if (!r.Get(&t.image_id) || !r.Get(&t.point2d_idx)) return Fail(path, "truncated", error);
    }
  }
  if (!r.AtEnd()) return Fail(path, "has bytes after its last 3D point", error);
  return true;
}

}  // namespace

bool ReadColmapBinary(const std::string& dir, ColmapModel* model, std::string* error) {
  return ReadCameras(JoinPath(dir, "cameras.bin"), model, error) &&
         ReadImages(JoinPath(dir, "images.bin"), model, error) &&
         ReadPoints(JoinPath(dir, "points3D.bin"), model, error);
}

bool WriteColmapBinary(const std::string& dir, const ColmapModel& model, std::string* error) {
  Writer cameras;
  cameras.Put<uint64_t>(model.cameras.size());
  for (const ColmapCamera& c : model.cameras) {
    cameras.Put<uint32_t>(c.camera_id);
    cameras.Put<int32_t>(ColmapModelId(c.camera.model));
    cameras.Put<uint64_t>(c.camera.width);
    cameras.Put<uint64_t>(c.camera.height);
    for (double p : c.camera.params) cameras.Put<double>(p);
  }
  Writer images;
  images.Put<uint64_t>(model.images.size());
  for (const ColmapImage& im : model.images) {
    images.Put<uint32_t>(im.image_id);
    const Eigen::Quaterniond& q = im.cam_from_world.rotation;
    for (double v : {q.w(), q.x(), q.y(), q.z()}) images.Put<double>(v);
    for (int k = 0; k < 3; ++k) images.Put<double>(im.cam_from_world.translation[k]);
    images.Put<uint32_t>(im.camera_id);
    images.PutName(im.name);
    images.Put<uint64_t>(im.points2d.size());
    for (size_t k = 0; k < im.points2d.size(); ++k) {
      images.Put<double>(im.points2d[k].x());
      images.Put<double>(im.points2d[k].y());
      images.Put<int64_t>(im.point3d_ids[k]);
    }
  }
  Writer points;
  points.Put<uint64_t>(model.points3d.size());
  for (const ColmapPoint3D& p : model.points3d) {
    points.Put<int64_t>(p.point3d_id);
    for (int k = 0; k < 3; ++k) points.Put<double>(p.xyz[k]);
    for (int k = 0; k < 3; ++k) points.Put<uint8_t>(p.rgb[k]);
    points.Put<double>(p.error);
    points.Put<uint64_t>(p.track.size());
    for (const ColmapTrackElement& t : p.track) {
      points.Put<uint32_t>(t.image_id);
      points.Put<uint32_t>(t.point2d_idx);
    }
  }
  return WriteFileAtomically(JoinPath(dir, "cameras.bin"), cameras.bytes(), error) &&
         WriteFileAtomically(JoinPath(dir, "images.bin"), images.bytes(), error) &&
         WriteFileAtomically(JoinPath(dir, "points3D.bin"), points.bytes(), error);
}

}  // namespace air_hloc
