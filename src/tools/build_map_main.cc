// air_hloc_build_map: posed mapping images (7-Scenes layout) -> one binary map file.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <vector>

#include "air_hloc/dataset/seven_scenes.h"
#include "air_hloc/map/builder.h"
#include "air_hloc/map/map_file.h"
#include "air_hloc/util/file_util.h"
#include "air_hloc/util/timer.h"

int main(int argc, char** argv) {
  using namespace air_hloc;
  CLI::App app{"Build an AIR-HLoc map from posed mapping images (the TrainSplit sequences)."};
  std::string dataset, out, precision = "float16";
  MapBuilderOptions options;
  bool no_depth = false, quiet = false;
  int max_images = 0;
  app.add_option("--dataset", dataset, "dataset root in the 7-Scenes layout")->required();
  app.add_option("--out", out, "map file to write")->required();
  app.add_flag("--no-depth", no_depth, "triangulate 3D points instead of lifting depth");
  app.add_option("--max-keypoints", options.sift.max_keypoints, "SIFT keypoint cap")
      ->capture_default_str();
  app.add_option("--max-image-size", options.sift.max_image_size, "longest image side")
      ->capture_default_str();
  app.add_option("--precision", precision, "descriptor storage: float32, float16, uint8")
      ->capture_default_str();
  app.add_option("--vlad-clusters", options.vlad.num_clusters, "VLAD codebook size")
      ->capture_default_str();
  app.add_option("--vlad-pca", options.vlad.pca_dim, "PCA-whitened VLAD dimension (0: none)")
      ->capture_default_str();
  app.add_option("--pairs-per-image", options.pairs_per_image, "covisible pairs per image")
      ->capture_default_str();
  app.add_option("--threads", options.num_threads, "worker threads (0: all cores)")
      ->capture_default_str();
  app.add_option("--max-images", max_images,
                 "map only this many mapping images, evenly spaced over the TrainSplit "
                 "sequences in order (0: all), e.g. for maps of several sizes")
      ->capture_default_str();
  std::string local_config, global_config;
  options.local_onnx.name = "onnx_dense";
  options.global_onnx.name = "onnx";
  app.add_option("--local-onnx", options.local_onnx.model,
                 "SuperPoint-style ONNX model for the local features instead of SIFT");
  app.add_option("--local-onnx-config", local_config,
                 "its configuration file (key=value lines, docs/onnx.md)");
  app.add_option("--local-name", options.local_onnx.name, "name of the ONNX local features")
      ->capture_default_str();
  app.add_option("--global-onnx", options.global_onnx.model,
                 "ONNX model for the global descriptor instead of VLAD");
  app.add_option("--global-onnx-config", global_config, "its configuration file");
  app.add_option("--global-name", options.global_onnx.name,
                 "name of the ONNX global descriptor (netvlad, eigenplaces: the --preset it "
                 "matches)")
      ->capture_default_str();
  app.add_option("--dnn-backend", options.dnn.backend, "cv::dnn backend: opencv, cuda")
      ->capture_default_str();
  app.add_option("--dnn-target", options.dnn.target, "cv::dnn target: cpu, cuda, cuda_fp16")
      ->capture_default_str();
  app.add_flag("--quiet", quiet, "no progress output");
  CLI11_PARSE(app, argc, argv);

  options.use_depth = !no_depth;
  if (!DescriptorPrecisionFromName(precision, &options.sift.descriptor_precision)) {
    std::cerr << "air_hloc_build_map: error: --precision '" << precision
              << "' is not one of float32, float16, uint8\n";
    return 2;
  }
  if (max_images < 0) {
    std::cerr << "air_hloc_build_map: error: --max-images must be >= 0 (0: all)\n";
    return 2;
  }
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    std::cerr << "air_hloc_build_map: error: " << e.what() << "\n";
    return 2;
  }
  std::string error;
  for (auto [path, text] :
       {std::pair<const std::string*, std::string*>{&local_config, &options.local_onnx.config},
        {&global_config, &options.global_onnx.config}}) {
    if (!path->empty() && !ReadFileToString(*path, text, &error)) {
      std::cerr << "air_hloc_build_map: error: " << error << "\n";
      return 1;
    }
  }
  PosedImageSet images;
  if (!ReadSevenScenes(dataset, Split::kTrain, &images, &error)) {
    std::cerr << "air_hloc_build_map: error: " << error << "\n";
    return 1;
  }
  const size_t total = images.images.size();
  if (max_images > 0 && static_cast<size_t>(max_images) < total) {
    // Evenly spaced, so that a smaller map still covers the whole scene.
    std::vector<PosedImage> subset;
    for (size_t i = 0; i < static_cast<size_t>(max_images); ++i) {
      subset.push_back(images.images[i * total / max_images]);
    }
    images.images = std::move(subset);
  }
  Timer timer;
  std::string last_stage;
  auto progress = [&](int done, int total, const std::string& stage) {
    if (quiet) return;
    if (stage != last_stage && !last_stage.empty()) std::fprintf(stderr, "\n");
    last_stage = stage;
    std::fprintf(stderr, "\r[%7.1f s] %-9s %d/%d", timer.ElapsedMs() / 1000.0, stage.c_str(), done,
                 total);
    std::fflush(stderr);
  };
  Map map;
  if (!BuildMap(options, images, &map, &error, progress)) {
    std::cerr << "\nair_hloc_build_map: error: " << error << "\n";
    return 1;
  }
  if (!quiet) std::fprintf(stderr, "\n");
  const double build_s = timer.ElapsedMs() / 1000.0;
  if (!WriteMap(out, map, &error)) {
    std::cerr << "air_hloc_build_map: error: " << error << "\n";
    return 1;
  }
  size_t observations = 0, keypoints = 0;
  for (const MapImage& im : map.images) {
    keypoints += im.features.size();
    for (int64_t id : im.point3d_ids) observations += id != kNoPoint3D;
  }
  std::printf(
      "map %s: %d images, %zu keypoints, %zu 3D points, %zu observations, "
      "%s depth, built in %.1f s\n",
      out.c_str(), map.NumImages(), keypoints, map.points3d.size(), observations,
      options.use_depth ? "with" : "without", build_s);
  return 0;
}
