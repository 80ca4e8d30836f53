// Reader for the Cambridge Landmarks layout (PoseNet's scenes: seqN/frameXXXXX.png,
// dataset_train.txt, dataset_test.txt and VisualSFM's reconstruction.nvm).
//
// The split files give the image lists only. Poses and focal lengths come from
// reconstruction.nvm, as hloc, DSAC* and reloc3r evaluate Cambridge: the split files'
// pose columns are derived from it, and reading the model directly leaves no convention to
// guess. NVM_V3 stores, per image, "<name> <focal> <qw qx qy qz> <cx cy cz> <radial> 0":
// the quaternion is the world-to-camera rotation R and (cx, cy, cz) the camera centre C in
// the world, so cam_from_world = (R, -R C), as COLMAP writes it.
#pragma once

#include <string>
#include <vector>

#include "air_hloc/dataset/seven_scenes.h"  // Split
#include "air_hloc/geometry/rigid3.h"
#include "air_hloc/map/posed_image.h"

namespace air_hloc {

// One camera of an NVM_V3 model.
struct NvmCamera {
  std::string name;  // as the NVM writes it, e.g. seq1/frame00001.jpg
  double focal = 0;  // pixels
  Rigid3d cam_from_world;
  double radial = 0;  // VisualSFM's radial term; not applied (see ReadCambridge)
};

// The cameras of the first model of an NVM_V3 text (the 3D points are not read). A
// "FixedK fx cx fy cy r" header sets *fixed_k (fx, cx, fy, cy) and *has_fixed_k; both may
// be null. Fails with the line number on a malformed line, a quaternion that is not unit
// (to 1e-3), a non-finite value or a focal length <= 0; NVM_V3_R9T and other variants are
// refused by name.
bool ParseNvmCameras(const std::string& text, std::vector<NvmCamera>* cameras,
                     std::vector<double>* fixed_k, std::string* error);

// Reads one split of a Cambridge Landmarks scene.
// - The split file lists "<name> x y z qw qx qy qz" after three header lines; only the
//   names are used (each line must still have 8 fields).
// - Each name is looked up in reconstruction.nvm by its stem: the dataset's images are
//   .png, the model's names .jpg. An image the model lacks has neither a pose nor a focal
//   length, so it is left out of either split; the count is in *skipped (when not null).
// - The camera: intrinsics.txt in the scene folder (7-Scenes' "w h fx fy cx cy") when
//   present; otherwise the model's focal length per image (or its FixedK calibration), the
//   principal point at the image centre ((w - 1) / 2, (h - 1) / 2), and the size of the first
//   listed image (the map builder and the localiser check every image against it). The NVM's radial
//   term is not applied: VisualSFM applies it to measured points, which no camera model here does;
//   supply intrinsics.txt for another.
bool ReadCambridge(const std::string& root, Split split, PosedImageSet* set, int* skipped,
                   std::string* error);

// True when root holds dataset_train.txt or dataset_test.txt.
bool IsCambridgeLayout(const std::string& root);

}  // namespace air_hloc
