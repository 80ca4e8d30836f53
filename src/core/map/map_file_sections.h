// One Write / Parse pair per small section of the map file, each the other's inverse. A
// Write returns the section's bytes; a Parse reads them back, with a short description of
// the problem in *error (never null) when they are malformed. The feature arrays are in
// map_file_features.h.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "air_hloc/map/map.h"
#include "map_file_layout.h"

namespace air_hloc {
namespace map_file_internal {

// CAMS: count, then per camera model, width, height and parameters.
std::string WriteCameras(const std::vector<Camera>& cameras);
bool ParseCameras(const Span& span, std::vector<Camera>* cameras, std::string* error);

// IMGS: per image its name, camera, pose and the size of its rows in the feature arrays.
struct ImageRecord {
  uint64_t num_keypoints = 0;
  uint32_t descriptor_dim = 0;
};
// Also the rows of the feature arrays and their descriptor dimension (that of the last
// image with features; 0 without any).
std::string WriteImages(const Map& map, uint64_t* total_keypoints, uint64_t* descriptor_dim);
bool ParseImages(const Span& span, std::vector<MapImage>* images, std::vector<ImageRecord>* records,
                 std::string* error);

// PTS3: per 3D point its position, mean reprojection error and track length.
std::string WritePoints(const std::vector<MapPoint>& points);
bool ParsePoints(const Span& span, std::vector<MapPoint>* points, std::string* error);

// GMOD: the global descriptor's name.
std::string WriteGlobalModel(const std::string& name);
bool ParseGlobalModel(const Span& span, std::string* name, std::string* error);

// VLAD: the scalar part of the VLAD model (the matrices are array sections).
std::string WriteVladParams(const VladModel& vlad);
bool ParseVladParams(const Span& span, VladModel* vlad, std::string* error);

// SIFT: the options the map's SIFT features were made with.
std::string WriteSift(const SiftOptions& sift);
bool ParseSift(const Span& span, SiftOptions* sift, std::string* error);

// CALB: calibrated thresholds.
std::string WriteCalibration(const CalibratedThresholds& calibrated);
bool ParseCalibration(const Span& span, CalibratedThresholds* calibrated, std::string* error);

// BKND: the local then the global backend, each as kind, name, config and model SHA-256.
std::string WriteBackends(const MapBackends& backends);
bool ParseBackends(const Span& span, MapBackends* backends, std::string* error);

// TRST: the trust model (written only when valid). One over another build's evidence
// features parses as no model.
std::string WriteTrust(const TrustModel& trust);
bool ParseTrust(const Span& span, TrustModel* trust, std::string* error);

}  // namespace map_file_internal
}  // namespace air_hloc
