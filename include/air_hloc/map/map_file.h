// Versioned binary map file: magic, version, section table, payload, CRC-32 checksum.
// Written atomically (temporary file, fsync, rename).
#pragma once

#include <string>

#include "air_hloc/map/map.h"

namespace air_hloc {

constexpr uint32_t kMapFileVersion = 1;

bool WriteMap(const std::string& path, const Map& map, std::string* error);
// Fails with a message naming the file and the problem for a missing, truncated,
// corrupted (checksum) or wrong-version file.
bool ReadMap(const std::string& path, Map* map, std::string* error);

}  // namespace air_hloc
