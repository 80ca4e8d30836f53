#include "air_hloc/map/map_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <stdexcept>
#include <vector>

#include "air_hloc/map/descriptor_codec.h"
#include "air_hloc/util/file_util.h"
#include "air_hloc/util/mapping_guard.h"

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "map_file.cc writes and reads the little-endian layout by memcpy: add byte swapping"
#endif

namespace air_hloc {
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
              "SiftOptions changed: store the new field in map_file.cc and bump kMapFileVersion");
static_assert(FieldCount<CalibratedThresholds>(0) == 3,
              "CalibratedThresholds changed: store the new field in map_file.cc and bump "
              "kMapFileVersion");
static_assert(FieldCount<BackendSpec>(0) == 4,
              "BackendSpec changed: store the new field in map_file.cc and bump kMapFileVersion");

constexpr char kMagic[8] = {'A', 'I', 'R', 'H', 'L', 'O', 'C', '\0'};
constexpr size_t kHeaderSize = 24;
constexpr size_t kTableEntrySize = 24;
constexpr size_t kAlignment = 64;
constexpr size_t kArrayHeaderSize = 64;
constexpr size_t kChecksumSize = 4;

constexpr uint32_t Tag(const char (&s)[5]) {
  return static_cast<uint32_t>(static_cast<uint8_t>(s[0])) |
         static_cast<uint32_t>(static_cast<uint8_t>(s[1])) << 8 |
         static_cast<uint32_t>(static_cast<uint8_t>(s[2])) << 16 |
         static_cast<uint32_t>(static_cast<uint8_t>(s[3])) << 24;
}

constexpr uint32_t kTagCameras = Tag("CAMS");
constexpr uint32_t kTagImages = Tag("IMGS");
constexpr uint32_t kTagKeypoints = Tag("KPTS");
constexpr uint32_t kTagScales = Tag("SCAL");
constexpr uint32_t kTagDescriptors = Tag("DESC");
constexpr uint32_t kTagPointIds = Tag("P3ID");
constexpr uint32_t kTagPoints = Tag("PTS3");
constexpr uint32_t kTagGlobal = Tag("GDSC");
constexpr uint32_t kTagGlobalModel = Tag("GMOD");
constexpr uint32_t kTagVlad = Tag("VLAD");
constexpr uint32_t kTagVladCenters = Tag("VCEN");
constexpr uint32_t kTagVladPcaMean = Tag("VPMN");
constexpr uint32_t kTagVladPcaProjection = Tag("VPPJ");
constexpr uint32_t kTagSift = Tag("SIFT");
constexpr uint32_t kTagCalibration = Tag("CALB");
constexpr uint32_t kTagBackends = Tag("BKND");
// Optional: maps without it load with no trust model (the behaviour before it existed).
constexpr uint32_t kTagTrust = Tag("TRST");

// Element types of array sections. Descriptors use the map's DescriptorPrecision.
enum DType : uint32_t { kFloat32 = 1, kInt64 = 2, kFloat16 = 3, kUint8 = 4 };

uint64_t ElementSize(DType dtype) {
  switch (dtype) {
    case kFloat32:
      return 4;
    case kInt64:
      return 8;
    case kFloat16:
      return 2;
    case kUint8:
      return 1;
  }
  return 1;
}

DescriptorPrecision DescriptorEncoding(DType dtype) {
  switch (dtype) {
    case kFloat16:
      return DescriptorPrecision::kFloat16;
    case kUint8:
      return DescriptorPrecision::kUint8;
    default:
      return DescriptorPrecision::kFloat32;
  }
}

DType DescriptorDType(DescriptorPrecision precision) {
  switch (precision) {
    case DescriptorPrecision::kFloat16:
      return kFloat16;
    case DescriptorPrecision::kUint8:
      return kUint8;
    default:
      return kFloat32;
  }
}

std::string TagName(uint32_t tag) {
  std::string name(4, ' ');
  for (int i = 0; i < 4; ++i) name[i] = static_cast<char>((tag >> (8 * i)) & 0xff);
  return name;
}

size_t AlignUp(size_t value) { return (value + kAlignment - 1) / kAlignment * kAlignment; }

uint32_t Crc(uint32_t crc, const void* data, size_t size) {
  return static_cast<uint32_t>(crc32_z(crc, static_cast<const Bytef*>(data), size));
}

// ---------------------------------------------------------------------------------------
// Writing.

class ByteWriter {
 public:
  template <typename T>
  void Put(T value) {
    static_assert(std::is_trivially_copyable<T>::value, "plain values only");
    const char* p = reinterpret_cast<const char*>(&value);
    bytes_.append(p, sizeof(T));
  }
  void PutString(const std::string& s) {
    Put<uint32_t>(static_cast<uint32_t>(s.size()));
    bytes_.append(s);
  }
  std::string& bytes() { return bytes_; }

