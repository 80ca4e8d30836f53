#include "map_file_sections.h"

namespace air_hloc {
namespace map_file_internal {
namespace {

// Counts an aggregate's fields (the largest N for which T{x1, ..., xN} compiles), so that a
// field added to a stored options struct breaks the build here instead of silently not
// being saved.
struct AnyField {
  template <typename U>
  operator U() const;  // declared only: used in unevaluated contexts
};
// The fallback comes first so that the recursive call below can see it.
template <typename T, typename... Fields>
constexpr size_t FieldCount(long) {
  return sizeof...(Fields);
}
template <typename T, typename... Fields>
constexpr auto FieldCount(int) -> decltype(T{Fields{}..., AnyField{}}, size_t{}) {
  return FieldCount<T, Fields..., AnyField>(0);
}
static_assert(FieldCount<SiftOptions>(0) == 9,
              "SiftOptions changed: store the new field in map_file_sections.cc and bump "
              "kMapFileVersion");
static_assert(FieldCount<CalibratedThresholds>(0) == 3,
              "CalibratedThresholds changed: store the new field in map_file_sections.cc and "
              "bump kMapFileVersion");
static_assert(FieldCount<BackendSpec>(0) == 4,
              "BackendSpec changed: store the new field in map_file_sections.cc and bump "
              "kMapFileVersion");

}  // namespace

std::string WriteCameras(const std::vector<Camera>& cameras) {
  ByteWriter w;
  w.Put<uint32_t>(static_cast<uint32_t>(cameras.size()));
  for (const Camera& camera : cameras) {
    w.Put<uint32_t>(static_cast<uint32_t>(camera.model));
    w.Put<int32_t>(camera.width);
    w.Put<int32_t>(camera.height);
    w.Put<uint32_t>(static_cast<uint32_t>(camera.params.size()));
    for (double p : camera.params) w.Put<double>(p);
  }
  return std::move(w.bytes());
}

bool ParseCameras(const Span& span, std::vector<Camera>* cameras, std::string* error) {
  ByteReader r(span.data, span.size);
  uint32_t count;
  if (!r.Get(&count) || count > r.remaining() / 16) {
    *error = "bad camera count";
    return false;
  }
  cameras->resize(count);
  for (Camera& camera : *cameras) {
    uint32_t model, num_params;
    int32_t width, height;
    if (!r.Get(&model) || !r.Get(&width) || !r.Get(&height) || !r.Get(&num_params) ||
        model > static_cast<uint32_t>(kLastCameraModel) || num_params > 64) {
      *error = "bad camera record";
      return false;
    }
    camera.model = static_cast<CameraModel>(model);
    camera.width = width;
    camera.height = height;
    camera.params.resize(num_params);
    for (double& p : camera.params) {
      if (!r.Get(&p)) {
        *error = "truncated camera parameters";
        return false;
      }
    }
  }
  return true;
}

std::string WriteImages(const Map& map, uint64_t* total_keypoints, uint64_t* descriptor_dim) {
  // A memory-mapped map's features are in its mapping.
  const MappedFeatures* mapped = map.mapped_features.get();
  *total_keypoints = 0;
  *descriptor_dim = 0;
  ByteWriter w;
  w.Put<uint64_t>(map.images.size());
  for (int i = 0; i < map.NumImages(); ++i) {
    const MapImage& image = map.images[i];
    w.PutString(image.name);
    w.Put<int32_t>(image.camera_id);
    const Eigen::Quaterniond& q = image.cam_from_world.rotation;
    for (double v : {q.w(), q.x(), q.y(), q.z()}) w.Put<double>(v);
    for (int k = 0; k < 3; ++k) w.Put<double>(image.cam_from_world.translation[k]);
    const uint64_t n = static_cast<uint64_t>(map.Features(i).size);
    const uint64_t dim = mapped ? mapped->descriptor_dim : image.features.descriptors.cols();
    w.Put<uint64_t>(n);
    w.Put<uint32_t>(static_cast<uint32_t>(dim));
    *total_keypoints += n;
    if (n > 0) *descriptor_dim = dim;
  }
  return std::move(w.bytes());
}

bool ParseImages(const Span& span, std::vector<MapImage>* images, std::vector<ImageRecord>* records,
                 std::string* error) {
  ByteReader r(span.data, span.size);
  uint64_t count;
  // 4 (name length) + 4 (camera) + 56 (pose) + 8 (keypoints) + 4 (dim) bytes at least.
  constexpr uint64_t kMinRecord = 76;
  if (!r.Get(&count) || count > r.remaining() / kMinRecord) {
    *error = "bad image count";
    return false;
  }
  images->resize(count);
  records->resize(count);
  for (uint64_t i = 0; i < count; ++i) {
    MapImage& image = (*images)[i];
    double q[4], t[3];
    bool ok = r.GetString(&image.name) && r.Get(&image.camera_id);
    for (double& v : q) ok = ok && r.Get(&v);
    for (double& v : t) ok = ok && r.Get(&v);
    ok = ok && r.Get(&(*records)[i].num_keypoints) && r.Get(&(*records)[i].descriptor_dim);
    if (!ok) {
      *error = "truncated image record " + std::to_string(i);
      return false;
    }
    image.cam_from_world.rotation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
    image.cam_from_world.translation = Eigen::Vector3d(t[0], t[1], t[2]);
  }
  return true;
}

std::string WritePoints(const std::vector<MapPoint>& points) {
  ByteWriter w;
  w.Put<uint64_t>(points.size());
  for (const MapPoint& p : points) {
    w.Put<double>(p.xyz.x());
    w.Put<double>(p.xyz.y());
    w.Put<double>(p.xyz.z());
    w.Put<float>(p.error);
    w.Put<int32_t>(p.track_length);
  }
  return std::move(w.bytes());
}

bool ParsePoints(const Span& span, std::vector<MapPoint>* points, std::string* error) {
  ByteReader r(span.data, span.size);
  uint64_t count;
  constexpr uint64_t kRecord = 3 * 8 + 4 + 4;
  if (!r.Get(&count) || count != r.remaining() / kRecord || r.remaining() % kRecord != 0) {
    *error = "bad 3D point count";
    return false;
  }
  points->resize(count);
  for (MapPoint& p : *points) {
    r.Get(&p.xyz.x());
    r.Get(&p.xyz.y());
    r.Get(&p.xyz.z());
    r.Get(&p.error);
    r.Get(&p.track_length);
  }
  return true;
}

std::string WriteGlobalModel(const std::string& name) {
  ByteWriter w;
  w.PutString(name);
  return std::move(w.bytes());
}

bool ParseGlobalModel(const Span& span, std::string* name, std::string* error) {
  ByteReader r(span.data, span.size);
  if (r.GetString(name)) return true;
  *error = "bad global model name";
  return false;
}

std::string WriteVladParams(const VladModel& vlad) {
  ByteWriter w;
  w.Put<double>(vlad.power);
  w.Put<int32_t>(vlad.max_descriptors);
  return std::move(w.bytes());
}

bool ParseVladParams(const Span& span, VladModel* vlad, std::string* error) {
  ByteReader r(span.data, span.size);
  int32_t max_descriptors = 0;
  if (!r.Get(&vlad->power) || !r.Get(&max_descriptors)) {
    *error = "truncated VLAD section";
    return false;
  }
  if (max_descriptors < 0) {
    *error = "negative VLAD descriptor cap";
    return false;
  }
  vlad->max_descriptors = max_descriptors;
  return true;
}

std::string WriteSift(const SiftOptions& s) {
  ByteWriter w;
  w.Put<int32_t>(s.max_keypoints);
  w.Put<int32_t>(s.max_image_size);
  w.Put<double>(s.contrast_threshold);
  w.Put<double>(s.edge_threshold);
  w.Put<int32_t>(s.octave_layers);
  w.Put<uint8_t>(s.upsample_first_octave ? 1 : 0);
  w.Put<uint8_t>(s.normalize_contrast ? 1 : 0);
  w.Put<uint8_t>(s.root_sift ? 1 : 0);
  w.Put<uint8_t>(static_cast<uint8_t>(s.descriptor_precision));
  return std::move(w.bytes());
}

bool ParseSift(const Span& span, SiftOptions* sift, std::string* error) {
  ByteReader r(span.data, span.size);
  int32_t max_keypoints, max_image_size, octave_layers;
  uint8_t upsample, normalize, root, precision;
  if (!r.Get(&max_keypoints) || !r.Get(&max_image_size) || !r.Get(&sift->contrast_threshold) ||
      !r.Get(&sift->edge_threshold) || !r.Get(&octave_layers) || !r.Get(&upsample) ||
      !r.Get(&normalize) || !r.Get(&root) || !r.Get(&precision)) {
    *error = "truncated SIFT options";
    return false;
  }
  if (precision > static_cast<uint8_t>(DescriptorPrecision::kUint8)) {
    *error = "unknown descriptor precision " + std::to_string(precision);
    return false;
  }
  sift->descriptor_precision = static_cast<DescriptorPrecision>(precision);
  sift->max_keypoints = max_keypoints;
  sift->max_image_size = max_image_size;
  sift->octave_layers = octave_layers;
  sift->upsample_first_octave = upsample != 0;
  sift->normalize_contrast = normalize != 0;
  sift->root_sift = root != 0;
  return true;
}

std::string WriteCalibration(const CalibratedThresholds& calibrated) {
  ByteWriter w;
  w.Put<uint8_t>(calibrated.valid ? 1 : 0);
  w.Put<double>(calibrated.gamma_low);
  w.Put<double>(calibrated.gamma_high);
  return std::move(w.bytes());
}

bool ParseCalibration(const Span& span, CalibratedThresholds* c, std::string* error) {
  ByteReader r(span.data, span.size);
  uint8_t valid;
  if (!r.Get(&valid) || !r.Get(&c->gamma_low) || !r.Get(&c->gamma_high)) {
    *error = "truncated calibration";
    return false;
  }
  c->valid = valid != 0;
  return true;
}

std::string WriteBackends(const MapBackends& backends) {
  ByteWriter w;
  for (const BackendSpec* b : {&backends.local, &backends.global}) {
    w.PutString(b->kind);
    w.PutString(b->name);
    w.PutString(b->config);
    w.PutString(b->model_sha256);
  }
  return std::move(w.bytes());
}

bool ParseBackends(const Span& span, MapBackends* backends, std::string* error) {
  ByteReader r(span.data, span.size);
  for (BackendSpec* b : {&backends->local, &backends->global}) {
    if (!r.GetString(&b->kind) || !r.GetString(&b->name) || !r.GetString(&b->config) ||
        !r.GetString(&b->model_sha256)) {
      *error = "truncated backends section";
      return false;
    }
    if (b->kind.empty()) {
      *error = "a backend without a kind";
      return false;
    }
  }
  return true;
}

std::string WriteTrust(const TrustModel& t) {
  ByteWriter w;
  w.Put<uint8_t>(1);
  w.Put<int32_t>(TrustEvidence::kNumFeatures);
  for (const auto* v : {&t.mean, &t.scale, &t.weights}) {
    for (int i = 0; i < TrustEvidence::kNumFeatures; ++i) w.Put<double>((*v)(i));
  }
  w.Put<double>(t.bias);
  w.Put<double>(t.min_score);
  w.Put<double>(t.covariance_scale);
  w.Put<double>(t.rotation_floor_rad2);
  w.Put<double>(t.position_floor_m2);
  w.Put<double>(t.min_verified_view);
  return std::move(w.bytes());
}

bool ParseTrust(const Span& span, TrustModel* t, std::string* error) {
  ByteReader r(span.data, span.size);
  uint8_t valid;
  int32_t num_features;
  if (!r.Get(&valid) || !r.Get(&num_features)) {
    *error = "truncated trust model";
    return false;
  }
  if (num_features != TrustEvidence::kNumFeatures) {
    // A model over other evidence (another build's) cannot be applied: the map loads as
    // one without a model, and air_hloc_calibrate fits a new one.
    *t = TrustModel();
    t->unusable_num_features = num_features;
    return true;
  }
  for (auto* v : {&t->mean, &t->scale, &t->weights}) {
    for (int i = 0; i < num_features; ++i) {
      if (!r.Get(&(*v)(i))) {
        *error = "truncated trust model";
        return false;
      }
    }
  }
  if (!r.Get(&t->bias) || !r.Get(&t->min_score) || !r.Get(&t->covariance_scale) ||
      !r.Get(&t->rotation_floor_rad2) || !r.Get(&t->position_floor_m2) ||
      !r.Get(&t->min_verified_view)) {
    *error = "truncated trust model";
    return false;
  }
  t->valid = valid != 0;
  return !t->valid || t->Validate(error);
}

}  // namespace map_file_internal
}  // namespace air_hloc
