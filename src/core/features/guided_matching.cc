#include "air_hloc/features/guided_matching.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "air_hloc/features/matcher.h"

namespace air_hloc {

void GuidedMatchingOptions::Check() const {
  if (!(radius_px > 0 && std::isfinite(radius_px)))
    throw std::invalid_argument("GuidedMatchingOptions: radius_px must be finite and > 0");
  if (!(ratio > 0 && ratio <= 1))
    throw std::invalid_argument("GuidedMatchingOptions: ratio must be in (0, 1]");
  if (!(min_similarity >= -1 && min_similarity <= 1))
    throw std::invalid_argument("GuidedMatchingOptions: min_similarity must be in [-1, 1]");
}

GuidedMatcher::GuidedMatcher(const GuidedMatchingOptions& options, const LocalFeatures& query,
                             const Camera& camera, const Rigid3d& cam_from_world)
    : options_(options), query_(query), camera_(camera), cam_from_world_(cam_from_world) {
  options_.Check();
  const double w = camera.width, h = camera.height;
  cell_ = std::max(options_.radius_px, std::sqrt(w * h / kMaxCells));
  width_ = static_cast<int>(std::ceil(w / cell_)) + 1;
  height_ = static_cast<int>(std::ceil(h / cell_)) + 1;
  start_.assign(static_cast<size_t>(width_) * height_ + 1, 0);
  order_.resize(query.size());
  std::vector<int> cell_idx(query.size(), -1);
  for (int i = 0; i < query.size(); ++i) {
    int cx, cy;
    if (CellOf(query.keypoints(i, 0), query.keypoints(i, 1), &cx, &cy)) {
      cell_idx[i] = cy * width_ + cx;
      ++start_[cell_idx[i] + 1];
    }
  }
  for (size_t c = 1; c < start_.size(); ++c) start_[c] += start_[c - 1];
  std::vector<int> fill(start_.begin(), start_.end() - 1);
  for (int i = 0; i < query.size(); ++i) {
    if (cell_idx[i] >= 0) order_[fill[cell_idx[i]]++] = i;
  }
}

bool GuidedMatcher::CellOf(double x, double y, int* cx, int* cy) const {
  const double fx = std::floor(x / cell_), fy = std::floor(y / cell_);
  if (!(fx >= 0 && fx < width_ && fy >= 0 && fy < height_)) return false;
  *cx = static_cast<int>(fx);
  *cy = static_cast<int>(fy);
  return true;
}

int GuidedMatcher::Match(const Eigen::Vector3d& point_world, const DescriptorMatrix& descriptors,
                         int row) const {
  const Eigen::Vector3d pc = cam_from_world_ * point_world;
  if (pc.z() <= 0) return -1;
  const Eigen::Vector2d uv = camera_.NormalizedToImage(pc.hnormalized());
  int cx, cy;
  if (!CellOf(uv.x(), uv.y(), &cx, &cy)) return -1;
  const double r2 = options_.radius_px * options_.radius_px;
  int best = -1;
  float best_sim = -2, second_sim = -2;
  for (int y = std::max(0, cy - 1); y <= std::min(height_ - 1, cy + 1); ++y) {
    for (int x = std::max(0, cx - 1); x <= std::min(width_ - 1, cx + 1); ++x) {
      const int c = y * width_ + x;
      for (int t = start_[c]; t < start_[c + 1]; ++t) {
        const int q = order_[t];
        const double dx = query_.keypoints(q, 0) - uv.x(), dy = query_.keypoints(q, 1) - uv.y();
        if (dx * dx + dy * dy > r2) continue;
        const float sim = query_.descriptors.row(q).dot(descriptors.row(row));
        if (sim > best_sim) {
          second_sim = best_sim;
          best_sim = sim;
          best = q;
        } else if (sim > second_sim) {
          second_sim = sim;
        }
      }
    }
  }
  if (best < 0 || best_sim < options_.min_similarity) return -1;
  const float ratio2 = static_cast<float>(options_.ratio * options_.ratio);
  if (second_sim > -2 &&
      !PassesRatioTest(UnitSquaredDistance(best_sim), UnitSquaredDistance(second_sim), ratio2)) {
    return -1;
  }
  return best;
}

}  // namespace air_hloc
