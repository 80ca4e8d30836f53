#include "air_hloc/localise/options.h"

#include <cmath>
#include <stdexcept>

namespace air_hloc {

void EarlyExitOptions::Check() const {
  if (min_inliers < 4) throw std::invalid_argument("EarlyExitOptions: min_inliers must be >= 4");
  if (!(min_next_inlier_ratio >= 0 && min_next_inlier_ratio <= 1))
    throw std::invalid_argument("EarlyExitOptions: min_next_inlier_ratio must be in [0, 1]");
  if (min_next_agreeing < 0)
    throw std::invalid_argument("EarlyExitOptions: min_next_agreeing must be >= 0");
  if (!(min_confidence >= 0 && min_confidence <= 1))
    throw std::invalid_argument("EarlyExitOptions: min_confidence must be in [0, 1]");
  if (batch_size < 1) throw std::invalid_argument("EarlyExitOptions: batch_size must be >= 1");
}

void CovisibilityOptions::Check() const {
  if (min_shared_points < 1)
    throw std::invalid_argument("CovisibilityOptions: min_shared_points must be >= 1");
}

void ReextractOptions::Check() const {
  if (max_keypoints < 1)
    throw std::invalid_argument("ReextractOptions: max_keypoints must be >= 1");
  if (!(contrast_scale > 0 && contrast_scale <= 1))
    throw std::invalid_argument("ReextractOptions: contrast_scale must be in (0, 1]");
}

void TrustOptions::Check() const {
  if (!(min_score <= 1)) throw std::invalid_argument("TrustOptions: min_score must be <= 1");
  if (!(plane_tolerance_m >= 0))
    throw std::invalid_argument("TrustOptions: plane_tolerance_m must be >= 0");
  if (!(verify_chance_rate > 0 && verify_chance_rate < 1))
    throw std::invalid_argument("TrustOptions: verify_chance_rate must be in (0, 1)");
  if (!(predict_max_angle_deg > 0 && predict_max_angle_deg <= 180))
    throw std::invalid_argument("TrustOptions: predict_max_angle_deg must be in (0, 180]");
  if (!(prior_support_max_mahalanobis2 > 0))
    throw std::invalid_argument("TrustOptions: prior_support_max_mahalanobis2 must be > 0");
  if (!(prior_support_max_sigma_m > 0))
    throw std::invalid_argument("TrustOptions: prior_support_max_sigma_m must be > 0");
  if (!(prior_support_max_sigma_deg > 0 && prior_support_max_sigma_deg <= 180))
    throw std::invalid_argument("TrustOptions: prior_support_max_sigma_deg must be in (0, 180]");
}

void PriorRetrievalOptions::Check() const {
  if (!(max_distance_m >= 0))
    throw std::invalid_argument("PriorRetrievalOptions: max_distance_m must be >= 0");
  if (!(max_angle_deg >= 0 && max_angle_deg <= 180))
    throw std::invalid_argument("PriorRetrievalOptions: max_angle_deg must be in [0, 180]");
}

void LocaliserOptions::Check() const {
  air.Check();
  trust.Check();
  prior.Check();
  matcher.Check();
  ransac.Check();
  refine.Check();
  early_exit.Check();
  guided.Check();
  confidence.Check();
  covisibility.Check();
  reextract.Check();
  if (escalation_depth < 1 || escalation_depth > 100)
    throw std::invalid_argument("LocaliserOptions: escalation_depth must be in [1, 100]");
  if (num_threads < 0) throw std::invalid_argument("LocaliserOptions: num_threads must be >= 0");
  backends.Check();
}

}  // namespace air_hloc
