// air_hloc_import: a COLMAP (or hloc) sparse model -> one binary map file.
#include <CLI/CLI.hpp>
#include <iostream>

#include "air_hloc/io/colmap_map.h"
#include "air_hloc/map/map_file.h"
#include "air_hloc/util/timer.h"
#include "feature_flags.h"

int main(int argc, char** argv) {
  using namespace air_hloc;
  CLI::App app{
      "Import a COLMAP sparse model (cameras/images/points3D, .bin or .txt) as an air_hloc map. "
      "With hloc feature files the model's points2D index their keypoints; without, SIFT is "
      "extracted from --images and associated with the model's tracks by reprojection."};
  std::string colmap, out, precision = "float16";
  ColmapImportOptions options;
  bool quiet = false;
  app.add_option("--colmap", colmap, "COLMAP model folder")->required();
  app.add_option("--out", out, "map file to write")->required();
  app.add_option("--features", options.features_path,
                 "hloc local features (feats-*.h5); default: SIFT from --images");
  app.add_flag("--features-are-sift", options.features_are_sift,
               "the features file holds air_hloc's own SIFT (air_hloc_export_colmap --features "
               "of a SIFT map), so queries can run SIFT; otherwise the map's local features "
               "are external and cannot be extracted from queries");
  app.add_option("--global", options.global_path,
                 "hloc global features (global-feats-*.h5); default: VLAD learned from the "
                 "local descriptors");
  app.add_option("--global-name", options.global_name,
                 "name of the global descriptor stored in the map (default: NAME of "
                 "global-feats-NAME.h5)");
  app.add_option("--images", options.image_dir, "folder the model's image names are relative to");
  AddFeatureFlags(&app, &options.sift, &options.vlad, &precision, &options.num_threads);
  app.add_option("--association-radius", options.association_radius,
                 "SIFT: a model observation takes the nearest keypoint within this many pixels "
                 "of its 3D point's projection")
      ->capture_default_str();
  app.add_option("--max-keypoint-offset", options.max_keypoint_offset,
                 "hloc features: largest distance (px) between a keypoint and its point2D")
      ->capture_default_str();
  app.add_flag("--quiet", quiet, "no progress output");
  CLI11_PARSE(app, argc, argv);

  const std::string tool_error = "air_hloc_import: error: ";
  if (!ApplyPrecisionFlag(tool_error, precision, &options.sift)) return 2;
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    std::cerr << tool_error << e.what() << "\n";
    return 2;
  }
  std::string error;
  ColmapModel model;
  Timer timer;
  if (!ReadColmapModel(colmap, &model, &error)) {
    std::cerr << tool_error << error << "\n";
    return 1;
  }
  Map map;
  const ProgressCallback progress = [quiet](int done, int total, const std::string& stage) {
    if (!quiet) std::cerr << "\r" << stage << " " << done << "/" << total << std::flush;
  };
  if (!ImportColmapModel(options, model, &map, &error, progress)) {
    if (!quiet) std::cerr << "\n";
    std::cerr << tool_error << error << "\n";
    return 1;
  }
  if (!WriteMap(out, map, &error)) {
    std::cerr << tool_error << error << "\n";
    return 1;
  }
  size_t observations = 0;
  for (const MapPoint& p : map.points3d) observations += p.track_length;
  if (!quiet) std::cerr << "\n";
  std::cout << "imported " << map.NumImages() << " images, " << map.points3d.size() << " of "
            << model.points3d.size() << " 3D points (" << observations
            << " observations), global descriptor " << map.global_model << " in "
            << timer.ElapsedMs() / 1000.0 << " s -> " << out << "\n";
  return 0;
}
