#include "air_hloc/eval/trust_calibration.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <stdexcept>
#include <unordered_set>

#include "air_hloc/eval/localise_log.h"
#include "air_hloc/eval/metrics.h"
#include "air_hloc/util/file_util.h"

namespace air_hloc {
namespace {

constexpr int kF = TrustEvidence::kNumFeatures;
using FeatureVector = Eigen::Matrix<double, kF, 1>;

bool IsPositive(const TrustCalibrationOptions& o, const TrustSample& s) {
  return s.localised && s.kind != PseudoQueryKind::kComposite &&
         s.position_m <= o.positive_max_position_m && s.rotation_deg <= o.positive_max_rotation_deg;
}

bool IsNegative(const TrustCalibrationOptions& o, const TrustSample& s) {
  return s.localised &&
         (s.kind == PseudoQueryKind::kComposite || s.position_m >= o.negative_min_position_m ||
          s.rotation_deg >= o.negative_min_rotation_deg);
}

// *sample from the result of localising mapping image idx as a pseudo-query of kind.
void FillSample(const MapImage& image, PseudoQueryKind kind, const LocaliseResult& r,
                TrustSample* sample) {
  TrustSample s;
  s.name = image.name;
  s.kind = kind;
  s.localised = r.localised();
  if (r.localised()) {
    s.evidence = r.trust;
    s.position_m = PositionErrorMeters(image.cam_from_world, r.pose.cam_from_world);
    s.rotation_deg = RotationErrorDegrees(image.cam_from_world, r.pose.cam_from_world);
    s.covariance = r.pose.covariance;
    s.covariance_valid = r.pose.covariance_valid;
    s.error = PoseErrorVector(image.cam_from_world, r.pose.cam_from_world);
  }
  *sample = std::move(s);
}

// Localises the features of a pseudo-query made from mapping image idx and fills *sample
// against idx's stored pose.
bool ObserveFeatures(const Localiser& localiser, int idx, const LocalFeatures& features,
                     const Eigen::VectorXf& global, const std::vector<bool>& excluded,
                     PseudoQueryKind kind, TrustSample* sample, std::string* error) {
  const Map& map = localiser.map();
  const MapImage& image = map.images[idx];
  LocaliseOverrides overrides;
  overrides.excluded_images = excluded;
  LocaliseResult r;
  if (!localiser.LocaliseFeatures(features, global, map.cameras[image.camera_id], overrides, &r)) {
    *error = image.name + ": " + r.message;
    return false;
  }
  FillSample(image, kind, r, sample);
  return true;
}

}  // namespace

const char* PseudoQueryKindName(PseudoQueryKind kind) {
  switch (kind) {
    case PseudoQueryKind::kHeldOut:
      return "held_out";
    case PseudoQueryKind::kPlaceRemoved:
      return "place_removed";
    case PseudoQueryKind::kComposite:
      return "composite";
    case PseudoQueryKind::kCropped:
      return "cropped";
    case PseudoQueryKind::kDegraded:
      return "degraded";
    case PseudoQueryKind::kOtherView:
      return "other_view";
  }
  return "?";
}

namespace {

// Weighted, ridge-penalised logistic regression by Newton's method on standardised
// features (column 0 of x is the constant 1, unpenalised).
Eigen::VectorXd FitLogistic(const Eigen::MatrixXd& x, const Eigen::VectorXd& y,
                            const Eigen::VectorXd& weight, double ridge) {
  const int d = static_cast<int>(x.cols());
  Eigen::VectorXd beta = Eigen::VectorXd::Zero(d);
  Eigen::MatrixXd penalty = ridge * Eigen::MatrixXd::Identity(d, d);
  penalty(0, 0) = 0;
  for (int it = 0; it < 100; ++it) {
    Eigen::VectorXd prob(x.rows());
    for (int i = 0; i < prob.size(); ++i) prob(i) = 1.0 / (1.0 + std::exp(-x.row(i).dot(beta)));
    const Eigen::VectorXd g = x.transpose() * (weight.cwiseProduct(prob - y)) + penalty * beta;
    const Eigen::VectorXd h_diag = weight.array() * prob.array() * (1.0 - prob.array());
    const Eigen::MatrixXd h =
        x.transpose() * h_diag.asDiagonal() * x + penalty + 1e-9 * Eigen::MatrixXd::Identity(d, d);
    const Eigen::VectorXd step = h.ldlt().solve(g);
    beta -= step;
    if (step.norm() < 1e-10) break;
  }
  return beta;
}

// Fraction of samples inside their chi2(6) 95 % ellipsoid, each covariance made by f.
template <typename F>
double Coverage(const std::vector<const TrustSample*>& samples, const F& f) {
  if (samples.empty()) return 0;
  int inside = 0;
  for (const TrustSample* s : samples)
    inside += Nees(s->error, f(s->covariance)) <= kChi2Dof6Quantile95;
  return static_cast<double>(inside) / samples.size();
}

// Just above the negatives that may not pass (all but max_false_accept of them), halfway
// in log-odds to the next positive above, so that the rule does not sit on a sample.
double ThresholdAbove(std::vector<double> negatives, const std::vector<double>& positives,
                      double max_false_accept) {
  std::sort(negatives.begin(), negatives.end(), std::greater<double>());
  const size_t may_pass = static_cast<size_t>(std::floor(max_false_accept * negatives.size()));
  const double above = may_pass < negatives.size() ? negatives[may_pass] : 0.0;
  double next_positive = 1.0;
  for (double p : positives)
    if (p > above) next_positive = std::min(next_positive, p);
  auto logit = [](double p) {
    p = std::min(std::max(p, 1e-12), 1 - 1e-12);
    return std::log(p / (1 - p));
  };
  const double mid = 0.5 * (logit(above) + logit(next_positive));
  return 1.0 / (1.0 + std::exp(-mid));
}

// The highest threshold that rejects at most max_reject of the positives.
double PositiveBudgetScore(std::vector<double> positives, double max_reject) {
  if (positives.empty()) return 1.0;
  std::sort(positives.begin(), positives.end());
  const size_t may_fail = static_cast<size_t>(std::floor(max_reject * positives.size()));
  return positives[std::min(may_fail, positives.size() - 1)];
}

}  // namespace

void TrustCalibrationOptions::Check() const {
  if (!(positive_max_position_m > 0 && positive_max_rotation_deg > 0))
    throw std::invalid_argument("TrustCalibrationOptions: positive bounds must be > 0");
  if (!(negative_min_position_m >= positive_max_position_m &&
        negative_min_rotation_deg >= positive_max_rotation_deg))
    throw std::invalid_argument(
        "TrustCalibrationOptions: negative bounds must not be below the positive ones");
  if (!(ridge >= 0)) throw std::invalid_argument("TrustCalibrationOptions: ridge must be >= 0");
  if (!(max_false_accept >= 0 && max_false_accept < 1))
    throw std::invalid_argument("TrustCalibrationOptions: max_false_accept must be in [0, 1)");
  if (!(floor_score >= 0 && floor_score < 1))
    throw std::invalid_argument("TrustCalibrationOptions: floor_score must be in [0, 1)");
  if (min_positives < 1 || min_negatives < 1 || min_covariance_samples < 1)
    throw std::invalid_argument("TrustCalibrationOptions: minimum counts must be >= 1");
  if (!(coverage > 0 && coverage < 1))
    throw std::invalid_argument("TrustCalibrationOptions: coverage must be in (0, 1)");
  if (!(max_positive_reject >= 0 && max_positive_reject < 1))
    throw std::invalid_argument("TrustCalibrationOptions: max_positive_reject must be in [0, 1)");
  if (!(max_view_reject >= 0 && max_view_reject < 1))
    throw std::invalid_argument("TrustCalibrationOptions: max_view_reject must be in [0, 1)");
  if (!(composite_min_area > 0 && composite_min_area <= composite_max_area &&
        composite_max_area < 1))
    throw std::invalid_argument(
        "TrustCalibrationOptions: composite areas must satisfy 0 < min <= max < 1");
  if (!(crop_min_area > 0 && crop_min_area <= crop_max_area && crop_max_area < 1))
    throw std::invalid_argument(
        "TrustCalibrationOptions: crop areas must satisfy 0 < min <= max < 1");
  if (!(other_view_radius_m > 0 && std::isfinite(other_view_radius_m)))
    throw std::invalid_argument("TrustCalibrationOptions: other_view_radius_m must be > 0");
  if (!(other_view_max_angle_deg > 0 && other_view_max_angle_deg <= 180))
    throw std::invalid_argument(
        "TrustCalibrationOptions: other_view_max_angle_deg must be in (0, 180]");
  degradation.Check();
}

std::vector<bool> ImagesSeeingPlace(const Map& map, int idx, double min_fraction) {
  std::vector<bool> seeing(map.NumImages(), false);
  if (idx < 0 || idx >= map.NumImages()) return seeing;
  seeing[idx] = true;
  std::unordered_set<int64_t> ids;
  const ImageFeatureView own = map.Features(idx);
  for (int j = 0; j < own.size; ++j)
    if (own.point3d_ids[j] != kNoPoint3D) ids.insert(own.point3d_ids[j]);
  // Every 3D point seen by another image than its own track would not tell: project them
  // all. A sample bounds the cost (images x points).
  std::vector<Eigen::Vector3d> points;
  const size_t step = std::max<size_t>(1, ids.size() / 300);
  size_t n = 0;
  for (int64_t id : ids)
    if (n++ % step == 0) points.push_back(map.points3d[id].xyz);
  if (points.empty()) return seeing;
  for (int i = 0; i < map.NumImages(); ++i) {
    const MapImage& image = map.images[i];
    const Camera& camera = map.cameras[image.camera_id];
    int inside = 0;
    bool shares = false;
    const ImageFeatureView view = map.Features(i);
    for (int j = 0; j < view.size && !shares; ++j)
      shares = view.point3d_ids[j] != kNoPoint3D && ids.count(view.point3d_ids[j]) > 0;
    for (const Eigen::Vector3d& p : points) {
      const Eigen::Vector3d pc = image.cam_from_world * p;
      if (pc.z() <= 0) continue;
      const Eigen::Vector2d uv = camera.NormalizedToImage(pc.hnormalized());
      inside += uv.x() >= 0 && uv.y() >= 0 && uv.x() < camera.width && uv.y() < camera.height;
    }
    seeing[i] = seeing[i] || shares || inside >= min_fraction * points.size();
  }
  return seeing;
}

std::vector<bool> ImagesSharingViewpoint(const Map& map, int idx, double radius_m,
                                         double max_angle_deg) {
  std::vector<bool> sharing(map.NumImages(), false);
  if (idx < 0 || idx >= map.NumImages()) return sharing;
  for (int i = 0; i < map.NumImages(); ++i) {
    sharing[i] =
        i == idx || SharesViewpoint(map.images[i].cam_from_world, map.images[idx].cam_from_world,
                                    radius_m, max_angle_deg);
  }
  return sharing;
}

bool ObserveTrustSample(const Localiser& localiser, int idx, const std::vector<bool>& excluded,
                        PseudoQueryKind kind, TrustSample* sample, std::string* error) {
  const Map& map = localiser.map();
  if (idx < 0 || idx >= map.NumImages()) {
    *error = "pseudo-query index " + std::to_string(idx) + " is out of range";
    return false;
  }
  LocalFeatures features;
  map.CopyFeatures(idx, &features);
  const Eigen::VectorXf global = map.global_descriptors.row(idx).transpose();
  return ObserveFeatures(localiser, idx, features, global, excluded, kind, sample, error);
}

bool ObserveImageSample(const Localiser& localiser, int idx, const cv::Mat& image,
                        const std::vector<bool>& excluded, PseudoQueryKind kind,
                        TrustSample* sample, std::string* error) {
  const Map& map = localiser.map();
  if (idx < 0 || idx >= map.NumImages()) {
    *error = "pseudo-query index " + std::to_string(idx) + " is out of range";
    return false;
  }
  const MapImage& mapped = map.images[idx];
  if (image.empty()) {
    *error = mapped.name + ": empty image";
    return false;
  }
  LocaliseOverrides overrides;
  overrides.excluded_images = excluded;
  LocaliseResult r;
  if (!localiser.Localise(image, map.cameras[mapped.camera_id], overrides, &r)) {
    *error = mapped.name + ": " + r.message;
    return false;
  }
  FillSample(mapped, kind, r, sample);
  return true;
}

LocalFeatures MakeCompositeFeatures(const Map& map, int idx, int foreign_idx, double area_fraction,
                                    uint64_t seed) {
  const Camera& camera = map.cameras[map.images[idx].camera_id];
  std::mt19937_64 rng(seed);
  const double aspect = std::uniform_real_distribution<double>(0.6, 1.6)(rng);
  const double area = area_fraction * camera.width * camera.height;
  const double w = std::min<double>(camera.width, std::sqrt(area * aspect));
  const double h = std::min<double>(camera.height, area / w);
  const double x0 = std::uniform_real_distribution<double>(0, camera.width - w)(rng);
  const double y0 = std::uniform_real_distribution<double>(0, camera.height - h)(rng);
  auto inside = [&](const Eigen::Vector2f& p) {
    return p.x() >= x0 && p.x() < x0 + w && p.y() >= y0 && p.y() < y0 + h;
  };
  LocalFeatures piece, foreign, out;
  map.CopyFeatures(idx, &piece);
  if (foreign_idx >= 0) map.CopyFeatures(foreign_idx, &foreign);
  std::vector<std::pair<const LocalFeatures*, int>> keep;
  for (int i = 0; i < piece.size(); ++i)
    if (inside(piece.keypoints.row(i).transpose())) keep.push_back({&piece, i});
  for (int i = 0; i < foreign.size(); ++i) {
    const Eigen::Vector2f p = foreign.keypoints.row(i).transpose();
    if (!inside(p) && p.x() >= 0 && p.y() >= 0 && p.x() < camera.width && p.y() < camera.height)
      keep.push_back({&foreign, i});
  }
  const int n = static_cast<int>(keep.size());
  out.keypoints.resize(n, 2);
  out.scales.resize(n);
  out.descriptors.resize(n, piece.descriptors.cols());
  for (int k = 0; k < n; ++k) {
    out.keypoints.row(k) = keep[k].first->keypoints.row(keep[k].second);
    out.scales(k) = keep[k].first->scales(keep[k].second);
    out.descriptors.row(k) = keep[k].first->descriptors.row(keep[k].second);
  }
  return out;
}

bool ObserveCompositeSample(const Localiser& localiser, int idx, int foreign_idx,
                            double area_fraction, uint64_t seed, const std::vector<bool>& excluded,
                            TrustSample* sample, std::string* error) {
  const Map& map = localiser.map();
  if (idx < 0 || idx >= map.NumImages() || foreign_idx >= map.NumImages()) {
    *error = "composite pseudo-query indices " + std::to_string(idx) + ", " +
             std::to_string(foreign_idx) + " out of range";
    return false;
  }
  const LocalFeatures features = MakeCompositeFeatures(map, idx, foreign_idx, area_fraction, seed);
  Eigen::VectorXf global;
  if (!localiser.DescribeFeatures(features, &global, error)) return false;
  return ObserveFeatures(localiser, idx, features, global, excluded,
                         foreign_idx < 0 ? PseudoQueryKind::kCropped : PseudoQueryKind::kComposite,
                         sample, error);
}

bool FitTrustModel(const TrustCalibrationOptions& options, const std::vector<TrustSample>& samples,
                   TrustModel* model, TrustCalibrationReport* report, std::string* error) {
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    *error = e.what();
    return false;
  }
  std::vector<const TrustSample*> pos, neg;
  report->left_out = 0;
  std::vector<double> views;
  for (const TrustSample& s : samples) {
    if (IsPositive(options, s)) views.push_back(s.evidence.verified_view);
    if (s.kind == PseudoQueryKind::kDegraded && !options.degraded_positives) continue;
    if (IsPositive(options, s)) {
      pos.push_back(&s);
    } else if (IsNegative(options, s)) {
      neg.push_back(&s);
    } else if (s.localised) {
      ++report->left_out;
    }
  }
  report->positives = static_cast<int>(pos.size());
  report->negatives = static_cast<int>(neg.size());
  // The covariance fields are FitCovarianceCalibration's; kept as they are.
  TrustModel fitted = *model;
  fitted.mean.setZero();
  fitted.scale.setOnes();
  fitted.weights.setZero();
  fitted.bias = 0;
  fitted.min_verified_view = 0;
  if (report->positives < options.min_positives || report->negatives < options.min_negatives) {
    char buf[200];
    std::snprintf(buf, sizeof(buf),
                  "too few samples for an in-map score (%d positives, %d negatives; need %d and "
                  "%d): poses are judged by the confidence rule alone",
                  report->positives, report->negatives, options.min_positives,
                  options.min_negatives);
    report->reason = buf;
    // A constant score that everything passes.
    fitted.min_score = 0;
    *model = fitted;
    return true;
  }