 private:
  std::string bytes_;
};

// Borrowed array data, written as is or converted from float32 on the fly (descriptors at
// reduced precision), so the map is never copied whole.
// kMappedImage: one image of a memory-mapped map, decoded through Map::Descriptors when
// written and encoded as `target`, so that no more than one image is decoded at a time.
struct Chunk {
  enum Encoding { kRaw, kFloatToHalf, kFloatToUint8, kMappedImage };
  const void* data = nullptr;  // kMappedImage: the Map
  size_t count = 0;            // bytes for kRaw, floats otherwise
  Encoding encoding = kRaw;
  int image = -1;  // kMappedImage
  DType target = kFloat32;

  size_t Bytes() const {
    switch (encoding) {
      case kRaw:
      case kFloatToUint8:
        return count;
      case kFloatToHalf:
        return 2 * count;
      case kMappedImage:
        return ElementSize(target) * count;
    }
    return count;
  }
};

// A section is a small serialised part plus borrowed data chunks (the big arrays).
struct OutSection {
  uint32_t tag = 0;
  std::string head;
  std::vector<Chunk> chunks;
  size_t offset = 0;

  void AddRaw(const void* data, size_t bytes) {
    if (bytes > 0) chunks.push_back({data, bytes, Chunk::kRaw});
  }
  size_t Size() const {
    size_t size = head.size();
    for (const Chunk& chunk : chunks) size += chunk.Bytes();
    return size;
  }
};

std::string ArrayHeader(DType dtype, uint64_t rows, uint64_t cols) {
  ByteWriter w;
  w.Put<uint32_t>(dtype);
  w.Put<uint32_t>(0);
  w.Put<uint64_t>(rows);
  w.Put<uint64_t>(cols);
  w.bytes().resize(kArrayHeaderSize, '\0');
  return w.bytes();
}

OutSection SmallSection(uint32_t tag, std::string bytes) {
  OutSection s;
  s.tag = tag;
  s.head = std::move(bytes);
  return s;
}

template <typename Matrix>
OutSection MatrixSection(uint32_t tag, const Matrix& m) {
  OutSection s;
  s.tag = tag;
  s.head = ArrayHeader(kFloat32, m.rows(), m.cols());
  s.AddRaw(m.data(), sizeof(float) * m.size());
  return s;
}

class ChecksummedWriter {
 public:
  explicit ChecksummedWriter(AtomicFileWriter* file) : file_(file) {}
  bool Write(const void* data, size_t size, std::string* error) {
    if (size == 0) return true;
    crc_ = Crc(crc_, data, size);
    return file_->Write(data, size, error);
  }
  bool PadTo(size_t offset, std::string* error) {
    static const char zeros[kAlignment] = {};
    if (file_->Size() > offset) {
      if (error) *error = "internal error: map layout overlaps";
      return false;
    }
    return Write(zeros, offset - file_->Size(), error);
  }
  bool WriteChunk(const Chunk& chunk, std::string* error) {
    if (chunk.encoding == Chunk::kRaw) return Write(chunk.data, chunk.count, error);
    if (chunk.encoding == Chunk::kMappedImage) {
      const Map& map = *static_cast<const Map*>(chunk.data);
      const DescriptorMatrix& d = map.Descriptors(chunk.image, &decoded_);
      Chunk floats{d.data(), static_cast<size_t>(d.size()), Chunk::kRaw};
      if (chunk.target == kFloat32) {
        floats.count *= sizeof(float);
      } else {
        floats.encoding = chunk.target == kFloat16 ? Chunk::kFloatToHalf : Chunk::kFloatToUint8;
      }
      return WriteChunk(floats, error);
    }
    const float* in = static_cast<const float*>(chunk.data);
    constexpr size_t kBlock = 1 << 16;
    for (size_t start = 0; start < chunk.count; start += kBlock) {
      const size_t n = std::min(kBlock, chunk.count - start);
      if (chunk.encoding == Chunk::kFloatToHalf) {
        half_buffer_.resize(n);
        FloatToHalf(in + start, n, half_buffer_.data());
        if (!Write(half_buffer_.data(), 2 * n, error)) return false;
      } else {
        byte_buffer_.resize(n);
        for (size_t i = 0; i < n; ++i) {
          const float v = std::round(in[start + i] * 255.0f);
          byte_buffer_[i] = static_cast<uint8_t>(std::min(255.0f, std::max(0.0f, v)));
        }
        if (!Write(byte_buffer_.data(), n, error)) return false;
      }
    }
    return true;
  }
  uint32_t crc() const { return crc_; }

