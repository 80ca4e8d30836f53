// Localises the small generated scene's queries against a map (fixed k = 10) and returns
// the recalls at DefaultRecallThresholds(), tightest first; shared by the tests that compare
// maps made in different ways.
#pragma once

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "air_hloc/eval/metrics.h"
#include "air_hloc/localiser.h"
#include "test_scene.h"

namespace air_hloc {
namespace testing {

// The same for any query set (e.g. the scene's queries read through another layout).
inline std::vector<double> QueryRecalls(const Map& map, const PosedImageSet& queries,
                                        const LocaliserOptions& base = LocaliserOptions()) {
  LocaliserOptions options = base;
  options.air.mode = RetrievalMode::kFixed;
  options.air.k = 10;
  Localiser localiser(map, options);
  std::vector<PoseResult> results;
  for (const PosedImage& q : queries.images) {
    LocaliseResult r;
    EXPECT_TRUE(localiser.Localise(cv::imread(q.image_path), queries.cameras[q.camera_id], &r))
        << r.message;
    if (r.localised()) results.push_back({q.name, r.pose.cam_from_world});
  }
  std::vector<PoseError> errors;
  std::string error;
  EXPECT_TRUE(ComputePoseErrors(results, queries, &errors, &error)) << error;
  return Summarise(errors, DefaultRecallThresholds()).recalls;
}

inline std::vector<double> SmallSceneRecalls(const Map& map,
                                             const LocaliserOptions& base = LocaliserOptions()) {
  return QueryRecalls(map, SmallSceneMap().queries, base);
}

}  // namespace testing
}  // namespace air_hloc