  // Standardise, then fit.
  const int n = static_cast<int>(pos.size() + neg.size());
  Eigen::MatrixXd raw(n, kF);
  Eigen::VectorXd y(n), w(n);
  for (int i = 0; i < n; ++i) {
    const bool positive = i < static_cast<int>(pos.size());
    const TrustSample* s = positive ? pos[i] : neg[i - pos.size()];
    raw.row(i) = s->evidence.Features().transpose();
    y(i) = positive ? 1 : 0;
    w(i) = positive ? 1.0 / pos.size() : 1.0 / neg.size();
  }
  fitted.mean = raw.colwise().mean().transpose();
  for (int j = 0; j < kF; ++j) {
    const double sd = std::sqrt((raw.col(j).array() - fitted.mean(j)).square().mean());
    fitted.scale(j) = sd > 1e-9 ? sd : 1.0;
  }
  Eigen::MatrixXd x(n, kF + 1);
  x.col(0).setOnes();
  for (int j = 0; j < kF; ++j)
    x.col(j + 1) = (raw.col(j).array() - fitted.mean(j)) / fitted.scale(j);
  const Eigen::VectorXd beta = FitLogistic(x, y, w, options.ridge);
  fitted.bias = beta(0);
  fitted.weights = beta.tail(kF);
  fitted.valid = true;

