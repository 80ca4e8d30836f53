// Shared by the tests that need a generated scene: makes it once per test binary.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "air_hloc/dataset/seven_scenes.h"
#include "air_hloc/map/builder.h"
#include "air_hloc/sim/scene_generator.h"

namespace air_hloc {
namespace testing {

// A fresh folder under /tmp, removed when the test process exits.
inline std::string MakeTempDir(const std::string& prefix) {
  std::string tmpl = "/tmp/" + prefix + "XXXXXX";
  char* dir = mkdtemp(&tmpl[0]);
  if (!dir) return std::string();
  static std::vector<std::string>* dirs = [] {
    auto* d = new std::vector<std::string>;
    std::atexit([] {
      std::error_code ec;
      for (const auto& path : *dirs) std::filesystem::remove_all(path, ec);
    });
    return d;
  }();
  dirs->push_back(dir);
  return std::string(dir);
}

// Small scene: two mapping sequences and one query sequence, deterministic.
inline SceneGeneratorOptions SmallSceneOptions(uint64_t seed = 7) {
  SceneGeneratorOptions options;
  options.seed = seed;
  options.num_db_sequences = 2;
  options.db_frames_per_sequence = 30;
  options.num_query_sequences = 1;
  options.query_frames_per_sequence = 20;
  options.hard_query_fraction = 0.0;
  return options;
}

// Generates (once per process) and returns the scene's root.
inline const std::string& SmallScene() {
  static const std::string root = [] {
    const std::string dir = MakeTempDir("air_hloc_scene_");
    std::string error;
    if (dir.empty() || !GenerateScene(SmallSceneOptions(), dir, &error)) {
      ADD_FAILURE() << "scene generation failed: " << error;
    }
    return dir;
  }();
  return root;
}

// The small scene's map (VLAD with 32 words) and its test queries, built once per process.
struct SceneMap {
  Map map;
  PosedImageSet queries;
};
inline const SceneMap& SmallSceneMap() {
  static const SceneMap* scene = [] {
    auto* s = new SceneMap;
    std::string error;
    PosedImageSet train;
    if (!ReadSevenScenes(SmallScene(), Split::kTrain, &train, &error) ||
        !ReadSevenScenes(SmallScene(), Split::kTest, &s->queries, &error)) {
      ADD_FAILURE() << error;
      return s;
    }
    MapBuilderOptions options;
    options.vlad.num_clusters = 32;
    if (!BuildMap(options, train, &s->map, &error)) ADD_FAILURE() << "map build failed: " << error;
    return s;
  }();
  return *scene;
}

}  // namespace testing
}  // namespace air_hloc
