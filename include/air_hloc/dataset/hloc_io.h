// hloc's text formats: query lists ("name MODEL w h params...") and results
// ("name qw qx qy qz tx ty tz", cam_from_world).
#pragma once

#include <Eigen/Core>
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

// Pose covariances beside a results file: "name c00 c01 ... c55", the 6x6 row-major in the
// convention of pose/refine.h ([rotation about world axes (rad), camera centre (m)]).
// Only poses with a valid covariance are listed. The reader checks 37 fields, finite
// values, symmetry and unique names.
struct PoseCovariance {
  std::string name;
  Eigen::Matrix<double, 6, 6> covariance;
};
bool WriteCovariances(const std::string& path, const std::vector<PoseCovariance>& covariances,
                      std::string* error);
bool ReadCovariances(const std::string& path, std::vector<PoseCovariance>* covariances,
                     std::string* error);

}  // namespace air_hloc
