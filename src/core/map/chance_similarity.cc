#include "air_hloc/map/chance_similarity.h"

#include <algorithm>
#include <random>
#include <stdexcept>
#include <vector>

namespace air_hloc {

double ChanceSimilarity(const Map& map, double rate, int samples, int max_images) {
  if (!(rate > 0 && rate < 1))
    throw std::invalid_argument("ChanceSimilarity: rate must be in (0, 1)");
  if (samples <= 0 || max_images <= 0)
    throw std::invalid_argument("ChanceSimilarity: samples and max_images must be > 0");
  // Observations of 3D points, from images spread evenly over the map (mapping runs are
  // sequences, so neighbours see the same things).
  std::vector<Eigen::VectorXf> descriptors;
  std::vector<int64_t> ids;
  const int n = map.NumImages();
  const int step = std::max(1, n / max_images);
  DescriptorMatrix scratch;
  for (int image = 0; image < n; image += step) {
    const ImageFeatureView view = map.Features(image);
    const DescriptorMatrix& desc = map.Descriptors(image, &scratch);
    for (int j = 0; j < view.size; ++j) {
      if (view.point3d_ids[j] == kNoPoint3D) continue;
      descriptors.push_back(desc.row(j).transpose());
      ids.push_back(view.point3d_ids[j]);
    }
  }
  if (descriptors.size() < 2) return 1.0;
  std::mt19937 rng(4242);
  std::uniform_int_distribution<size_t> pick(0, descriptors.size() - 1);
  std::vector<float> similarity;
  similarity.reserve(samples);
  // Bounded, so that a map whose observations all share a few points cannot loop forever.
  for (int tries = 0; tries < 4 * samples && static_cast<int>(similarity.size()) < samples;
       ++tries) {
    const size_t a = pick(rng), b = pick(rng);
    if (ids[a] == ids[b]) continue;
    similarity.push_back(descriptors[a].dot(descriptors[b]));
  }
  if (similarity.empty()) return 1.0;
  const size_t k =
      std::min(similarity.size() - 1, static_cast<size_t>((1.0 - rate) * similarity.size()));
  std::nth_element(similarity.begin(), similarity.begin() + k, similarity.end());
  return similarity[k];
}

}  // namespace air_hloc
