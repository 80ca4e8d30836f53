#include "air_hloc/map/map_file.h"

#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <vector>

#include "air_hloc/map/descriptor_codec.h"
#include "air_hloc/util/byte_io.h"
#include "air_hloc/util/file_util.h"
#include "air_hloc/util/mapped_file.h"
#include "map_file_features.h"
#include "map_file_layout.h"
#include "map_file_sections.h"

namespace air_hloc {
namespace {

using namespace map_file_internal;  // NOLINT: the file format's private building blocks

// ---------------------------------------------------------------------------------------
// Writing.

// Streams sections to the file, converting chunks, with the running CRC-32.
class ChecksummedWriter {
 public:
  explicit ChecksummedWriter(AtomicFileWriter* file) : file_(file) {}
  bool Write(const void* data, size_t size, std::string* error) {
    if (size == 0) return true;
    crc_ = Crc32(crc_, data, size);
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
  bool WriteChunk(const Chunk& chunk, std::string* error);
  uint32_t crc() const { return crc_; }

 private:
  bool WriteConverted(const float* in, size_t count, Chunk::Encoding encoding, std::string* error);

  AtomicFileWriter* file_;
  uint32_t crc_ = Crc32Init();
  std::vector<uint16_t> half_buffer_;
  std::vector<uint8_t> byte_buffer_;
  DescriptorMatrix decoded_;
};

bool ChecksummedWriter::WriteChunk(const Chunk& chunk, std::string* error) {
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
  return WriteConverted(static_cast<const float*>(chunk.data), chunk.count, chunk.encoding, error);
}

// Floats to half or to uint8 = round(255 x), in blocks.
bool ChecksummedWriter::WriteConverted(const float* in, size_t count, Chunk::Encoding encoding,
                                       std::string* error) {
  constexpr size_t kBlock = 1 << 16;
  for (size_t start = 0; start < count; start += kBlock) {
    const size_t n = std::min(kBlock, count - start);
    if (encoding == Chunk::kFloatToHalf) {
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

// Every section of the map, in file order; the arrays are borrowed from the Map.
std::vector<OutSection> MapSections(const Map& map) {
  std::vector<OutSection> sections;
  uint64_t total_keypoints = 0;
  uint64_t descriptor_dim = 0;
  sections.push_back(SmallSection(kTagCameras, WriteCameras(map.cameras)));
  sections.push_back(SmallSection(kTagImages, WriteImages(map, &total_keypoints, &descriptor_dim)));
  AddFeatureSections(map, total_keypoints, descriptor_dim, &sections);
  sections.push_back(SmallSection(kTagPoints, WritePoints(map.points3d)));
  sections.push_back(MatrixSection(kTagGlobal, map.global_descriptors));
  sections.push_back(SmallSection(kTagGlobalModel, WriteGlobalModel(map.global_model)));
  sections.push_back(SmallSection(kTagVlad, WriteVladParams(map.vlad)));
  sections.push_back(MatrixSection(kTagVladCenters, map.vlad.centers));
  sections.push_back(MatrixSection(kTagVladPcaMean, map.vlad.pca_mean));
  sections.push_back(MatrixSection(kTagVladPcaProjection, map.vlad.pca_projection));
  sections.push_back(SmallSection(kTagSift, WriteSift(map.sift)));
  sections.push_back(SmallSection(kTagCalibration, WriteCalibration(map.calibrated)));
  sections.push_back(SmallSection(kTagBackends, WriteBackends(map.backends)));
  if (map.trust.valid) sections.push_back(SmallSection(kTagTrust, WriteTrust(map.trust)));
  return sections;
}

// Places every section on a 64-byte boundary; the file header with the section table, and
// *file_size (checksum included).
std::string LayOut(std::vector<OutSection>* sections, uint64_t* file_size) {
  size_t offset = kHeaderSize + kTableEntrySize * sections->size();
  for (OutSection& s : *sections) {
    s.offset = AlignUp(offset);
    offset = s.offset + s.Size();
  }
  *file_size = offset + kChecksumSize;

  ByteWriter header;
  header.bytes().append(kMagic, sizeof(kMagic));
  header.Put<uint32_t>(kMapFileVersion);
  header.Put<uint32_t>(static_cast<uint32_t>(sections->size()));
  header.Put<uint64_t>(*file_size);
  for (const OutSection& s : *sections) {
    header.Put<uint32_t>(s.tag);
    header.Put<uint32_t>(0);
    header.Put<uint64_t>(s.offset);
    header.Put<uint64_t>(s.Size());
  }
  return std::move(header.bytes());
}

bool WriteSections(const std::string& path, std::vector<OutSection>* sections, std::string* error) {
  uint64_t file_size = 0;
  const std::string header = LayOut(sections, &file_size);
  AtomicFileWriter file;
  if (!file.Open(path, error)) return false;
  ChecksummedWriter out(&file);
  if (!out.Write(header.data(), header.size(), error)) return false;
  for (const OutSection& s : *sections) {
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

// ---------------------------------------------------------------------------------------
// Reading: every access is bounds-checked against its section, so corrupted counts fail
// cleanly instead of reading past the mapping or allocating absurd amounts.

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

// The file's header against its size and, if asked, its checksum: its version and section
// count.
bool VerifyFile(const std::string& path, const MapLoadOptions& options, const MappedFile& file,
                uint32_t* version, uint32_t* num_sections, std::string* error) {
  const uint8_t* data = file.data();
  const size_t size = file.size();
  if (!CheckHeader(path, data, size, version, error)) return false;
  if (*version < kMinMapFileVersion || *version > kMapFileVersion) {
    if (error) {
      *error = path + ": map version " + std::to_string(*version) + " is not supported, expected " +
               std::to_string(kMinMapFileVersion) + " to " + std::to_string(kMapFileVersion) +
               ": rebuild the map";
    }
    return false;
  }
  if (size < kHeaderSize + kChecksumSize) {
    if (error) *error = path + ": truncated map file (" + std::to_string(size) + " bytes)";
    return false;
  }
  uint64_t declared_size;
  std::memcpy(num_sections, data + 12, 4);
  std::memcpy(&declared_size, data + 16, 8);
  if (declared_size != size) {
    if (error) {
      *error = path + ": " + (size < declared_size ? "truncated map file" : "corrupted map file") +
               " (" + std::to_string(size) + " bytes, its header says " +
               std::to_string(declared_size) + ")";
    }
    return false;
  }
  if (!options.verify_checksum) return true;
  uint32_t stored_crc;
  std::memcpy(&stored_crc, data + size - kChecksumSize, kChecksumSize);
  // A full load reads every byte again to copy it: releasing would only add page faults.
  const uint32_t crc = options.memory_map ? file.ChecksumReleasing(size - kChecksumSize)
                                          : Crc32(Crc32Init(), data, size - kChecksumSize);
  if (crc != stored_crc) {
    if (error) *error = path + ": checksum mismatch: the map file is corrupted";
    return false;
  }
  return true;
}

// The section table, every section inside the payload.
bool ReadSectionTable(const MappedFile& file, uint32_t num_sections, SectionTable* table,
                      std::string* error) {
  const uint8_t* data = file.data();
  const size_t payload_end = file.size() - kChecksumSize;
  if (num_sections > (payload_end - kHeaderSize) / kTableEntrySize) {
    *error = "bad section count";
    return false;
  }
  const size_t table_end = kHeaderSize + kTableEntrySize * num_sections;
  for (uint32_t i = 0; i < num_sections; ++i) {
    const uint8_t* entry = data + kHeaderSize + kTableEntrySize * i;
    uint32_t tag;
    uint64_t offset, length;
    std::memcpy(&tag, entry, 4);
    std::memcpy(&offset, entry + 8, 8);
    std::memcpy(&length, entry + 16, 8);
    if (offset < table_end || offset > payload_end || length > payload_end - offset) {
      *error = "section " + TagName(tag) + " lies outside the file";
      return false;
    }
    table->Add(tag, Span{data + offset, static_cast<size_t>(length)});
  }
  return true;
}

// GDSC, GMOD and the VLAD model.
bool ParseRetrievalSections(const SectionTable& table, Map* result, std::string* error) {
  Span span;
  if (!table.Require(kTagGlobal, &span, error) ||
      !ReadFloatMatrix(span, &result->global_descriptors, error) ||
      !table.Require(kTagGlobalModel, &span, error) ||
      !ParseGlobalModel(span, &result->global_model, error) ||
      !table.Require(kTagVlad, &span, error) || !ParseVladParams(span, &result->vlad, error)) {
    return false;
  }
  DescriptorMatrix pca_mean;
  error->clear();
  if (!table.Find(kTagVladCenters, &span) || !ReadFloatMatrix(span, &result->vlad.centers, error) ||
      !table.Find(kTagVladPcaMean, &span) || !ReadFloatMatrix(span, &pca_mean, error) ||
      !table.Find(kTagVladPcaProjection, &span) ||
      !ReadFloatMatrix(span, &result->vlad.pca_projection, error)) {
    if (error->empty()) *error = "missing a VLAD section";
    return false;
  }
  if (pca_mean.rows() > 0 && pca_mean.cols() != 1) {
    *error = "VLAD PCA mean is not a vector";
    return false;
  }
  result->vlad.pca_mean.resize(pca_mean.rows());
  if (pca_mean.size() > 0) {
    result->vlad.pca_mean = Eigen::Map<const Eigen::VectorXf>(pca_mean.data(), pca_mean.rows());
  }
  return true;
}

// SIFT, CALB, BKND (version 3 on) and the optional TRST.
bool ParseSettingSections(const SectionTable& table, uint32_t version, Map* result,
                          std::string* error) {
  Span span;
  if (!table.Require(kTagSift, &span, error) || !ParseSift(span, &result->sift, error) ||
      !table.Require(kTagCalibration, &span, error) ||
      !ParseCalibration(span, &result->calibrated, error)) {
    return false;
  }
  // Version 2 maps have no backends section: they are SIFT + VLAD, the defaults.
  if (table.Find(kTagBackends, &span)) {
    if (!ParseBackends(span, &result->backends, error)) return false;
  } else if (version >= 3) {
    *error = "missing section BKND";
    return false;
  }
  return !table.Find(kTagTrust, &span) || ParseTrust(span, &result->trust, error);
}

// Every section into *result. Unknown tags are skipped: readers of this version ignore
// sections added later.
bool ParseSections(const SectionTable& table, uint32_t version, const MapLoadOptions& options,
                   const std::shared_ptr<const MappedFile>& file, Map* result, std::string* error) {
  Span span;
  std::vector<ImageRecord> records;
  return table.Require(kTagCameras, &span, error) && ParseCameras(span, &result->cameras, error) &&
         table.Require(kTagImages, &span, error) &&
         ParseImages(span, &result->images, &records, error) &&
         ReadFeatureSections(table, records, options.memory_map, file, result, error) &&
         table.Require(kTagPoints, &span, error) && ParsePoints(span, &result->points3d, error) &&
         ParseRetrievalSections(table, result, error) &&
         ParseSettingSections(table, version, result, error);
}

bool ReadMapChecked(const std::string& path, const MapLoadOptions& options, Map* map,
                    std::string* error) {
  // Shared: a memory-mapped Map (and its copies) keep it; a full load drops it on return.
  const auto file = std::make_shared<MappedFile>();
  if (!file->Open(path, "map file", error)) return false;
  uint32_t version, num_sections;
  if (!VerifyFile(path, options, *file, &version, &num_sections, error)) return false;

  // With the checksum verified the bytes are what the writer wrote; the checks below guard
  // against a file crafted with a valid checksum, and against any damage when the checksum
  // is not verified.
  SectionTable table;
  Map result;
  std::string what;
  if (!ReadSectionTable(*file, num_sections, &table, &what) ||
      !ParseSections(table, version, options, file, &result, &what)) {
    if (error) *error = path + ": corrupted map file: " + what;
    return false;
  }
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

bool WriteMap(const std::string& path, const Map& map, std::string* error) {
  std::string validate_error;
  if (!map.Validate(&validate_error)) {
    if (error) *error = "cannot write " + path + ": " + validate_error;
    return false;
  }
  std::vector<OutSection> sections = MapSections(map);
  return WriteSections(path, &sections, error);
}

bool ReadMapHeader(const std::string& path, uint32_t* version, std::string* error) {
  struct stat st;
  const int fd = OpenRegularFile(path, "map file", &st, error);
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