 private:
  AtomicFileWriter* file_;
  uint32_t crc_ = Crc(0, nullptr, 0);
  std::vector<uint16_t> half_buffer_;
  std::vector<uint8_t> byte_buffer_;
  DescriptorMatrix decoded_;
};

// ---------------------------------------------------------------------------------------
// Reading: every access is bounds-checked against the section, so corrupted counts fail
// cleanly instead of reading past the mapping or allocating absurd amounts.

class ByteReader {
 public:
  ByteReader(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  template <typename T>
  bool Get(T* value) {
    if (size_ - pos_ < sizeof(T)) return false;
    std::memcpy(value, data_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool GetString(std::string* s) {
    uint32_t length;
    if (!Get(&length) || size_ - pos_ < length) return false;
    s->assign(reinterpret_cast<const char*>(data_ + pos_), length);
    pos_ += length;
    return true;
  }
  size_t remaining() const { return size_ - pos_; }

 private:
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
};

struct Span {
  const uint8_t* data = nullptr;
  size_t size = 0;
};

// Opens a map file read-only, failing for anything but a regular file. O_NONBLOCK: a
// plain open of a FIFO would wait for a writer forever; it has no effect on a regular file.
int OpenRegularFile(const std::string& path, struct stat* st, std::string* error) {
  const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY);
  if (fd < 0) {
    if (error) *error = "cannot open map file " + path + ": " + std::strerror(errno);
    return -1;
  }
  if (fstat(fd, st) != 0 || !S_ISREG(st->st_mode)) {
    if (error) *error = "cannot read map file " + path + ": not a regular file";
    close(fd);
    return -1;
  }
  return fd;
}

// Read-only mapping of the whole file; unmapped on destruction.
class MappedFile {
 public:
  ~MappedFile() {
    guard_.reset();  // first: a lease break must not find the range unmapped
    if (data_ != nullptr && data_ != MAP_FAILED) munmap(data_, size_);
  }
  bool Open(const std::string& path, std::string* error) {
    struct stat st;
    const int fd = OpenRegularFile(path, &st, error);
    if (fd < 0) return false;
    size_ = static_cast<size_t>(st.st_size);
    if (size_ > 0) {
      data_ = mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd, 0);
      if (data_ == MAP_FAILED) {
        if (error) *error = "cannot map " + path + ": " + std::strerror(errno);
        data_ = nullptr;
        close(fd);
        return false;
      }
      // At once, before any page is read: an in-place overwrite from now on is safe.
      guard_ = MappingGuard::Create(fd, data_, size_, &guard_error_);
    }
    close(fd);
    return true;
  }
  // Why the mapping is not protected against an in-place overwrite; empty when it is.
  const std::string& guard_error() const { return guard_error_; }
  const uint8_t* data() const { return static_cast<const uint8_t*>(data_); }
  size_t size() const { return size_; }
  // Paging hints; failures only cost speed or resident memory, so they are ignored.
  void Advise(int advice) const { Advise(0, size_, advice); }
  void Advise(size_t offset, size_t length, int advice) const {  // offset: page multiple
    if (data_ == nullptr || length == 0) return;
    if (guard_) {
      guard_->Advise(offset, length, advice);
    } else {
      madvise(static_cast<char*>(data_) + offset, length, advice);
    }
  }
  // CRC-32 of the first `length` bytes, read through the mapping in windows that are
  // released after use, so that verifying a mapped file never holds all of it.
  uint32_t ChecksumReleasing(size_t length) const {
    constexpr size_t kWindow = size_t{8} << 20;  // a multiple of any page size
    Advise(MADV_SEQUENTIAL);
    uint32_t crc = Crc(0, nullptr, 0);
    for (size_t start = 0; start < length; start += kWindow) {
      const size_t n = std::min(kWindow, length - start);
      crc = Crc(crc, data() + start, n);
      Advise(start, n, MADV_DONTNEED);  // the pages stay in the page cache
    }
    Advise(MADV_NORMAL);
    return crc;
  }

 private:
  void* data_ = nullptr;
  size_t size_ = 0;
  std::unique_ptr<MappingGuard> guard_;
  std::string guard_error_;
};

struct ArrayView {
  uint64_t rows = 0;
  uint64_t cols = 0;
  DType dtype = kFloat32;
  const uint8_t* data = nullptr;
};

// Descriptor rows from their stored encoding back to float32.
void DecodeDescriptors(const ArrayView& view, uint64_t first_row, DescriptorMatrix* out) {
  DecodeDescriptorRows(DescriptorEncoding(view.dtype),
                       view.data + first_row * view.cols * ElementSize(view.dtype), out->rows(),
                       out->cols(), out);
}

// dtype 0: any of the float encodings (descriptors); the stored one goes to view->dtype.
bool ParseArray(const Span& span, DType dtype, ArrayView* view, std::string* error) {
  ByteReader r(span.data, span.size);
  uint32_t stored_dtype, reserved;
  if (span.size < kArrayHeaderSize || !r.Get(&stored_dtype) || !r.Get(&reserved) ||
      !r.Get(&view->rows) || !r.Get(&view->cols)) {
    *error = "array section too short";
    return false;
  }
  if (static_cast<uint32_t>(dtype) == 0 &&
      (stored_dtype == kFloat32 || stored_dtype == kFloat16 || stored_dtype == kUint8)) {
    dtype = static_cast<DType>(stored_dtype);
  }
  view->dtype = dtype;
  if (stored_dtype != dtype) {
    *error = "array has element type " + std::to_string(stored_dtype) + ", expected " +
             std::to_string(dtype);
    return false;
  }
  // Rows without columns hold no data, so nothing bounds their count by the section size,
  // and their data pointer would be null: no writer makes them. Columns become int
  // dimensions.
  if ((view->rows > 0 && view->cols == 0) ||
      view->cols > static_cast<uint64_t>(std::numeric_limits<int>::max())) {
    *error = "array of " + std::to_string(view->rows) + " x " + std::to_string(view->cols) +
             " has a bad shape";
    return false;
  }
  const uint64_t element = ElementSize(dtype);
  const uint64_t available = span.size - kArrayHeaderSize;
  // Division instead of rows * cols * element, which could overflow.
  const bool fits =
      view->cols == 0 || view->rows == 0 ||
      (view->cols <= available / element && view->rows == available / element / view->cols &&
       available % (element * view->cols) == 0);
  if (!fits || ((view->rows == 0 || view->cols == 0) && available != 0)) {
    *error = "array of " + std::to_string(view->rows) + " x " + std::to_string(view->cols) +
             " does not match its section size " + std::to_string(span.size);
    return false;
  }
  view->data = span.data + kArrayHeaderSize;
  return true;
}

bool ReadFloatMatrix(const Span& span, DescriptorMatrix* m, std::string* error) {
  ArrayView view;
  if (!ParseArray(span, kFloat32, &view, error)) return false;
  m->resize(static_cast<Eigen::Index>(view.rows), static_cast<Eigen::Index>(view.cols));
  if (m->size() > 0) std::memcpy(m->data(), view.data, sizeof(float) * m->size());
  return true;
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

struct ImageRecord {
  uint64_t num_keypoints = 0;
  uint32_t descriptor_dim = 0;
};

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

// The local then the global backend, each as kind, name, config and model SHA-256 strings.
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
      !r.Get(&t->rotation_floor_rad2) || !r.Get(&t->position_floor_m2)) {
    *error = "truncated trust model";
    return false;
  }
  t->valid = valid != 0;
  return !t->valid || t->Validate(error);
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

// Checks magic and version of the first bytes of a file.
bool CheckHeader(const std::string& path, const uint8_t* data, size_t size, uint32_t* version,
                 std::string* error) {
  if (size < sizeof(kMagic) || std::memcmp(data, kMagic, sizeof(kMagic)) != 0) {
    if (error) {
      *error = path + ": not an air_hloc map file (bad magic" +
               std::string(size < sizeof(kMagic) ? ", file too short" : "") + ")";
    }
    return false;
  }
  if (size < 12) {
    if (error) *error = path + ": truncated map file (" + std::to_string(size) + " bytes)";
    return false;
  }
  std::memcpy(version, data + 8, 4);
  return true;
}

}  // namespace

