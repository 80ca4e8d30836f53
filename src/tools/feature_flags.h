// The feature-extraction flags that air_hloc_build_map and air_hloc_import share (SIFT,
// VLAD, descriptor storage, worker threads), written once.
#pragma once

#include <CLI/CLI.hpp>
#include <iostream>
#include <string>

#include "air_hloc/features/sift.h"
#include "air_hloc/retrieval/vlad.h"

namespace air_hloc {

// *precision is the descriptor storage's name, for ApplyPrecisionFlag after parsing.
inline void AddFeatureFlags(CLI::App* app, SiftOptions* sift, VladOptions* vlad,
                            std::string* precision, int* num_threads) {
  app->add_option("--max-keypoints", sift->max_keypoints, "SIFT keypoint cap")
      ->capture_default_str();
  app->add_option("--max-image-size", sift->max_image_size, "SIFT: longest image side")
      ->capture_default_str();
  app->add_option("--precision", *precision, "descriptor storage: float32, float16, uint8")
      ->capture_default_str();
  app->add_option("--vlad-clusters", vlad->num_clusters, "VLAD codebook size")
      ->capture_default_str();
  app->add_option("--threads", *num_threads, "worker threads (0: all cores)")
      ->capture_default_str();
}

// False, with the message on stderr after tool_error, for an unknown --precision.
inline bool ApplyPrecisionFlag(const std::string& tool_error, const std::string& precision,
                               SiftOptions* sift) {
  if (DescriptorPrecisionFromName(precision, &sift->descriptor_precision)) return true;
  std::cerr << tool_error << "--precision '" << precision
            << "' is not one of float32, float16, uint8\n";
  return false;
}

}  // namespace air_hloc
