// The map file's feature arrays: keypoints (KPTS), scales (SCAL), descriptors (DESC, at the
// map's storage precision) and 3D point ids (P3ID), each one array section with the rows of
// every image in turn (their counts are the image records).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "air_hloc/map/map.h"
#include "air_hloc/util/mapped_file.h"
#include "map_file_layout.h"
#include "map_file_sections.h"

namespace air_hloc {
namespace map_file_internal {

// Appends the four sections, borrowing the arrays of the Map (or of its mapping); the
// totals are WriteImages'.
void AddFeatureSections(const Map& map, uint64_t total_keypoints, uint64_t descriptor_dim,
                        std::vector<OutSection>* sections);

// Reads the four sections of `file` against the image records: with memory_map,
// result->mapped_features views them in the mapping (and keeps `file`); otherwise they are
// copied, descriptors decoded to float32, into result->images (which ParseImages made).
bool ReadFeatureSections(const SectionTable& table, const std::vector<ImageRecord>& records,
                         bool memory_map, const std::shared_ptr<const MappedFile>& file,
                         Map* result, std::string* error);

}  // namespace map_file_internal
}  // namespace air_hloc