  // The threshold: above every error-defined negative (or all but max_false_accept of
  // them), and above the composites as far as the positives' budget allows.
  report->positive_scores.clear();
  report->negative_scores.clear();
  std::vector<double> wrong, composite;
  for (const TrustSample* s : pos) report->positive_scores.push_back(fitted.Score(s->evidence));
  for (const TrustSample* s : neg) {
    report->negative_scores.push_back(fitted.Score(s->evidence));
    (s->kind == PseudoQueryKind::kComposite ? composite : wrong)
        .push_back(report->negative_scores.back());
  }
  const double budget = PositiveBudgetScore(report->positive_scores, options.max_positive_reject);
  fitted.min_verified_view = PositiveBudgetScore(views, options.max_view_reject);
  const double above_composites =
      composite.empty()
          ? 0.0
          : ThresholdAbove(composite, report->positive_scores, options.max_false_accept);
  fitted.min_score =
      std::max({options.floor_score,
                ThresholdAbove(wrong, report->positive_scores, options.max_false_accept),
                std::min(above_composites, budget)});
  int passing = 0;
  for (double p : composite) passing += p >= fitted.min_score;
  report->composites = static_cast<int>(composite.size());
  report->composites_accepted =
      composite.empty() ? 0.0 : static_cast<double>(passing) / composite.size();
  int rejected = 0, accepted = 0, view_rejected = 0;
  for (const TrustSample* s : pos) rejected += !fitted.Accepts(s->evidence, fitted.min_score);
  for (const TrustSample* s : neg) {
    accepted += fitted.Accepts(s->evidence, fitted.min_score);
    view_rejected += fitted.Score(s->evidence) >= fitted.min_score &&
                     s->evidence.verified_view < fitted.min_verified_view;
  }
  int below = 0;
  for (double v : views) below += v < fitted.min_verified_view;
  report->positives_rejected = static_cast<double>(rejected) / pos.size();
  report->negatives_accepted = static_cast<double>(accepted) / neg.size();
  report->view_positives_rejected = static_cast<double>(below) / views.size();
  report->view_negatives_rejected = static_cast<double>(view_rejected) / neg.size();
  report->reason.clear();
  *model = fitted;
  std::string what;
  if (!model->Validate(&what)) {
    *error = what;
    return false;
  }
  return true;
}

