// Which local-feature and global-descriptor backends made a map, stored in the map file
// (section BKND), and the factory that builds the same backends for queries. A query-side
// backend that differs from the map's (another ONNX model, a missing one) is refused: its
// descriptors would not be comparable with the map's.
#pragma once

#include <memory>
#include <string>

#include "air_hloc/features/local_features.h"
#include "air_hloc/features/onnx_features.h"
#include "air_hloc/features/sift.h"
#include "air_hloc/retrieval/global_descriptor.h"
#include "air_hloc/retrieval/vlad.h"

namespace air_hloc {

struct Map;

// Local kinds: "sift" (built-in SIFT/RootSIFT with Map::sift), "onnx_dense" (a
// SuperPoint-style ONNX model, OnnxDenseExtractor), "onnx_sparse" (a model that outputs
// keypoints, scores and descriptors, OnnxSparseExtractor), "external" (features imported from
// hloc files; no query-side extractor is known). Global kinds: "vlad" (built-in,
// Map::vlad), "onnx" (OnnxGlobalDescriptor), "external" (imported global descriptors).
// The global descriptor's name (netvlad, eigenplaces, ...) is Map::global_model.
struct BackendSpec {
  std::string kind;
  // Local only: what the features are, e.g. rootsift, superpoint (hloc's feature
  // configuration name). The global descriptor's name is Map::global_model.
  std::string name;
  // Backend configuration as "key=value" lines (e.g. an ONNX model's input size and
  // normalisation); empty for the built-in backends, whose options the map stores itself.
  std::string config;
  // Lowercase hex SHA-256 of the model file; empty for backends without one.
  std::string model_sha256;

  bool operator==(const BackendSpec& o) const {
    return kind == o.kind && name == o.name && config == o.config && model_sha256 == o.model_sha256;
  }
};

struct MapBackends {
  // Maps written before backends were stored are SIFT + VLAD.
  BackendSpec local{"sift", "rootsift", "", ""};
  BackendSpec global{"vlad", "", "", ""};
};

// Query-side backend settings (not stored in the map).
struct BackendOptions {
  // ONNX model files for maps whose backends use one; their SHA-256 must match the map's.
  std::string local_model;             // default "": none
  std::string global_model;            // default "": none
  DnnOptions dnn;                      // cv::dnn backend and target (default opencv / cpu)
  void Check() const { dnn.Check(); }  // Throws std::invalid_argument.
};

// An ONNX backend for a new map: the model file, its configuration (OnnxConfig's
// key=value text) and the name the map stores.
struct OnnxBackendSetup {
  std::string model;   // empty: the built-in backend
  std::string config;  // OnnxConfig text; empty: OnnxConfig's defaults
  std::string name;
};
// kind "onnx_dense", "onnx_sparse" or "onnx": the spec with the model's SHA-256 and the canonical
// config.
bool DescribeOnnxBackend(const std::string& kind, const OnnxBackendSetup& setup, BackendSpec* spec,
                         std::string* error);

// Lowercase hex SHA-256 of a file (OpenSSL); false with *error when it cannot be read.
bool FileSha256(const std::string& path, std::string* hex, std::string* error);

// The map's backends for queries; false with *error naming the map's backend and what is
// missing or differs (for ONNX: no model given, or one whose SHA-256 is not the map's).
// The Map forms also check the map's descriptor dimension against the extractor's.
bool MakeLocalExtractor(const BackendSpec& spec, const SiftOptions& sift,
                        const BackendOptions& options,
                        std::unique_ptr<LocalFeatureExtractor>* extractor, std::string* error);
bool MakeLocalExtractor(const Map& map, const BackendOptions& options,
                        std::unique_ptr<LocalFeatureExtractor>* extractor, std::string* error);
bool MakeGlobalDescriptor(const BackendSpec& spec, const std::string& name, const VladModel& vlad,
                          const BackendOptions& options,
                          std::unique_ptr<GlobalDescriptor>* descriptor, std::string* error);
bool MakeGlobalDescriptor(const Map& map, const BackendOptions& options,
                          std::unique_ptr<GlobalDescriptor>* descriptor, std::string* error);

// The paper's presets hold thresholds for one global descriptor each (netvlad*,
// eigenplaces): a warning naming both when the map's global descriptor is another one, ""
// when they agree or no such preset is given.
std::string PresetWarning(const std::string& preset, const std::string& global_model);

}  // namespace air_hloc
