// The map file's building blocks (map_file.h describes the layout): section tags, element
// types, array sections, and the write side's sections of borrowed chunks. Private to the
// map file's sources.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "air_hloc/features/local_features.h"
#include "air_hloc/features/sift.h"
#include "air_hloc/util/byte_io.h"

namespace air_hloc {
namespace map_file_internal {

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

std::string TagName(uint32_t tag);
size_t AlignUp(size_t value);  // to kAlignment

// Element types of array sections. Descriptors use the map's DescriptorPrecision.
enum DType : uint32_t { kFloat32 = 1, kInt64 = 2, kFloat16 = 3, kUint8 = 4 };

uint64_t ElementSize(DType dtype);
DescriptorPrecision DescriptorEncoding(DType dtype);
DType DescriptorDType(DescriptorPrecision precision);

// ---------------------------------------------------------------------------------------
// Reading: sections are borrowed byte ranges of the file (or its mapping).

struct Span {
  const uint8_t* data = nullptr;
  size_t size = 0;
};

struct ArrayView {
  uint64_t rows = 0;
  uint64_t cols = 0;
  DType dtype = kFloat32;
  const uint8_t* data = nullptr;
};

// An array section's header checked against the section's size; its element type must be
// dtype.
bool ParseArray(const Span& span, DType dtype, ArrayView* view, std::string* error);
// The same for the descriptor array, whose element type is any of the descriptor encodings
// (float32, float16, uint8); the stored one goes to view->dtype.
bool ParseDescriptorArray(const Span& span, ArrayView* view, std::string* error);
// A float32 array section copied into *m.
bool ReadFloatMatrix(const Span& span, DescriptorMatrix* m, std::string* error);

// The section table: tag and byte range of each section, in file order.
class SectionTable {
 public:
  void Add(uint32_t tag, const Span& span) { entries_.emplace_back(tag, span); }
  // The first section with this tag; false when there is none.
  bool Find(uint32_t tag, Span* span) const;
  // Find, or false with "missing section TAG" in *error.
  bool Require(uint32_t tag, Span* span, std::string* error) const;

 private:
  std::vector<std::pair<uint32_t, Span>> entries_;
};

// ---------------------------------------------------------------------------------------
// Writing: a section is a small serialised part plus borrowed data chunks (the big
// arrays), so the map is never copied whole.

// Borrowed array data, written as is or converted from float32 on the fly (descriptors at
// reduced precision).
// kMappedImage: one image of a memory-mapped map, decoded through Map::Descriptors when
// written and encoded as `target`, so that no more than one image is decoded at a time.
struct Chunk {
  enum Encoding { kRaw, kFloatToHalf, kFloatToUint8, kMappedImage };
  const void* data = nullptr;  // kMappedImage: the Map
  size_t count = 0;            // bytes for kRaw, floats otherwise
  Encoding encoding = kRaw;
  int image = -1;  // kMappedImage
  DType target = kFloat32;

  size_t Bytes() const;
};

struct OutSection {
  uint32_t tag = 0;
  std::string head;
  std::vector<Chunk> chunks;
  size_t offset = 0;

  void AddRaw(const void* data, size_t bytes) {
    if (bytes > 0) chunks.push_back({data, bytes, Chunk::kRaw});
  }
  size_t Size() const;
};

// The 64-byte header of an array section.
std::string ArrayHeader(DType dtype, uint64_t rows, uint64_t cols);

inline OutSection SmallSection(uint32_t tag, std::string bytes) {
  OutSection s;
  s.tag = tag;
  s.head = std::move(bytes);
  return s;
}

// A float32 array section borrowing the (column-major vector or row-major matrix) data.
template <typename Matrix>
OutSection MatrixSection(uint32_t tag, const Matrix& m) {
  OutSection s;
  s.tag = tag;
  s.head = ArrayHeader(kFloat32, m.rows(), m.cols());
  s.AddRaw(m.data(), sizeof(float) * m.size());
  return s;
}

}  // namespace map_file_internal
}  // namespace air_hloc
