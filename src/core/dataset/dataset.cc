#include "air_hloc/dataset/dataset.h"

#include "air_hloc/dataset/cambridge.h"

namespace air_hloc {

bool ReadDataset(const std::string& root, Split split, PosedImageSet* set, std::string* error,
                 int* skipped) {
  if (skipped) *skipped = 0;
  if (IsCambridgeLayout(root)) return ReadCambridge(root, split, set, skipped, error);
  return ReadSevenScenes(root, split, set, error);
}

}  // namespace air_hloc
