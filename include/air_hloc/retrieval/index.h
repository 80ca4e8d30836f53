// Exhaustive cosine-similarity search over the map's global descriptors.
#pragma once

#include <vector>

#include "air_hloc/features/local_features.h"

namespace air_hloc {

struct RetrievalHit {
  int image_idx;
  float similarity;
};

// database: N x D unit rows; query: D unit. Returns all N hits sorted by similarity
// (descending, ties broken by index) -- AIR needs the full ranking for S and k*.
// Throws std::invalid_argument if the dimensions differ (a map/model mismatch).
std::vector<RetrievalHit> RetrieveAll(const DescriptorMatrix& database,
                                      const Eigen::VectorXf& query);

// The hits' similarities, in their order (AIR's DecideK reads them).
std::vector<float> Similarities(const std::vector<RetrievalHit>& hits);

}  // namespace air_hloc
