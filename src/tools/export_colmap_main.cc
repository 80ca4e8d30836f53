// air_hloc_export_colmap: a map file -> a COLMAP sparse model (and optionally hloc feature
// files), e.g. to inspect the map in COLMAP's GUI.
#include <CLI/CLI.hpp>
#include <iostream>

#include "air_hloc/io/colmap_map.h"
#include "air_hloc/io/hloc_features.h"
#include "air_hloc/map/map_file.h"

namespace air_hloc {
namespace {

bool WriteFeatureFiles(const Map& map, const std::string& features_path,
                       const std::string& global_path, bool half, std::string* error) {
  if (!features_path.empty()) {
    HlocFeatureWriter writer;
    if (!writer.Create(features_path, half, error)) return false;
    DescriptorMatrix scratch;
    for (int i = 0; i < map.NumImages(); ++i) {
      const ImageFeatureView view = map.Features(i);
      HlocLocalFeatures f;
      f.keypoints = Eigen::Map<const KeypointMatrix>(view.keypoints, view.size, 2);
      f.descriptors = map.Descriptors(i, &scratch);
      const Camera& camera = map.cameras[map.images[i].camera_id];
      f.width = camera.width;
      f.height = camera.height;
      if (!writer.WriteLocal(map.images[i].name, f, error)) return false;
    }
    if (!writer.Commit(error)) return false;
  }
  if (!global_path.empty()) {
    HlocFeatureWriter writer;
    if (!writer.Create(global_path, half, error)) return false;
    for (int i = 0; i < map.NumImages(); ++i) {
      if (!writer.WriteGlobal(map.images[i].name, map.global_descriptors.row(i).transpose(), error))
        return false;
    }
    if (!writer.Commit(error)) return false;
  }
  return true;
}

}  // namespace
}  // namespace air_hloc

int main(int argc, char** argv) {
  using namespace air_hloc;
  CLI::App app{"Write an air_hloc map as a COLMAP sparse model (cameras, images, points3D)."};
  std::string map_path, out, format = "bin", features, global;
  bool half = false;
  app.add_option("--map", map_path, "map file")->required();
  app.add_option("--out", out, "model folder to write (created when missing)")->required();
  app.add_option("--format", format, "bin or txt")->capture_default_str();
  app.add_option("--features", features,
                 "also write the keypoints and descriptors as an hloc feats-*.h5 file");
  app.add_option("--global", global,
                 "also write the global descriptors as an hloc global-feats-*.h5 file");
  app.add_flag("--half", half, "store the h5 descriptors as float16 (hloc's as_half)");
  CLI11_PARSE(app, argc, argv);

  const std::string tool_error = "air_hloc_export_colmap: error: ";
  if (format != "bin" && format != "txt") {
    std::cerr << tool_error << "--format '" << format << "' is not bin or txt\n";
    return 2;
  }
  std::string error;
  Map map;
  ColmapModel model;
  if (!ReadMap(map_path, &map, &error) || !MapToColmapModel(map, &model, &error) ||
      !WriteColmapModel(out, format == "bin" ? ColmapFormat::kBinary : ColmapFormat::kText, model,
                        &error) ||
      !WriteFeatureFiles(map, features, global, half, &error)) {
    std::cerr << tool_error << error << "\n";
    return 1;
  }
  std::cout << "exported " << model.images.size() << " images, " << model.points3d.size()
            << " 3D points -> " << out << "\n";
  return 0;
}