bool WriteMap(const std::string& path, const Map& map, std::string* error) {
  std::string validate_error;
  if (!map.Validate(&validate_error)) {
    if (error) *error = "cannot write " + path + ": " + validate_error;
    return false;
  }

  std::vector<OutSection> sections;
  {
    ByteWriter w;
    w.Put<uint32_t>(static_cast<uint32_t>(map.cameras.size()));
    for (const Camera& camera : map.cameras) {
      w.Put<uint32_t>(static_cast<uint32_t>(camera.model));
      w.Put<int32_t>(camera.width);
      w.Put<int32_t>(camera.height);
      w.Put<uint32_t>(static_cast<uint32_t>(camera.params.size()));
      for (double p : camera.params) w.Put<double>(p);
    }
    sections.push_back(SmallSection(kTagCameras, std::move(w.bytes())));
  }

  // A memory-mapped map's features are written from its mapping (validated above).
  const MappedFeatures* mapped = map.mapped_features.get();
  uint64_t total_keypoints = 0;
  uint64_t descriptor_dim = 0;
  {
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
      total_keypoints += n;
      if (n > 0) descriptor_dim = dim;
    }
    sections.push_back(SmallSection(kTagImages, std::move(w.bytes())));
  }

  OutSection keypoints, scales, descriptors, point_ids;
  keypoints.tag = kTagKeypoints;
  keypoints.head = ArrayHeader(kFloat32, total_keypoints, 2);
  scales.tag = kTagScales;
  scales.head = ArrayHeader(kFloat32, total_keypoints, 1);
  descriptors.tag = kTagDescriptors;
  const DType descriptor_dtype = DescriptorDType(map.sift.descriptor_precision);
  descriptors.head = ArrayHeader(descriptor_dtype, total_keypoints, descriptor_dim);
  point_ids.tag = kTagPointIds;
  point_ids.head = ArrayHeader(kInt64, total_keypoints, 1);
  if (mapped) {
    // The arrays are contiguous in the mapping: written as they are. Descriptors too when
    // the stored encoding is the one to write (byte-identical, no decoding).
    const size_t rows = static_cast<size_t>(total_keypoints);
    keypoints.AddRaw(mapped->keypoints, 2 * sizeof(float) * rows);
    scales.AddRaw(mapped->scales, sizeof(float) * rows);
    point_ids.AddRaw(mapped->point3d_ids, sizeof(int64_t) * rows);
    if (DescriptorDType(mapped->descriptor_encoding) == descriptor_dtype) {
      descriptors.AddRaw(mapped->descriptors, EncodedValueSize(mapped->descriptor_encoding) * rows *
                                                  mapped->descriptor_dim);
    } else {
      for (int i = 0; i < map.NumImages(); ++i) {
        const size_t n = static_cast<size_t>(mapped->NumRows(i));
        if (n == 0) continue;
        Chunk chunk{&map, n * mapped->descriptor_dim, Chunk::kMappedImage};
        chunk.image = i;
        chunk.target = descriptor_dtype;
        descriptors.chunks.push_back(chunk);
      }
    }
  } else {
    for (const MapImage& image : map.images) {
      const LocalFeatures& f = image.features;
      if (f.size() == 0) continue;
      keypoints.AddRaw(f.keypoints.data(), sizeof(float) * f.keypoints.size());
      scales.AddRaw(f.scales.data(), sizeof(float) * f.scales.size());
      if (descriptor_dtype == kFloat32) {
        descriptors.AddRaw(f.descriptors.data(), sizeof(float) * f.descriptors.size());
      } else {
        descriptors.chunks.push_back(
            {f.descriptors.data(), static_cast<size_t>(f.descriptors.size()),
             descriptor_dtype == kFloat16 ? Chunk::kFloatToHalf : Chunk::kFloatToUint8});
      }
      point_ids.AddRaw(image.point3d_ids.data(), sizeof(int64_t) * image.point3d_ids.size());
    }
  }
  sections.push_back(std::move(keypoints));
  sections.push_back(std::move(scales));
  sections.push_back(std::move(descriptors));
  sections.push_back(std::move(point_ids));

  {
    ByteWriter w;
    w.Put<uint64_t>(map.points3d.size());
    for (const MapPoint& p : map.points3d) {
      w.Put<double>(p.xyz.x());
      w.Put<double>(p.xyz.y());
      w.Put<double>(p.xyz.z());
      w.Put<float>(p.error);
      w.Put<int32_t>(p.track_length);
    }
    sections.push_back(SmallSection(kTagPoints, std::move(w.bytes())));
  }

  sections.push_back(MatrixSection(kTagGlobal, map.global_descriptors));
  {
    ByteWriter w;
    w.PutString(map.global_model);
    sections.push_back(SmallSection(kTagGlobalModel, std::move(w.bytes())));
  }
  {
    ByteWriter w;
    w.Put<double>(map.vlad.power);
    w.Put<int32_t>(map.vlad.max_descriptors);
    sections.push_back(SmallSection(kTagVlad, std::move(w.bytes())));
  }
  sections.push_back(MatrixSection(kTagVladCenters, map.vlad.centers));
  sections.push_back(MatrixSection(kTagVladPcaMean, map.vlad.pca_mean));
  sections.push_back(MatrixSection(kTagVladPcaProjection, map.vlad.pca_projection));
  {
    const SiftOptions& s = map.sift;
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
    sections.push_back(SmallSection(kTagSift, std::move(w.bytes())));
  }
  {
    ByteWriter w;
    w.Put<uint8_t>(map.calibrated.valid ? 1 : 0);
    w.Put<double>(map.calibrated.gamma_low);
    w.Put<double>(map.calibrated.gamma_high);
    sections.push_back(SmallSection(kTagCalibration, std::move(w.bytes())));
  }
  {
    ByteWriter w;
    for (const BackendSpec* b : {&map.backends.local, &map.backends.global}) {
      w.PutString(b->kind);
      w.PutString(b->name);
      w.PutString(b->config);
      w.PutString(b->model_sha256);
    }
    sections.push_back(SmallSection(kTagBackends, std::move(w.bytes())));
  }
  if (map.trust.valid) {
    const TrustModel& t = map.trust;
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
    sections.push_back(SmallSection(kTagTrust, std::move(w.bytes())));
  }

  // Layout: every section starts on a 64-byte boundary.
  size_t offset = kHeaderSize + kTableEntrySize * sections.size();
  for (OutSection& s : sections) {
    s.offset = AlignUp(offset);
    offset = s.offset + s.Size();
  }
  const uint64_t file_size = offset + kChecksumSize;

  ByteWriter header;
  header.bytes().append(kMagic, sizeof(kMagic));
  header.Put<uint32_t>(kMapFileVersion);
  header.Put<uint32_t>(static_cast<uint32_t>(sections.size()));
  header.Put<uint64_t>(file_size);
  for (const OutSection& s : sections) {
    header.Put<uint32_t>(s.tag);
    header.Put<uint32_t>(0);
    header.Put<uint64_t>(s.offset);
    header.Put<uint64_t>(s.Size());
  }

  AtomicFileWriter file;
  if (!file.Open(path, error)) return false;
  ChecksummedWriter out(&file);
  if (!out.Write(header.bytes().data(), header.bytes().size(), error)) return false;
  for (const OutSection& s : sections) {
    if (!out.PadTo(s.offset, error) || !out.Write(s.head.data(), s.head.size(), error)) {
      return false;
    }
    for (const Chunk& chunk : s.chunks) {
      if (!out.WriteChunk(chunk, error)) return false;
    }
  }
  const uint32_t crc = out.crc();
  if (!file.Write(&crc, sizeof(crc), error)) return false;
  if (file.Size() != file_size) {
    if (error)
      *error = "internal error: wrote " + std::to_string(file.Size()) + " bytes, expected " +
               std::to_string(file_size);
    return false;
  }
  return file.Commit(error);
}

