// hloc's text formats: query lists ("name MODEL w h params...") and results
// ("name qw qx qy qz tx ty tz", cam_from_world).
#pragma once

#include <string>
#include <vector>

#include "air_hloc/geometry/camera.h"
#include "air_hloc/geometry/rigid3.h"

namespace air_hloc {

struct QueryEntry {
  std::string name;
  Camera camera;
};

bool ReadQueryList(const std::string& path, std::vector<QueryEntry>* queries, std::string* error);
bool ParseQueryLine(const std::string& line, QueryEntry* entry, std::string* error);

struct PoseResult {
  std::string name;
  Rigid3d cam_from_world;
};

// Written atomically.
bool WriteResults(const std::string& path, const std::vector<PoseResult>& results,
                  std::string* error);
bool ReadResults(const std::string& path, std::vector<PoseResult>* results, std::string* error);

}  // namespace air_hloc
