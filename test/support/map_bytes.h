// Byte-level edits of a map file (see include/air_hloc/map/map_file.h for the layout), as
// a crafted or damaged file would have them: shared by the loader and tool tests.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <string>

namespace air_hloc {
namespace testing {

// Bitwise CRC-32 (IEEE, as zlib), independent of the implementation under test.
inline uint32_t Crc32(const std::string& bytes, size_t size) {
  uint32_t crc = 0xffffffffu;
  for (size_t i = 0; i < size; ++i) {
    crc ^= static_cast<uint8_t>(bytes[i]);
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

// Recomputes the trailing checksum, as a forger would.
inline void FixChecksum(std::string* bytes) {
  const uint32_t crc = Crc32(*bytes, bytes->size() - 4);
  std::memcpy(&(*bytes)[bytes->size() - 4], &crc, 4);
}

// Index of a tag in the section table; -1 (and a test failure) when absent.
inline int FindSectionIndex(const std::string& bytes, const std::string& name) {
  uint32_t num_sections;
  std::memcpy(&num_sections, &bytes[12], 4);
  for (uint32_t i = 0; i < num_sections; ++i) {
    if (bytes.compare(24 + 24 * i, 4, name) == 0) return static_cast<int>(i);
  }
  ADD_FAILURE() << "no section " << name;
  return -1;
}

// Section (offset, size) of a tag in a map file's bytes.
inline std::pair<uint64_t, uint64_t> FindSection(const std::string& bytes,
                                                 const std::string& name) {
  const int i = FindSectionIndex(bytes, name);
  if (i < 0) return {0, 0};
  uint64_t offset, size;
  std::memcpy(&offset, &bytes[24 + 24 * i + 8], 8);
  std::memcpy(&size, &bytes[24 + 24 * i + 16], 8);
  return {offset, size};
}

// Rewrites an array section's header to rows x cols and cuts the section to the header
// alone (no payload), then fixes the checksum.
inline std::string ForgeArrayShape(const std::string& bytes, const std::string& name, uint64_t rows,
                                   uint64_t cols) {
  std::string out = bytes;
  const int i = FindSectionIndex(out, name);
  if (i < 0) return out;
  const uint64_t offset = FindSection(out, name).first;
  const uint64_t header_only = 64;
  std::memcpy(&out[offset + 8], &rows, 8);
  std::memcpy(&out[offset + 16], &cols, 8);
  std::memcpy(&out[24 + 24 * i + 16], &header_only, 8);
  FixChecksum(&out);
  return out;
}

}  // namespace testing
}  // namespace air_hloc
