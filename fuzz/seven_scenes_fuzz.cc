// The 7-Scenes pose and intrinsics readers and the Cambridge (VisualSFM NVM) camera parser
// on arbitrary text: parse or fail with a message; a parsed pose is a finite
// unit-quaternion rigid transform, a parsed camera has a positive size and focal lengths.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "air_hloc/dataset/cambridge.h"
#include "air_hloc/dataset/seven_scenes.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace air_hloc;
  static const std::string path = fuzz::ScratchPath("seven_scenes.txt");
  fuzz::WriteScratch(path, data, size);
  std::string error;
  Rigid3d world_from_cam;
  if (ReadPoseFile(path, &world_from_cam, &error)) {
    AIR_HLOC_FUZZ_CHECK(world_from_cam.rotation.coeffs().allFinite());
    AIR_HLOC_FUZZ_CHECK(std::abs(world_from_cam.rotation.norm() - 1) < 1e-6);
    AIR_HLOC_FUZZ_CHECK(world_from_cam.translation.allFinite());
  } else {
    AIR_HLOC_FUZZ_CHECK(!error.empty());
  }
  Camera camera;
  error.clear();
  if (ReadSevenScenesIntrinsics(path, &camera, &error)) {
    AIR_HLOC_FUZZ_CHECK(camera.width > 0 && camera.height > 0);
    AIR_HLOC_FUZZ_CHECK(camera.params.size() == 4 && camera.params[0] > 0 && camera.params[1] > 0);
    for (double p : camera.params) AIR_HLOC_FUZZ_CHECK(std::isfinite(p));
  } else {
    AIR_HLOC_FUZZ_CHECK(!error.empty());
  }
  const std::string token(reinterpret_cast<const char*>(data), size);
  std::vector<NvmCamera> nvm;
  error.clear();
  if (ParseNvmCameras(token, &nvm, nullptr, &error)) {
    for (const NvmCamera& c : nvm) {
      AIR_HLOC_FUZZ_CHECK(c.focal > 0 && std::isfinite(c.focal));
      AIR_HLOC_FUZZ_CHECK(std::abs(c.cam_from_world.rotation.norm() - 1) < 1e-6);
      AIR_HLOC_FUZZ_CHECK(c.cam_from_world.translation.allFinite());
    }
  } else {
    AIR_HLOC_FUZZ_CHECK(!error.empty());
  }
  int sequence = -1;
  if (ParseSequenceName(token, &sequence)) AIR_HLOC_FUZZ_CHECK(sequence >= 0);
  return 0;
}
