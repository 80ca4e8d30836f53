// air_hloc_generate_scene: writes a deterministic synthetic dataset in the 7-Scenes layout.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <string>

#include "air_hloc/sim/scene_generator.h"
#include "air_hloc/util/timer.h"

int main(int argc, char** argv) {
  air_hloc::SceneGeneratorOptions options;
  std::string out_dir;
  bool full_resolution_depth = !options.half_resolution_depth;

  CLI::App app{"Render a synthetic textured room in the 7-Scenes layout (deterministic per seed)"};
  app.add_option("--out", out_dir, "Output folder (created if missing)")->required();
  app.add_option("--seed", options.seed, "Random seed")->capture_default_str();
  app.add_option("--width", options.width, "Image width (px)")->capture_default_str();
  app.add_option("--height", options.height, "Image height (px)")->capture_default_str();
  app.add_option("--focal", options.focal, "Focal length (px)")->capture_default_str();
  app.add_option("--db-sequences", options.num_db_sequences, "Mapping sequences")
      ->capture_default_str();
  app.add_option("--db-frames-per-seq", options.db_frames_per_sequence,
                 "Frames per mapping sequence")
      ->capture_default_str();
  app.add_option("--query-sequences", options.num_query_sequences, "Query sequences")
      ->capture_default_str();
  app.add_option("--query-frames-per-seq", options.query_frames_per_sequence,
                 "Frames per query sequence")
      ->capture_default_str();
  app.add_option("--foreign-layout-seed", options.foreign_layout_seed,
                 "Non-zero: another place hung with the same pictures as --seed's scene (walls "
                 "swapped), laid out from this seed; 0: off")
      ->capture_default_str();
  app.add_option("--room-x", options.room_x, "Room length (m)")->capture_default_str();
  app.add_option("--room-y", options.room_y, "Room width (m)")->capture_default_str();
  app.add_option("--room-z", options.room_z, "Room height (m)")->capture_default_str();
  app.add_option("--boxes", options.num_boxes, "Textured boxes along the walls")
      ->capture_default_str();
  app.add_option("--hard-query-fraction", options.hard_query_fraction,
                 "Fraction of query frames made dark (night) or blurred")
      ->capture_default_str();
  app.add_option("--query-model", options.query_model,
                 "Camera model of the query frames (PINHOLE, OPENCV, FULL_OPENCV, "
                 "OPENCV_FISHEYE, ...); written to queries_with_intrinsics.txt")
      ->capture_default_str();
  app.add_option("--query-distortion", options.query_distortion,
                 "The query model's parameters after focal length(s) and principal point, "
                 "e.g. k1 k2 k3 k4 for OPENCV_FISHEYE");
  app.add_option("--query-focal", options.query_focal, "Query focal length (px); 0: --focal")
      ->capture_default_str();
  app.add_option("--query-path-offset", options.query_path_offset_m,
                 "> 0: wide-baseline queries this far (m) outside the mapping loops, travelling "
                 "the other way and looking ahead; 0: queries 0.1-0.5 m off a mapping loop")
      ->capture_default_str();
  app.add_flag("--full-res-depth", full_resolution_depth,
               "Write depth at full resolution instead of half");
  CLI11_PARSE(app, argc, argv);
  options.half_resolution_depth = !full_resolution_depth;

  try {
    options.Check();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
  air_hloc::Timer timer;
  std::string error;
  if (!air_hloc::GenerateScene(options, out_dir, &error)) {
    std::fprintf(stderr, "error: %s\n", error.c_str());
    return 1;
  }
  const int frames = options.num_db_sequences * options.db_frames_per_sequence +
                     options.num_query_sequences * options.query_frames_per_sequence;
  std::printf("wrote %d frames (%d mapping sequences, %d query sequences) to %s in %.1f s\n",
              frames, options.num_db_sequences, options.num_query_sequences, out_dir.c_str(),
              timer.ElapsedMs() / 1000.0);
  return 0;
}
