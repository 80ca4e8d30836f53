// Per-image time of the local-feature and global-descriptor backends, side by side on the
// same images: the built-in SIFT and VLAD (the map's options and codebook) against ONNX
// models (dense, optionally sparse, and global) through cv::dnn. Prints a markdown table
// (docs/benchmarks.md).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <opencv2/imgcodecs.hpp>

#include "air_hloc/dataset/seven_scenes.h"
#include "air_hloc/features/backend.h"
#include "air_hloc/features/onnx_sparse.h"
#include "air_hloc/map/map_file.h"
#include "air_hloc/util/file_util.h"
#include "air_hloc/util/timer.h"

namespace air_hloc {
namespace {

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

}  // namespace
}  // namespace air_hloc

int main(int argc, char** argv) {
  using namespace air_hloc;
  CLI::App app{"Time SIFT/VLAD against ONNX backends per image."};
  std::string dataset, map_path, local_model, local_config, global_model, global_config;
  std::string sparse_model, sparse_config, sparse_text;
  int max_images = 50;
  DnnOptions dnn;
  app.add_option("--dataset", dataset, "7-Scenes layout; its TestSplit images are used")
      ->required();
  app.add_option("--map", map_path, "a SIFT/VLAD map (its SIFT options and codebook)")->required();
  app.add_option("--local-onnx", local_model, "dense ONNX model")->required();
  app.add_option("--local-config", local_config, "its configuration file")->required();
  app.add_option("--sparse-onnx", sparse_model, "sparse ONNX model (optional)");
  app.add_option("--sparse-config", sparse_config, "its configuration file");
  app.add_option("--global-onnx", global_model, "global ONNX model")->required();
  app.add_option("--global-config", global_config, "its configuration file")->required();
  app.add_option("--images", max_images, "images timed")->capture_default_str();
  app.add_option("--dnn-engine", dnn.engine)->capture_default_str();
  app.add_option("--dnn-backend", dnn.backend)->capture_default_str();
  app.add_option("--dnn-target", dnn.target)->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  std::string error, local_text, global_text;
  Map map;
  PosedImageSet set;
  OnnxConfig lc, gc, sc;
  std::unique_ptr<OnnxDenseExtractor> dense;
  std::unique_ptr<OnnxSparseExtractor> sparse;
  std::unique_ptr<OnnxGlobalDescriptor> global;
  if (!ReadMap(map_path, &map, &error) || !ReadSevenScenes(dataset, Split::kTest, &set, &error) ||
      !ReadFileToString(local_config, &local_text, &error) ||
      !ReadFileToString(global_config, &global_text, &error) ||
      !OnnxConfig::FromText(local_text, &lc, &error) ||
      !OnnxConfig::FromText(global_text, &gc, &error) ||
      !OnnxDenseExtractor::Create(local_model, lc, dnn, "dense", &dense, &error) ||
      !OnnxGlobalDescriptor::Create(global_model, gc, dnn, "global", &global, &error) ||
      (!sparse_model.empty() &&
       (!ReadFileToString(sparse_config, &sparse_text, &error) ||
        !OnnxConfig::FromText(sparse_text, &sc, &error) ||
        !OnnxSparseExtractor::Create(sparse_model, sc, dnn, "sparse", &sparse, &error)))) {
    std::cerr << "air_hloc_backend_bench: error: " << error << "\n";
    return 1;
  }
  std::unique_ptr<LocalFeatureExtractor> sift;
  std::unique_ptr<GlobalDescriptor> vlad;
  if (!MakeLocalExtractor(map, BackendOptions(), &sift, &error) ||
      !MakeGlobalDescriptor(map, BackendOptions(), &vlad, &error)) {
    std::cerr << "air_hloc_backend_bench: error: " << error << "\n";
    return 1;
  }
  std::vector<double> t_sift, t_vlad, t_dense, t_global, t_sparse;
  std::vector<double> n_sift, n_dense, n_sparse;
  const int n = std::min<int>(max_images, set.images.size());
  for (int i = 0; i < n; ++i) {
    const cv::Mat image = cv::imread(set.images[i].image_path);
    LocalFeatures fs, fd, fp;
    Eigen::VectorXf g;
    Timer t;
    if (!sift->Extract(image, &fs, &error)) return 1;
    t_sift.push_back(t.ElapsedMs());
    t.Restart();
    if (!vlad->Compute(image, fs, &g, &error)) return 1;
    t_vlad.push_back(t.ElapsedMs());
    t.Restart();
    if (!dense->Extract(image, &fd, &error)) return 1;
    t_dense.push_back(t.ElapsedMs());
    t.Restart();
    if (!global->Compute(image, fd, &g, &error)) return 1;
    t_global.push_back(t.ElapsedMs());
    if (sparse) {
      t.Restart();
      if (!sparse->Extract(image, &fp, &error)) return 1;
      t_sparse.push_back(t.ElapsedMs());
      n_sparse.push_back(fp.size());
    }
    n_sift.push_back(fs.size());
    n_dense.push_back(fd.size());
  }
  std::printf("%d images of %s (%dx%d), median per image\n\n", n, dataset.c_str(),
              set.cameras[0].width, set.cameras[0].height);
  std::printf("| backend | ms | keypoints / dim |\n|---|---|---|\n");
  std::printf("| SIFT (RootSIFT, map options) | %.1f | %.0f keypoints |\n", Median(t_sift),
              Median(n_sift));
  std::printf("| VLAD (map codebook) | %.1f | %d-D |\n", Median(t_vlad), vlad->Dim());
  std::printf("| ONNX dense (%dx%d input) | %.1f | %.0f keypoints, %d-D |\n", lc.input_width,
              lc.input_height, Median(t_dense), Median(n_dense), dense->DescriptorDim());
  if (sparse) {
    std::printf("| ONNX sparse (%dx%d input) | %.1f | %.0f keypoints, %d-D |\n", sc.input_width,
                sc.input_height, Median(t_sparse), Median(n_sparse), sparse->DescriptorDim());
  }
  std::printf("| ONNX global (%dx%d input) | %.1f | %d-D |\n", gc.input_width, gc.input_height,
              Median(t_global), global->Dim());
  return 0;
}