bool FitCovarianceCalibration(const TrustCalibrationOptions& options,
                              const std::vector<TrustSample>& samples, TrustModel* model,
                              TrustCalibrationReport* report, std::string* error) {
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    *error = e.what();
    return false;
  }
  std::vector<const TrustSample*> used;
  for (const TrustSample& s : samples)
    if (IsPositive(options, s) && s.covariance_valid && s.covariance.allFinite())
      used.push_back(&s);
  report->covariance_samples = static_cast<int>(used.size());
  if (report->covariance_samples < options.min_covariance_samples) {
    report->reason += (report->reason.empty() ? "" : "; ") +
                      std::string("too few positives with a covariance to calibrate it");
    return true;
  }
  report->coverage_before = Coverage(used, [](const Matrix6d& c) { return c; });

  // Maximum likelihood of the errors under N(0, s C + diag(fr, fr, fr, fp, fp, fp)) on a
  // log grid: s over 10^[-1, 4], the floors from 1e-3 to 10 times the mean squared error
  // per axis.
  double rot2 = 0, pos2 = 0;
  for (const TrustSample* s : used) {
    rot2 += s->error.head<3>().squaredNorm() / 3;
    pos2 += s->error.tail<3>().squaredNorm() / 3;
  }
  rot2 = std::max(rot2 / used.size(), 1e-16);
  pos2 = std::max(pos2 / used.size(), 1e-16);
  auto make = [](double scale, double fr, double fp) {
    return [=](const Matrix6d& c) {
      Matrix6d out = scale * c;
      for (int i = 0; i < 3; ++i) out(i, i) += fr;
      for (int i = 3; i < 6; ++i) out(i, i) += fp;
      return out;
    };
  };
  double best_nll = std::numeric_limits<double>::infinity();
  double best_s = 1, best_fr = rot2, best_fp = pos2;
  for (int a = 0; a <= 20; ++a) {
    const double scale = std::pow(10.0, -1.0 + 0.25 * a);
    for (int b = 0; b <= 16; ++b) {
      const double fr = rot2 * std::pow(10.0, -3.0 + 0.25 * b);
      for (int c = 0; c <= 16; ++c) {
        const double fp = pos2 * std::pow(10.0, -3.0 + 0.25 * c);
        const auto f = make(scale, fr, fp);
        double nll = 0;
        for (const TrustSample* s : used) {
          const Eigen::LLT<Matrix6d> llt(f(s->covariance));
          if (llt.info() != Eigen::Success) {
            nll = std::numeric_limits<double>::infinity();
            break;
          }
          nll += 2 * llt.matrixLLT().diagonal().array().log().sum() +
                 s->error.dot(llt.solve(s->error));
        }
        if (nll < best_nll) {
          best_nll = nll;
          best_s = scale;
          best_fr = fr;
          best_fp = fp;
        }
      }
    }
  }
  // Heavy tails: scale everything until the coverage holds (Nees scales as 1 / m).
  std::vector<double> nees;
  const auto f = make(best_s, best_fr, best_fp);
  for (const TrustSample* s : used) nees.push_back(Nees(s->error, f(s->covariance)));
  std::sort(nees.begin(), nees.end());
  const size_t q =
      std::min(nees.size() - 1, static_cast<size_t>(std::ceil(options.coverage * nees.size())) - 1);
  const double m = std::max(1.0, nees[q] / kChi2Dof6Quantile95);
  model->covariance_scale = m * best_s;
  model->rotation_floor_rad2 = m * best_fr;
  model->position_floor_m2 = m * best_fp;
  model->valid = true;
  report->coverage_after =
      Coverage(used, [&](const Matrix6d& c) { return model->CalibrateCovariance(c); });
  return true;
}

bool WriteTrustSamplesCsv(const std::string& path, const std::vector<TrustSample>& samples,
                          std::string* error) {
  std::string out = "name,kind,localised,position_m,rotation_deg";
  for (int j = 0; j < kF; ++j) out += std::string(",") + TrustEvidence::FeatureName(j);
  out += ",covariance_valid,nees\n";
  char buf[64];
  for (const TrustSample& s : samples) {
    out += CsvQuote(s.name);
    out += std::string(",") + PseudoQueryKindName(s.kind);
    std::snprintf(buf, sizeof(buf), ",%d,%.6g,%.6g", s.localised ? 1 : 0, s.position_m,
                  s.rotation_deg);
    out += buf;
    const FeatureVector x = s.evidence.Features();
    for (int j = 0; j < kF; ++j) {
      std::snprintf(buf, sizeof(buf), ",%.6g", x(j));
      out += buf;
    }
    std::snprintf(buf, sizeof(buf), ",%d,%.6g\n", s.covariance_valid ? 1 : 0,
                  s.covariance_valid ? Nees(s.error, s.covariance) : 0.0);
    out += buf;
  }
  return WriteFileAtomically(path, out, error);
}

}  // namespace air_hloc
