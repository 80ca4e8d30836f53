#include "air_hloc/features/backend.h"

#include <openssl/evp.h>

#include <cstdio>
#include <memory>

#include "air_hloc/features/onnx_sparse.h"
#include "air_hloc/features/sift.h"
#include "air_hloc/map/map.h"
#include "air_hloc/retrieval/vlad.h"
#include "air_hloc/util/file_util.h"

namespace air_hloc {
namespace {

int MapDescriptorDim(const Map& map) {
  if (map.mapped_features) return map.mapped_features->descriptor_dim;
  for (const MapImage& im : map.images) {
    if (im.features.size() > 0) return static_cast<int>(im.features.descriptors.cols());
  }
  return -1;
}

std::string Describe(const BackendSpec& spec) {
  return spec.kind + (spec.name.empty() ? "" : " (" + spec.name + ")");
}

// A model given for a backend that takes none is a mistake worth stopping for: the user
// expects it to be used.
bool RefuseUnusedModel(const std::string& what, const BackendSpec& spec, const std::string& model,
                       std::string* error) {
  if (model.empty()) return true;
  *error = "the map's " + what + " backend is " + Describe(spec) + ", which takes no model, but " +
           model + " was given: the query would not be processed as the map was";
  return false;
}

}  // namespace

bool FileSha256(const std::string& path, std::string* hex, std::string* error) {
  std::unique_ptr<FILE, int (*)(FILE*)> file(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!file) {
    *error = "cannot read model " + path;
    return false;
  }
  std::unique_ptr<EVP_MD_CTX, void (*)(EVP_MD_CTX*)> ctx(EVP_MD_CTX_new(), &EVP_MD_CTX_free);
  if (!ctx || EVP_DigestInit_ex(ctx.get(), EVP_sha256(), nullptr) != 1) {
    *error = "SHA-256 is not available";
    return false;
  }
  std::vector<unsigned char> buffer(1 << 16);
  size_t n;
  while ((n = std::fread(buffer.data(), 1, buffer.size(), file.get())) > 0) {
    EVP_DigestUpdate(ctx.get(), buffer.data(), n);
  }
  if (std::ferror(file.get())) {
    *error = "cannot read model " + path;
    return false;
  }
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int size = 0;
  EVP_DigestFinal_ex(ctx.get(), digest, &size);
  static const char kHex[] = "0123456789abcdef";
  hex->clear();
  for (unsigned int i = 0; i < size; ++i) {
    hex->push_back(kHex[digest[i] >> 4]);
    hex->push_back(kHex[digest[i] & 15]);
  }
  return true;
}

bool DescribeOnnxBackend(const std::string& kind, const OnnxBackendSetup& setup, BackendSpec* spec,
                         std::string* error) {
  OnnxConfig config;
  if (!OnnxConfig::FromText(setup.config, &config, error)) return false;
  BackendSpec out{kind, kind == "onnx" ? "" : setup.name, config.ToText(), ""};
  if (!FileSha256(setup.model, &out.model_sha256, error)) return false;
  *spec = out;
  return true;
}

namespace {

// The query's ONNX model must be the map's, byte for byte.
bool CheckOnnxModel(const std::string& what, const BackendSpec& spec, const std::string& model,
                    OnnxConfig* config, std::string* error) {
  if (model.empty()) {
    const std::string side = what == "local features" ? "local" : "global";
    *error = "the map's " + what + " come from an ONNX model (SHA-256 " + spec.model_sha256 +
             "): give that model (--" + side + "-model in the tools, ~" + side +
             "_model in the node)";
    return false;
  }
  std::string sha;
  if (!FileSha256(model, &sha, error)) return false;
  if (sha != spec.model_sha256) {
    *error = "the " + what + " model " + model + " (SHA-256 " + sha +
             ") is not the one the map was built with (SHA-256 " + spec.model_sha256 +
             "): its outputs would not be comparable with the map's";
    return false;
  }
  return OnnxConfig::FromText(spec.config, config, error);
}

template <typename OnnxExtractor>
bool MakeOnnxExtractor(const BackendSpec& spec, const BackendOptions& options,
                       std::unique_ptr<LocalFeatureExtractor>* extractor, std::string* error) {
  OnnxConfig config;
  std::unique_ptr<OnnxExtractor> onnx;
  if (!CheckOnnxModel("local features", spec, options.local_model, &config, error) ||
      !OnnxExtractor::Create(options.local_model, config, options.dnn, spec.name, &onnx, error)) {
    return false;
  }
  *extractor = std::move(onnx);
  return true;
}

}  // namespace

bool MakeLocalExtractor(const BackendSpec& spec, const SiftOptions& sift,
                        const BackendOptions& options,
                        std::unique_ptr<LocalFeatureExtractor>* extractor, std::string* error) {
  if (spec.kind == "sift") {
    if (!RefuseUnusedModel("local feature", spec, options.local_model, error)) return false;
    *extractor = std::make_unique<SiftExtractor>(sift);
    return true;
  }
  if (spec.kind == "onnx_dense") {
    return MakeOnnxExtractor<OnnxDenseExtractor>(spec, options, extractor, error);
  }
  if (spec.kind == "onnx_sparse") {
    return MakeOnnxExtractor<OnnxSparseExtractor>(spec, options, extractor, error);
  }
  if (spec.kind == "external") {
    *error = "the map's local features (" + spec.name +
             ") were imported from feature files, and air_hloc cannot extract them from a query "
             "image; import with the features of a backend it runs (SIFT: air_hloc_import "
             "without --features)";
    return false;
  }
  *error = "the map's local feature backend '" + spec.kind + "' is not supported by this build";
  return false;
}

bool MakeLocalExtractor(const Map& map, const BackendOptions& options,
                        std::unique_ptr<LocalFeatureExtractor>* extractor, std::string* error) {
  std::unique_ptr<LocalFeatureExtractor> result;
  if (!MakeLocalExtractor(map.backends.local, map.sift, options, &result, error)) return false;
  const int dim = MapDescriptorDim(map);
  if (dim >= 0 && dim != result->DescriptorDim()) {
    *error = "the map's descriptors are " + std::to_string(dim) + "-dimensional, the " +
             result->Name() + " extractor gives " + std::to_string(result->DescriptorDim());
    return false;
  }
  *extractor = std::move(result);
  return true;
}

bool MakeGlobalDescriptor(const BackendSpec& spec, const std::string& name, const VladModel& vlad,
                          const BackendOptions& options,
                          std::unique_ptr<GlobalDescriptor>* descriptor, std::string* error) {
  if (spec.kind == "vlad") {
    if (!RefuseUnusedModel("global descriptor", spec, options.global_model, error)) return false;
    if (vlad.centers.rows() == 0) {
      *error = "the map has no VLAD codebook";
      return false;
    }
    *descriptor = std::make_unique<VladDescriptor>(vlad);
    return true;
  }
  if (spec.kind == "onnx") {
    OnnxConfig config;
    std::unique_ptr<OnnxGlobalDescriptor> onnx;
    if (!CheckOnnxModel("global descriptors", spec, options.global_model, &config, error) ||
        !OnnxGlobalDescriptor::Create(options.global_model, config, options.dnn, name, &onnx,
                                      error)) {
      return false;
    }
    *descriptor = std::move(onnx);
    return true;
  }
  if (spec.kind == "external") {
    *error = "the map's global descriptors (" + name +
             ") were imported from a feature file, and air_hloc cannot compute them for a query "
             "image; import without --global (VLAD is then learned from the map)";
    return false;
  }
  *error = "the map's global descriptor backend '" + spec.kind + "' is not supported by this build";
  return false;
}

bool MakeGlobalDescriptor(const Map& map, const BackendOptions& options,
                          std::unique_ptr<GlobalDescriptor>* descriptor, std::string* error) {
  std::unique_ptr<GlobalDescriptor> result;
  if (!MakeGlobalDescriptor(map.backends.global, map.global_model, map.vlad, options, &result,
                            error)) {
    return false;
  }
  if (result->Dim() != map.global_descriptors.cols()) {
    *error = "the map's global descriptors are " + std::to_string(map.global_descriptors.cols()) +
             "-dimensional, the " + result->Name() + " descriptor gives " +
             std::to_string(result->Dim());
    return false;
  }
  *descriptor = std::move(result);
  return true;
}

std::string PresetWarning(const std::string& preset, const std::string& global_model) {
  std::string descriptor;
  if (preset.rfind("netvlad", 0) == 0) descriptor = "netvlad";
  if (preset == "eigenplaces") descriptor = "eigenplaces";
  if (descriptor.empty() || descriptor == global_model) return "";
  return "--preset " + preset + " holds thresholds for " + descriptor +
         " similarities, but the map's global descriptor is " + global_model +
         ": its similarities are on another scale (air_hloc_calibrate derives thresholds for it)";
}

}  // namespace air_hloc
