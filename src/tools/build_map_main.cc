// air_hloc_build_map: posed mapping images (7-Scenes or Cambridge layout) -> one binary map file.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <vector>

#include "air_hloc/dataset/dataset.h"
#include "air_hloc/map/builder.h"
#include "air_hloc/map/map_file.h"
#include "air_hloc/util/file_util.h"
#include "air_hloc/util/timer.h"
#include "feature_flags.h"

namespace {

constexpr char kTool[] = "air_hloc_build_map: error: ";

struct BuildArgs {
  std::string dataset, out, precision = "float16", local_config, global_config;
  std::string local_kind = "dense", local_name;
  air_hloc::MapBuilderOptions options;
  bool no_depth = false, quiet = false;
  int max_images = 0;
};

void AddOnnxFlags(CLI::App* app, BuildArgs* a) {
  air_hloc::MapBuilderOptions& o = a->options;
  o.global_onnx.name = "onnx";
  app->add_option("--local-onnx", o.local_onnx.model,
                  "ONNX model for the local features instead of SIFT (see --local-onnx-kind)");
  app->add_option("--local-onnx-config", a->local_config,
                  "its configuration file (key=value lines, docs/onnx.md)");
  app->add_option("--local-onnx-kind", a->local_kind,
                  "what the local model outputs: dense (score and descriptor maps, SuperPoint) "
                  "or sparse (keypoints, scores, descriptors: XFeat, ALIKED)")
      ->check(CLI::IsMember({"dense", "sparse"}))
      ->capture_default_str();
  app->add_option("--local-name", a->local_name,
                  "name of the ONNX local features (default: onnx_dense or onnx_sparse)");
  app->add_option("--global-onnx", o.global_onnx.model,
                  "ONNX model for the global descriptor instead of VLAD");
  app->add_option("--global-onnx-config", a->global_config, "its configuration file");
  app->add_option("--global-name", o.global_onnx.name,
                  "name of the ONNX global descriptor (netvlad, eigenplaces: the --preset it "
                  "matches)")
      ->capture_default_str();
  app->add_option("--dnn-engine", o.dnn.engine,
                  "ONNX engine: opencv (cv::dnn), onnxruntime (builds with ONNX Runtime only)")
      ->capture_default_str();
  app->add_option("--dnn-backend", o.dnn.backend, "cv::dnn backend: opencv, cuda")
      ->capture_default_str();
  app->add_option("--dnn-target", o.dnn.target, "cv::dnn target: cpu, cuda, cuda_fp16")
      ->capture_default_str();
}

// -1: go on; otherwise the exit code.
int ParseArgs(int argc, char** argv, BuildArgs* a) {
  using namespace air_hloc;
  CLI::App app{"Build an AIR-HLoc map from posed mapping images (the TrainSplit sequences)."};
  MapBuilderOptions& o = a->options;
  app.add_option("--dataset", a->dataset,
                 "dataset root, 7-Scenes or Cambridge Landmarks layout (docs/evaluation.md)")
      ->required();
  app.add_option("--out", a->out, "map file to write")->required();
  app.add_flag("--no-depth", a->no_depth, "triangulate 3D points instead of lifting depth");
  AddFeatureFlags(&app, &o.sift, &o.vlad, &a->precision, &o.num_threads);
  app.add_option("--vlad-pca", o.vlad.pca_dim, "PCA-whitened VLAD dimension (0: none)")
      ->capture_default_str();
  app.add_option("--pairs-per-image", o.pairs_per_image, "covisible pairs per image")
      ->capture_default_str();
  app.add_option("--max-images", a->max_images,
                 "map only this many mapping images, evenly spaced over the TrainSplit "
                 "sequences in order (0: all), e.g. for maps of several sizes")
      ->capture_default_str();
  AddOnnxFlags(&app, a);
  app.add_flag("--quiet", a->quiet, "no progress output");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  o.use_depth = !a->no_depth;
  o.local_onnx_kind = "onnx_" + a->local_kind;
  o.local_onnx.name = a->local_name.empty() ? o.local_onnx_kind : a->local_name;
  if (!ApplyPrecisionFlag(kTool, a->precision, &o.sift)) return 2;
  if (a->max_images < 0) {
    std::cerr << kTool << "--max-images must be >= 0 (0: all)\n";
    return 2;
  }
  try {
    o.Check();
  } catch (const std::invalid_argument& e) {
    std::cerr << kTool << e.what() << "\n";
    return 2;
  }
  return -1;
}

// The ONNX configuration files and the mapping images; 0 or the exit code.
int ReadInputs(BuildArgs* a, air_hloc::PosedImageSet* images) {
  using namespace air_hloc;
  std::string error;
  for (auto [path, text] : {std::pair<const std::string*, std::string*>{
                                &a->local_config, &a->options.local_onnx.config},
                            {&a->global_config, &a->options.global_onnx.config}}) {
    if (!path->empty() && !ReadFileToString(*path, text, &error)) {
      std::cerr << kTool << error << "\n";
      return 1;
    }
  }
  int skipped = 0;
  if (!ReadDataset(a->dataset, Split::kTrain, images, &error, &skipped)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }
  if (skipped > 0) {
    std::cerr << "air_hloc_build_map: left out " << skipped
              << " mapping images that the dataset's model has no pose for\n";
  }
  const size_t total = images->images.size();
  const size_t wanted = static_cast<size_t>(a->max_images);
  if (a->max_images > 0 && wanted < total) {
    // Evenly spaced, so that a smaller map still covers the whole scene.
    std::vector<PosedImage> subset;
    for (size_t i = 0; i < wanted; ++i) subset.push_back(images->images[i * total / wanted]);
    images->images = std::move(subset);
  }
  return 0;
}

void PrintSummary(const BuildArgs& a, const air_hloc::Map& map, double build_s) {
  using namespace air_hloc;
  size_t observations = 0, keypoints = 0;
  for (const MapImage& im : map.images) {
    keypoints += im.features.size();
    for (int64_t id : im.point3d_ids) observations += id != kNoPoint3D;
  }
  std::printf(
      "map %s: %d images, %zu keypoints, %zu 3D points, %zu observations, "
      "%s depth, built in %.1f s\n",
      a.out.c_str(), map.NumImages(), keypoints, map.points3d.size(), observations,
      a.options.use_depth ? "with" : "without", build_s);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace air_hloc;
  BuildArgs args;
  if (const int rc = ParseArgs(argc, argv, &args); rc >= 0) return rc;
  PosedImageSet images;
  if (const int rc = ReadInputs(&args, &images)) return rc;
  Timer timer;
  std::string last_stage, error;
  auto progress = [&](int done, int total, const std::string& stage) {
    if (args.quiet) return;
    if (stage != last_stage && !last_stage.empty()) std::fprintf(stderr, "\n");
    last_stage = stage;
    std::fprintf(stderr, "\r[%7.1f s] %-9s %d/%d", timer.ElapsedMs() / 1000.0, stage.c_str(), done,
                 total);
    std::fflush(stderr);
  };
  Map map;
  if (!BuildMap(args.options, images, &map, &error, progress)) {
    std::cerr << "\n" << kTool << error << "\n";
    return 1;
  }
  if (!args.quiet) std::fprintf(stderr, "\n");
  const double build_s = timer.ElapsedMs() / 1000.0;
  if (!WriteMap(args.out, map, &error)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }
  PrintSummary(args, map, build_s);
  return 0;
}
