// Deterministic synthetic scenes for tests and the demo: textured planes and boxes,
// ray-cast with exact poses and depth, written in the 7-Scenes layout.
//
// The scene is a room [0, room_x] x [0, room_y] x [0, room_z] (world z up, metres) with
// num_boxes boxes standing along the walls. Every surface has its own procedural texture
// (gradients, blobs, shapes, lines, text, noise patches), so SIFT finds many distinctive
// features and no two walls look alike. Mapping sequences are loops at about 1.5 m height
// looking outward at the walls with a sweeping yaw; query sequences follow a mapping loop
// 0.1-0.5 m off it with extra rotation, or, with query_path_offset_m, run wide of the
// mapping paths (below). A seed gives byte-identical output on a given build.
//
// Output (same conventions as ../shared/datasets):
//   intrinsics.txt      "w h f f (w-1)/2 (h-1)/2": pinhole, pixel centres at integers; the
//                       mapping frames' camera (and the queries' with the default options)
//   queries_with_intrinsics.txt  hloc query list of the test frames, "seq-XX/frame-NNNNNN.
//                       color.jpg MODEL w h params": the query camera (query_model), which
//                       air_hloc_localise --queries reads
//   TrainSplit.txt      sequence1 .. sequence<num_db_sequences>
//   TestSplit.txt       the query sequences that follow
//   queries.txt         "seq-XX/frame-NNNNNN condition distance": day, night or blur, and
//                       metres to the nearest mapping camera centre
//   seq-XX/frame-NNNNNN.color.jpg  JPEG quality 95
//   seq-XX/frame-NNNNNN.pose.txt   4x4 world_from_camera (camera x right, y down, z forward)
//   seq-XX/frame-NNNNNN.depth.png  mapping frames only: uint16 mm along the optical axis;
//                       at half resolution depth pixel (u, v) is image pixel (2u, 2v)
// Rendering a 640x480 frame takes about 0.1 s of CPU (2x2 supersampling, mip-mapped
// textures, one point light with box shadows).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "air_hloc/geometry/camera.h"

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
  // Room size (m): x and y in [4.5, 100], z in [2.2, 20].
  double room_x = 8.0;
  double room_y = 6.0;
  double room_z = 3.0;
  int num_boxes = 6;
  // Write half-resolution depth as the shared datasets do.
  bool half_resolution_depth = true;
  // Fraction of query frames made dark (night) or motion-blurred (blur), exactly rounded.
  double hard_query_fraction = 0.2;
  // Non-zero: a foreign place that shares the pictures of scene `seed` (same textures, each
  // wall showing its opposite's picture) with boxes, light and paths from this seed. Its
  // frames are out of the map built from scene `seed`, yet match it well: for trust tests.
  uint64_t foreign_layout_seed = 0;
  // Camera model of the query frames, as hloc query lists name it (PINHOLE, OPENCV,
  // FULL_OPENCV, OPENCV_FISHEYE, ...); the mapping frames stay pinhole, as with a map built
  // from another camera. query_distortion holds the model's parameters after the focal
  // length(s) and principal point (k1, k2, k3, k4 for OPENCV_FISHEYE). Queries are ray-cast
  // through the model pixel by pixel; pixels no ray reaches (outside a fisheye's image
  // circle) are black.
  std::string query_model = "PINHOLE";
  std::vector<double> query_distortion;
  double query_focal = 0;  // px; 0: focal
  // > 0: wide-baseline queries. Each query path runs this far (m) outside the outermost
  // mapping loop, along its normal, travels it the other way and looks ahead along its
  // travel (the mapping cameras look outward, sideways to theirs): places and approach
  // directions that the mapping run never took. The mapping loops shrink to leave the room.
  // 0: queries follow a mapping loop 0.1-0.5 m off it.
  double query_path_offset_m = 0;

  void Check() const;  // Throws std::invalid_argument.
};

// The query frames' camera (the mapping frames' is the pinhole of intrinsics.txt).
// Throws std::invalid_argument for a bad model, parameter count or camera.
Camera SceneQueryCamera(const SceneGeneratorOptions& options);

// Writes intrinsics.txt, queries_with_intrinsics.txt, TrainSplit.txt, TestSplit.txt, queries.txt
// and seq-XX frames into out_dir (created if missing; old frame-* files in the sequence folders
// written are removed so that a smaller scene does not inherit stale frames). False with *error for
// bad options or a write failure.
bool GenerateScene(const SceneGeneratorOptions& options, const std::string& out_dir,
                   std::string* error);

}  // namespace air_hloc
