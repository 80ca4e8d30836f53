// One entry point for the dataset layouts the tools read: Cambridge Landmarks
// (dataset/cambridge.h) where the folder holds its split files, else 7-Scenes
// (dataset/seven_scenes.h).
#pragma once

#include <string>

#include "air_hloc/dataset/seven_scenes.h"
#include "air_hloc/map/posed_image.h"

namespace air_hloc {

// Reads one split. *skipped (when not null) counts the images a layout had to leave out
// (Cambridge images missing from its model); 0 for 7-Scenes.
bool ReadDataset(const std::string& root, Split split, PosedImageSet* set, std::string* error,
                 int* skipped = nullptr);

}  // namespace air_hloc
