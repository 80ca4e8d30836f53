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
// MapLoadOptions::memory_map keeps the feature arrays in the file instead (see below).
// Any change to the layout or to a stored struct (e.g. a new SiftOptions field) must bump
// kMapFileVersion.
#pragma once

#include <cstdint>
#include <string>

#include "air_hloc/map/map.h"

namespace air_hloc {

// 2: the VLAD section stores the per-image descriptor cap.
// 3: the backends section (BKND: which local and global backends made the map); version 2
//    maps still load, as SIFT + VLAD.
constexpr uint32_t kMapFileVersion = 3;
constexpr uint32_t kMinMapFileVersion = 2;

struct MapLoadOptions {
  // false: copy and decode everything into the Map (float16 descriptors become float32, so
  // the process holds about twice the file). true: map the file read-only and parse only
  // the small sections (cameras, image records, 3D points, retrieval model, options); the
  // keypoints, scales, descriptors and 3D ids stay in the file, read through Map::Features /
  // Descriptors / CopyFeatures (Map::mapped_features, shared by copies of the Map), and
  // descriptors are decoded per call. Pages are read on first use and stay in the page
  // cache, shared between processes using the same map.
  // The file must not be modified in place while mapped (a shrinking file makes later reads
  // fault with SIGBUS); replace it by rename, as WriteMap does.
  bool memory_map = false;  // default false
  // true: CRC-32 over every byte (for a mapped load: sequentially through the mapping, in
  // windows released as it goes, so it never holds the whole file). false: skipped, so that
  // a mapped load does not read the whole file. Every structural check still runs (header,
  // declared size against the file size, so a truncated file fails; section bounds and
  // alignment; array shapes against the image records; Map::Validate, which reads every
  // keypoint, scale and 3D id, about 7% of a float16 map, so that no out-of-range 3D id is
  // ever dereferenced). What is then NOT detected: damage that leaves the structure valid,
  // e.g. flipped descriptor bits, or wrong but in-range keypoints, 3D ids, point
  // coordinates or poses: wrong results, never an out-of-bounds read.
  bool verify_checksum = true;  // default true

  void Check() const;  // Every combination is valid today; kept for the Options convention.
};

// Validates the map first; fails without touching path if it is inconsistent. Works for a
// memory-mapped Map too, also onto the file it maps (the old file stays mapped until the
// Map goes; the new one is renamed into place).
bool WriteMap(const std::string& path, const Map& map, std::string* error);
// Fails with a message naming the file and the problem for a missing, truncated,
// corrupted (checksum, unless disabled) or wrong-version file. *map is unchanged on failure.
bool ReadMap(const std::string& path, const MapLoadOptions& options, Map* map, std::string* error);
// A full copy, checksum verified: ReadMap(path, MapLoadOptions(), map, error).
bool ReadMap(const std::string& path, Map* map, std::string* error);
// Reads only the magic and version (cheap): false if the file is missing or not a map.
bool ReadMapHeader(const std::string& path, uint32_t* version, std::string* error);

}  // namespace air_hloc
