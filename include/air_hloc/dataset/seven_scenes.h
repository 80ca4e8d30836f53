// Reader for the 7-Scenes layout (intrinsics.txt, TrainSplit/TestSplit, seq-XX/frame-*.{color.jpg,
// pose.txt,depth.png}), as used by ../shared/datasets and the project's scene generator.
#pragma once

#include <string>
#include <vector>

#include "air_hloc/geometry/camera.h"
#include "air_hloc/geometry/rigid3.h"
#include "air_hloc/map/posed_image.h"

namespace air_hloc {

enum class Split { kTrain, kTest };

// Used when a dataset has no intrinsics.txt (the 7-Scenes calibration).
Camera SevenScenesDefaultCamera();

// Reads one split. Depth is attached where the depth file exists. Fails with a message
// naming the file and line for missing or malformed files.
// - intrinsics.txt ("w h fx fy cx cy", '#' comments) is optional: real 7-Scenes has none,
//   so it defaults to SevenScenesDefaultCamera() (640x480, f = 585, centre (320, 240)).
// - Frames are seq-XX/frame-*.color.{jpg,png}, sorted by name. A training frame without
//   a pose file is an error; a test frame without one gets has_pose = false.
// - queries.txt ("name condition distance", name without ".color.jpg") is optional.
bool ReadSevenScenes(const std::string& root, Split split, PosedImageSet* set, std::string* error);

// Parses "sequence5", "sequence05", "seq-05", "5"; false for anything else.
bool ParseSequenceName(const std::string& token, int* sequence);

// Reads intrinsics.txt: one "width height fx fy cx cy" line (PINHOLE), '#' comments.
bool ReadSevenScenesIntrinsics(const std::string& path, Camera* camera, std::string* error);

// Reads a 4x4 world_from_camera text matrix.
bool ReadPoseFile(const std::string& path, Rigid3d* world_from_cam, std::string* error);

}  // namespace air_hloc
