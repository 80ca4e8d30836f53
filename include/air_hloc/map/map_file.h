// Versioned binary map file: magic, version, section table, payload, CRC-32 checksum.
// Written atomically (temporary file, fsync, rename).
//
// Layout (little-endian):
//   0   char[8]  magic "AIRHLOC\0"
//   8   uint32   version (kMapFileVersion)
//   12  uint32   number of sections S
//   16  uint64   file size in bytes, checksum included
//   24  S x {uint32 tag, uint32 reserved, uint64 offset, uint64 size}
//   ... section payloads, each starting at a multiple of 64 bytes (zero padding between)
//   end uint32   CRC-32 (zlib) of every byte before it
// Array sections (keypoints, scales, descriptors, 3D point ids, global descriptors, VLAD
// matrices) are a 64-byte header {uint32 dtype, uint32 reserved, uint64 rows, uint64 cols}
// followed by the row-major data, so the data is 64-byte aligned and could be memory-mapped.
// Local descriptors are stored at map.sift.descriptor_precision (float32, IEEE float16, or
// uint8 = round(255 x)) and read back as float32 (uint8 rows re-normalised); float32 and
// float16 descriptors that are already float16 values round-trip exactly.
// Any change to the layout or to a stored struct (e.g. a new SiftOptions field) must bump
// kMapFileVersion.
#pragma once

#include <cstdint>
#include <string>

#include "air_hloc/map/map.h"

namespace air_hloc {

// 2: the VLAD section stores the per-image descriptor cap.
constexpr uint32_t kMapFileVersion = 2;

// Validates the map first; fails without touching path if it is inconsistent.
bool WriteMap(const std::string& path, const Map& map, std::string* error);
// Fails with a message naming the file and the problem for a missing, truncated,
// corrupted (checksum) or wrong-version file. *map is unchanged on failure.
bool ReadMap(const std::string& path, Map* map, std::string* error);
// Reads only the magic and version (cheap): false if the file is missing or not a map.
bool ReadMapHeader(const std::string& path, uint32_t* version, std::string* error);

}  // namespace air_hloc
