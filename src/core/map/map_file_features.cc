#include "map_file_features.h"

#include <cstring>
#include <limits>

#include "air_hloc/map/descriptor_codec.h"

namespace air_hloc {
namespace map_file_internal {
namespace {

struct FeatureArrays {
  Span keypoints_span, scales_span, descriptors_span, point_ids_span;
  ArrayView keypoints, scales, descriptors, point_ids;
};

// The mapped arrays are contiguous: written as they are. Descriptors too when the stored
// encoding is the one to write (byte-identical, no decoding); otherwise one image at a time.
void AddMappedChunks(const Map& map, uint64_t total_keypoints, DType descriptor_dtype,
                     OutSection* keypoints, OutSection* scales, OutSection* descriptors,
                     OutSection* point_ids) {
  const MappedFeatures& mapped = *map.mapped_features;
  const size_t rows = static_cast<size_t>(total_keypoints);
  keypoints->AddRaw(mapped.keypoints, 2 * sizeof(float) * rows);
  scales->AddRaw(mapped.scales, sizeof(float) * rows);
  point_ids->AddRaw(mapped.point3d_ids, sizeof(int64_t) * rows);
  if (DescriptorDType(mapped.descriptor_encoding) == descriptor_dtype) {
    descriptors->AddRaw(mapped.descriptors, EncodedValueSize(mapped.descriptor_encoding) * rows *
                                                mapped.descriptor_dim);
    return;
  }
  for (int i = 0; i < map.NumImages(); ++i) {
    const size_t n = static_cast<size_t>(mapped.NumRows(i));
    if (n == 0) continue;
    Chunk chunk{&map, n * mapped.descriptor_dim, Chunk::kMappedImage};
    chunk.image = i;
    chunk.target = descriptor_dtype;
    descriptors->chunks.push_back(chunk);
  }
}

// In-memory features: per image, descriptors converted on the fly at reduced precision.
void AddInMemoryChunks(const Map& map, DType descriptor_dtype, OutSection* keypoints,
                       OutSection* scales, OutSection* descriptors, OutSection* point_ids) {
  for (const MapImage& image : map.images) {
    const LocalFeatures& f = image.features;
    if (f.size() == 0) continue;
    keypoints->AddRaw(f.keypoints.data(), sizeof(float) * f.keypoints.size());
    scales->AddRaw(f.scales.data(), sizeof(float) * f.scales.size());
    if (descriptor_dtype == kFloat32) {
      descriptors->AddRaw(f.descriptors.data(), sizeof(float) * f.descriptors.size());
    } else {
      descriptors->chunks.push_back(
          {f.descriptors.data(), static_cast<size_t>(f.descriptors.size()),
           descriptor_dtype == kFloat16 ? Chunk::kFloatToHalf : Chunk::kFloatToUint8});
    }
    point_ids->AddRaw(image.point3d_ids.data(), sizeof(int64_t) * image.point3d_ids.size());
  }
}

// Finds and parses the four arrays, and checks their shapes against the records.
bool ParseFeatureArrays(const SectionTable& table, uint64_t total_keypoints, FeatureArrays* a,
                        std::string* error) {
  if (!table.Find(kTagKeypoints, &a->keypoints_span) || !table.Find(kTagScales, &a->scales_span) ||
      !table.Find(kTagDescriptors, &a->descriptors_span) ||
      !table.Find(kTagPointIds, &a->point_ids_span)) {
    *error = "missing a feature section";
    return false;
  }
  if (!ParseArray(a->keypoints_span, kFloat32, &a->keypoints, error) ||
      !ParseArray(a->scales_span, kFloat32, &a->scales, error) ||
      !ParseDescriptorArray(a->descriptors_span, &a->descriptors, error) ||
      !ParseArray(a->point_ids_span, kInt64, &a->point_ids, error)) {
    return false;
  }
  if (a->keypoints.rows != total_keypoints || a->keypoints.cols != 2 ||
      a->scales.rows != total_keypoints || a->descriptors.rows != total_keypoints ||
      a->point_ids.rows != total_keypoints ||
      (total_keypoints > 0 && (a->scales.cols != 1 || a->point_ids.cols != 1))) {
    *error = "feature arrays do not match the image records";
    return false;
  }
  return true;
}

// Views into the mapping, which the Map then keeps.
bool MapFeatureArrays(const FeatureArrays& a, const std::vector<ImageRecord>& records,
                      uint64_t total_keypoints, const std::shared_ptr<const MappedFile>& file,
                      Map* result, std::string* error) {
  // The writer puts every array on a 64-byte boundary; anything else is a damaged table
  // (and would make the typed pointers misaligned).
  for (const Span* s :
       {&a.keypoints_span, &a.scales_span, &a.descriptors_span, &a.point_ids_span}) {
    if ((s->data - file->data()) % kAlignment != 0) {
      *error = "feature section not aligned";
      return false;
    }
  }
  if (a.descriptors.cols > static_cast<uint64_t>(std::numeric_limits<int>::max())) {
    *error = "descriptor dimension " + std::to_string(a.descriptors.cols);
    return false;
  }
  auto mapped = std::make_shared<MappedFeatures>();
  mapped->keypoints = reinterpret_cast<const float*>(a.keypoints.data);
  mapped->scales = reinterpret_cast<const float*>(a.scales.data);
  mapped->point3d_ids = reinterpret_cast<const int64_t*>(a.point_ids.data);
  mapped->descriptors = a.descriptors.data;
  mapped->descriptor_encoding = DescriptorEncoding(a.descriptors.dtype);
  mapped->descriptor_dim = static_cast<int>(a.descriptors.cols);
  mapped->num_rows = static_cast<int64_t>(total_keypoints);
  mapped->unguarded_reason = file->guard_error();
  mapped->first_row.reserve(records.size() + 1);
  mapped->first_row.push_back(0);
  for (size_t i = 0; i < records.size(); ++i) {
    if (records[i].num_keypoints > 0 && records[i].descriptor_dim != a.descriptors.cols) {
      *error = "descriptor dimension of image " + std::to_string(i);
      return false;
    }
    mapped->first_row.push_back(mapped->first_row.back() +
                                static_cast<int64_t>(records[i].num_keypoints));
  }
  mapped->owner = file;
  result->mapped_features = std::move(mapped);
  return true;
}

// Copies every image's rows into its MapImage, descriptors decoded to float32.
bool CopyFeatureArrays(const FeatureArrays& a, const std::vector<ImageRecord>& records, Map* result,
                       std::string* error) {
  uint64_t first = 0;
  for (size_t i = 0; i < result->images.size(); ++i) {
    LocalFeatures& f = result->images[i].features;
    const Eigen::Index n = static_cast<Eigen::Index>(records[i].num_keypoints);
    const Eigen::Index dim = static_cast<Eigen::Index>(records[i].descriptor_dim);
    if (n > 0 && static_cast<uint64_t>(dim) != a.descriptors.cols) {
      *error = "descriptor dimension of image " + std::to_string(i);
      return false;
    }
    f.keypoints.resize(n, 2);
    f.scales.resize(n);
    f.descriptors.resize(n, dim);
    result->images[i].point3d_ids.resize(n);
    if (n > 0) {
      std::memcpy(f.keypoints.data(), a.keypoints.data + first * 2 * sizeof(float),
                  n * 2 * sizeof(float));
      std::memcpy(f.scales.data(), a.scales.data + first * sizeof(float), n * sizeof(float));
      const ArrayView& d = a.descriptors;
      DecodeDescriptorRows(DescriptorEncoding(d.dtype),
                           d.data + first * d.cols * ElementSize(d.dtype), f.descriptors.rows(),
                           f.descriptors.cols(), &f.descriptors);
      std::memcpy(result->images[i].point3d_ids.data(), a.point_ids.data + first * sizeof(int64_t),
                  n * sizeof(int64_t));
    }
    first += n;
  }
  return true;
}

}  // namespace

void AddFeatureSections(const Map& map, uint64_t total_keypoints, uint64_t descriptor_dim,
                        std::vector<OutSection>* sections) {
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
  if (map.mapped_features) {
    AddMappedChunks(map, total_keypoints, descriptor_dtype, &keypoints, &scales, &descriptors,
                    &point_ids);
  } else {
    AddInMemoryChunks(map, descriptor_dtype, &keypoints, &scales, &descriptors, &point_ids);
  }
  sections->push_back(std::move(keypoints));
  sections->push_back(std::move(scales));
  sections->push_back(std::move(descriptors));
  sections->push_back(std::move(point_ids));
}

bool ReadFeatureSections(const SectionTable& table, const std::vector<ImageRecord>& records,
                         bool memory_map, const std::shared_ptr<const MappedFile>& file,
                         Map* result, std::string* error) {
  uint64_t total_keypoints = 0;
  for (const ImageRecord& r : records) {
    if (r.num_keypoints > file->size()) {
      *error = "bad keypoint count";
      return false;
    }
    total_keypoints += r.num_keypoints;
  }
  FeatureArrays arrays;
  if (!ParseFeatureArrays(table, total_keypoints, &arrays, error)) return false;
  return memory_map ? MapFeatureArrays(arrays, records, total_keypoints, file, result, error)
                    : CopyFeatureArrays(arrays, records, result, error);
}

}  // namespace map_file_internal
}  // namespace air_hloc