bool ReadMapHeader(const std::string& path, uint32_t* version, std::string* error) {
  struct stat st;
  const int fd = OpenRegularFile(path, &st, error);
  if (fd < 0) return false;
  uint8_t head[12];
  const ssize_t n = read(fd, head, sizeof(head));
  close(fd);
  return CheckHeader(path, head, n < 0 ? 0 : static_cast<size_t>(n), version, error);
}

void MapLoadOptions::Check() const {}

bool ReadMap(const std::string& path, Map* map, std::string* error) {
  return ReadMap(path, MapLoadOptions(), map, error);
}

namespace {

bool ReadMapChecked(const std::string& path, const MapLoadOptions& options, Map* map,
                    std::string* error) {
  // Shared: a memory-mapped Map (and its copies) keep it; a full load drops it on return.
  const auto file = std::make_shared<MappedFile>();
  if (!file->Open(path, error)) return false;
  const uint8_t* data = file->data();
  const size_t size = file->size();

  uint32_t version;
  if (!CheckHeader(path, data, size, &version, error)) return false;
  if (version < kMinMapFileVersion || version > kMapFileVersion) {
    if (error) {
      *error = path + ": map version " + std::to_string(version) + " is not supported, expected " +
               std::to_string(kMinMapFileVersion) + " to " + std::to_string(kMapFileVersion) +
               ": rebuild the map";
    }
    return false;
  }
  if (size < kHeaderSize + kChecksumSize) {
    if (error) *error = path + ": truncated map file (" + std::to_string(size) + " bytes)";
    return false;
  }
  uint32_t num_sections;
  uint64_t declared_size;
  std::memcpy(&num_sections, data + 12, 4);
  std::memcpy(&declared_size, data + 16, 8);
  if (declared_size != size) {
    if (error) {
      *error = path + ": " + (size < declared_size ? "truncated map file" : "corrupted map file") +
               " (" + std::to_string(size) + " bytes, its header says " +
               std::to_string(declared_size) + ")";
    }
    return false;
  }
  if (options.verify_checksum) {
    uint32_t stored_crc;
    std::memcpy(&stored_crc, data + size - kChecksumSize, kChecksumSize);
    // A full load reads every byte again to copy it: releasing would only add page faults.
    const uint32_t crc = options.memory_map ? file->ChecksumReleasing(size - kChecksumSize)
                                            : Crc(Crc(0, nullptr, 0), data, size - kChecksumSize);
    if (crc != stored_crc) {
      if (error) *error = path + ": checksum mismatch: the map file is corrupted";
      return false;
    }
  }

  // With the checksum verified the bytes are what the writer wrote; the checks below guard
  // against a file crafted with a valid checksum, and against any damage when the checksum
  // is not verified.
  auto corrupt = [&](const std::string& what) {
    if (error) *error = path + ": corrupted map file: " + what;
    return false;
  };
  const size_t payload_end = size - kChecksumSize;
  if (num_sections > (payload_end - kHeaderSize) / kTableEntrySize) {
    return corrupt("bad section count");
  }
  const size_t table_end = kHeaderSize + kTableEntrySize * num_sections;
  std::vector<std::pair<uint32_t, Span>> table;
  for (uint32_t i = 0; i < num_sections; ++i) {
    const uint8_t* entry = data + kHeaderSize + kTableEntrySize * i;
    uint32_t tag;
    uint64_t offset, length;
    std::memcpy(&tag, entry, 4);
    std::memcpy(&offset, entry + 8, 8);
    std::memcpy(&length, entry + 16, 8);
    if (offset < table_end || offset > payload_end || length > payload_end - offset) {
      return corrupt("section " + TagName(tag) + " lies outside the file");
    }
    table.emplace_back(tag, Span{data + offset, static_cast<size_t>(length)});
  }
  auto find = [&](uint32_t tag, Span* span) {
    for (const auto& entry : table) {
      if (entry.first == tag) {
        *span = entry.second;
        return true;
      }
    }
    return false;
  };

  Map result;
  std::string what;
  Span span;
  std::vector<ImageRecord> records;
  // Unknown tags are skipped: readers of this version ignore sections added later.
  if (!find(kTagCameras, &span)) return corrupt("missing section CAMS");
  if (!ParseCameras(span, &result.cameras, &what)) return corrupt(what);
  if (!find(kTagImages, &span)) return corrupt("missing section IMGS");
  if (!ParseImages(span, &result.images, &records, &what)) return corrupt(what);

  uint64_t total_keypoints = 0;
  for (const ImageRecord& r : records) {
    if (r.num_keypoints > size) return corrupt("bad keypoint count");
    total_keypoints += r.num_keypoints;
  }
  ArrayView keypoints, scales, descriptors, point_ids;
  Span kp_span, sc_span, de_span, id_span;
  if (!find(kTagKeypoints, &kp_span) || !find(kTagScales, &sc_span) ||
      !find(kTagDescriptors, &de_span) || !find(kTagPointIds, &id_span)) {
    return corrupt("missing a feature section");
  }
  if (!ParseArray(kp_span, kFloat32, &keypoints, &what) ||
      !ParseArray(sc_span, kFloat32, &scales, &what) ||
      !ParseArray(de_span, static_cast<DType>(0), &descriptors, &what) ||
      !ParseArray(id_span, kInt64, &point_ids, &what)) {
    return corrupt(what);
  }
  if (keypoints.rows != total_keypoints || keypoints.cols != 2 || scales.rows != total_keypoints ||
      descriptors.rows != total_keypoints || point_ids.rows != total_keypoints ||
      (total_keypoints > 0 && (scales.cols != 1 || point_ids.cols != 1))) {
    return corrupt("feature arrays do not match the image records");
  }
  if (options.memory_map) {
    // Views into the mapping. The writer puts every array on a 64-byte boundary; anything
    // else is a damaged table (and would make the typed pointers misaligned).
    for (const Span* s : {&kp_span, &sc_span, &de_span, &id_span}) {
      if ((s->data - data) % kAlignment != 0) return corrupt("feature section not aligned");
    }
    if (descriptors.cols > static_cast<uint64_t>(std::numeric_limits<int>::max())) {
      return corrupt("descriptor dimension " + std::to_string(descriptors.cols));
    }
    auto mapped = std::make_shared<MappedFeatures>();
    mapped->keypoints = reinterpret_cast<const float*>(keypoints.data);
    mapped->scales = reinterpret_cast<const float*>(scales.data);
    mapped->point3d_ids = reinterpret_cast<const int64_t*>(point_ids.data);
    mapped->descriptors = descriptors.data;
    mapped->descriptor_encoding = DescriptorEncoding(descriptors.dtype);
    mapped->descriptor_dim = static_cast<int>(descriptors.cols);
    mapped->num_rows = static_cast<int64_t>(total_keypoints);
    mapped->unguarded_reason = file->guard_error();
    mapped->first_row.reserve(records.size() + 1);
    mapped->first_row.push_back(0);
    for (size_t i = 0; i < records.size(); ++i) {
      if (records[i].num_keypoints > 0 && records[i].descriptor_dim != descriptors.cols) {
        return corrupt("descriptor dimension of image " + std::to_string(i));
      }
      mapped->first_row.push_back(mapped->first_row.back() +
                                  static_cast<int64_t>(records[i].num_keypoints));
    }
    mapped->owner = file;
    result.mapped_features = std::move(mapped);
  } else {
    uint64_t first = 0;
    for (size_t i = 0; i < result.images.size(); ++i) {
      LocalFeatures& f = result.images[i].features;
      const Eigen::Index n = static_cast<Eigen::Index>(records[i].num_keypoints);
      const Eigen::Index dim = static_cast<Eigen::Index>(records[i].descriptor_dim);
      if (n > 0 && static_cast<uint64_t>(dim) != descriptors.cols) {
        return corrupt("descriptor dimension of image " + std::to_string(i));
      }
      f.keypoints.resize(n, 2);
      f.scales.resize(n);
      f.descriptors.resize(n, dim);
      result.images[i].point3d_ids.resize(n);
      if (n > 0) {
        std::memcpy(f.keypoints.data(), keypoints.data + first * 2 * sizeof(float),
                    n * 2 * sizeof(float));
        std::memcpy(f.scales.data(), scales.data + first * sizeof(float), n * sizeof(float));
        DecodeDescriptors(descriptors, first, &f.descriptors);
        std::memcpy(result.images[i].point3d_ids.data(), point_ids.data + first * sizeof(int64_t),
                    n * sizeof(int64_t));
      }
      first += n;
    }
  }

  if (!find(kTagPoints, &span)) return corrupt("missing section PTS3");
  if (!ParsePoints(span, &result.points3d, &what)) return corrupt(what);
  if (!find(kTagGlobal, &span)) return corrupt("missing section GDSC");
  if (!ReadFloatMatrix(span, &result.global_descriptors, &what)) return corrupt(what);
  if (!find(kTagGlobalModel, &span)) return corrupt("missing section GMOD");
  {
    ByteReader r(span.data, span.size);
    if (!r.GetString(&result.global_model)) return corrupt("bad global model name");
  }
  if (!find(kTagVlad, &span)) return corrupt("missing section VLAD");
  {
    ByteReader r(span.data, span.size);
    int32_t max_descriptors = 0;
    if (!r.Get(&result.vlad.power) || !r.Get(&max_descriptors))
      return corrupt("truncated VLAD section");
    if (max_descriptors < 0) return corrupt("negative VLAD descriptor cap");
    result.vlad.max_descriptors = max_descriptors;
  }
  DescriptorMatrix pca_mean;
  if (!find(kTagVladCenters, &span) || !ReadFloatMatrix(span, &result.vlad.centers, &what) ||
      !find(kTagVladPcaMean, &span) || !ReadFloatMatrix(span, &pca_mean, &what) ||
      !find(kTagVladPcaProjection, &span) ||
      !ReadFloatMatrix(span, &result.vlad.pca_projection, &what)) {
    return corrupt(what.empty() ? "missing a VLAD section" : what);
  }
  if (pca_mean.rows() > 0 && pca_mean.cols() != 1) {
    return corrupt("VLAD PCA mean is not a vector");
  }
  result.vlad.pca_mean.resize(pca_mean.rows());
  if (pca_mean.size() > 0) {
    result.vlad.pca_mean = Eigen::Map<const Eigen::VectorXf>(pca_mean.data(), pca_mean.rows());
  }
  if (!find(kTagSift, &span)) return corrupt("missing section SIFT");
  if (!ParseSift(span, &result.sift, &what)) return corrupt(what);
  if (!find(kTagCalibration, &span)) return corrupt("missing section CALB");
  if (!ParseCalibration(span, &result.calibrated, &what)) return corrupt(what);
  // Version 2 maps have no backends section: they are SIFT + VLAD, the defaults.
  if (find(kTagBackends, &span)) {
    if (!ParseBackends(span, &result.backends, &what)) return corrupt(what);
  } else if (version >= 3) {
    return corrupt("missing section BKND");
  }
  if (find(kTagTrust, &span) && !ParseTrust(span, &result.trust, &what)) return corrupt(what);

  if (options.memory_map) {
    // The checksum and the small sections (now copied into the Map) faulted pages into
    // this process; drop them (they stay in the page cache, and are read again on use),
    // so that a mapped Map's resident memory is only what it uses from here on.
    file->Advise(MADV_DONTNEED);
  }
  if (!result.Validate(&what)) {
    if (error) *error = path + ": " + what;
    return false;
  }
  *map = std::move(result);
  return true;
}

}  // namespace

bool ReadMap(const std::string& path, const MapLoadOptions& options, Map* map, std::string* error) {
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    if (error) *error = path + ": " + e.what();
    return false;
  }
  // Every count is bounded by the file size, but a large map loaded in full can still
  // exhaust memory: that is an error for the caller, not an exception out of the loader.
  try {
    return ReadMapChecked(path, options, map, error);
  } catch (const std::bad_alloc&) {
    if (error) *error = path + ": out of memory while loading the map";
  } catch (const std::length_error& e) {
    if (error) *error = path + ": out of memory while loading the map (" + e.what() + ")";
  }
  return false;
}

}  // namespace air_hloc
