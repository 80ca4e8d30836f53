#include "air_hloc/retrieval/index.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace air_hloc {

std::vector<RetrievalHit> RetrieveAll(const DescriptorMatrix& database,
                                      const Eigen::VectorXf& query) {
  std::vector<RetrievalHit> hits;
  if (database.rows() == 0) return hits;
  if (database.cols() != query.size()) {
    throw std::invalid_argument("RetrieveAll: query dimension " + std::to_string(query.size()) +
                                " != database dimension " + std::to_string(database.cols()));
  }
  const Eigen::VectorXf scores = database * query;  // one GEMV
  hits.resize(scores.size());
  for (Eigen::Index i = 0; i < scores.size(); ++i) {
    // NaN would break the sort's ordering; rank it last.
    const float s = std::isnan(scores[i]) ? -std::numeric_limits<float>::infinity() : scores[i];
    hits[i] = {int(i), s};
  }
  std::sort(hits.begin(), hits.end(), [](const RetrievalHit& a, const RetrievalHit& b) {
    return a.similarity != b.similarity ? a.similarity > b.similarity : a.image_idx < b.image_idx;
  });
  return hits;
}

std::vector<float> Similarities(const std::vector<RetrievalHit>& hits) {
  std::vector<float> sims(hits.size());
  for (size_t i = 0; i < hits.size(); ++i) sims[i] = hits[i].similarity;
  return sims;
}

}  // namespace air_hloc
