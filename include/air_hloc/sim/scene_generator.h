// Deterministic synthetic scenes for tests and the demo: textured planes and boxes,
// ray-cast with exact poses and depth, written in the 7-Scenes layout.
#pragma once

#include <cstdint>
#include <string>

namespace air_hloc {

struct SceneGeneratorOptions {
  uint64_t seed = 1;
  int width = 640;
  int height = 480;
  double focal = 525.0;
  int num_db_sequences = 2;
  int db_frames_per_sequence = 40;
  int num_query_sequences = 1;
  int query_frames_per_sequence = 20;
  // Room size (m).
  double room_x = 8.0;
  double room_y = 6.0;
  double room_z = 3.0;
  int num_boxes = 6;
  // Write half-resolution depth as the shared datasets do.
  bool half_resolution_depth = true;
  // Fraction of query frames made dark or blurred (harder queries).
  double hard_query_fraction = 0.2;

  void Check() const;
};

// Writes intrinsics.txt, TrainSplit.txt, TestSplit.txt, queries.txt and seq-XX frames.
bool GenerateScene(const SceneGeneratorOptions& options, const std::string& out_dir,
                   std::string* error);

}  // namespace air_hloc
