#include "air_hloc/eval/calibration.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "air_hloc/eval/localise_log.h"
#include "air_hloc/retrieval/air.h"
#include "air_hloc/util/file_util.h"
#include "air_hloc/util/text_parse.h"

namespace air_hloc {
namespace {

// k* of a class, from DecideK itself so that the rounding is the one used at query time.
int ClassKStar(const CalibrationOptions& options, Difficulty difficulty) {
  AirOptions air;
  air.mode = RetrievalMode::kAir;
  air.k = options.k;
  air.alpha = options.alpha;
  air.beta = options.beta;
  air.n = 1;
  air.gamma_low = difficulty == Difficulty::kHard ? 1.0 : -1.0;
  air.gamma_high = difficulty == Difficulty::kEasy ? -1.0 : 1.0;
  // A database of k zero similarities: S = 0 falls in the requested class.
  return DecideK(air, std::vector<float>(options.k, 0.0f)).k_star;
}

const PseudoQueryOutcome& OutcomeAt(const PseudoQueryObservation& obs, int k) {
  static const PseudoQueryOutcome kFailed;
  if (obs.outcomes.empty()) return kFailed;
  const int index = std::min<int>(k, static_cast<int>(obs.outcomes.size())) - 1;
  return obs.outcomes[std::max(index, 0)];
}

}  // namespace

void CalibrationOptions::Check() const {
  if (k < 1) throw std::invalid_argument("CalibrationOptions: k must be >= 1");
  if (!(alpha > 0 && alpha <= 1) || !(beta > 0 && beta <= 1) || alpha > beta)
    throw std::invalid_argument("CalibrationOptions: need 0 < alpha <= beta <= 1");
  if (!(max_position_m > 0) || !(max_rotation_deg > 0))
    throw std::invalid_argument("CalibrationOptions: accuracy thresholds must be > 0");
  if (!(tolerance >= 0 && tolerance <= 1))
    throw std::invalid_argument("CalibrationOptions: tolerance must be in [0, 1]");
  if (min_reliable < 1)
    throw std::invalid_argument("CalibrationOptions: min_reliable must be >= 1");
  if (!(fallback_gamma_low >= -1 && fallback_gamma_high <= 1 &&
        fallback_gamma_low <= fallback_gamma_high))
    throw std::invalid_argument(
        "CalibrationOptions: need -1 <= fallback_gamma_low <= "
        "fallback_gamma_high <= 1");
}

void PseudoQueryOptions::Check() const {
  if (num_pseudo_queries < 1)
    throw std::invalid_argument("PseudoQueryOptions: num_pseudo_queries must be >= 1");
  if (exclude_frames < 0)
    throw std::invalid_argument("PseudoQueryOptions: exclude_frames must be >= 0");
  for (double r : exclude_radii) {
    if (!(r >= 0) || !std::isfinite(r))
      throw std::invalid_argument("PseudoQueryOptions: exclude_radii must be finite and >= 0");
  }
}

bool IsReliable(const CalibrationOptions& options, const PseudoQueryOutcome& outcome) {
  return outcome.localised && outcome.position_m <= options.max_position_m &&
         outcome.rotation_deg <= options.max_rotation_deg;
}

bool CalibrateThresholds(const CalibrationOptions& options,
                         const std::vector<PseudoQueryObservation>& observations,
                         CalibrationResult* result, std::string* error) {
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    *error = e.what();
    return false;
  }
  if (observations.empty()) {
    *error = "calibration: no pseudo-query observations";
    return false;
  }
  for (const PseudoQueryObservation& obs : observations) {
    if (!std::isfinite(obs.score)) {
      *error = "calibration: pseudo-query '" + obs.name + "' has a non-finite score";
      return false;
    }
  }

  CalibrationResult r;
  r.k_easy = ClassKStar(options, Difficulty::kEasy);
  r.k_medium = ClassKStar(options, Difficulty::kMedium);
  r.num_observations = static_cast<int>(observations.size());
  r.full_pairs = options.k;

  // Sorted by score, best first; prefix counts of failures at each class's k.
  std::vector<const PseudoQueryObservation*> sorted;
  for (const PseudoQueryObservation& obs : observations) sorted.push_back(&obs);
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](const auto* a, const auto* b) { return a->score > b->score; });
  const int n = static_cast<int>(sorted.size());
  std::vector<int> fail_easy(n + 1, 0), fail_medium(n + 1, 0), fail_full(n + 1, 0);
  for (int i = 0; i < n; ++i) {
    const PseudoQueryObservation& obs = *sorted[i];
    fail_easy[i + 1] = fail_easy[i] + !IsReliable(options, OutcomeAt(obs, r.k_easy));
    fail_medium[i + 1] = fail_medium[i] + !IsReliable(options, OutcomeAt(obs, r.k_medium));
    fail_full[i + 1] = fail_full[i] + !IsReliable(options, OutcomeAt(obs, options.k));
  }
  const int reliable_full = n - fail_full[n];
  r.reliable_rate_full = static_cast<double>(reliable_full) / n;

  if (reliable_full < options.min_reliable) {
    r.thresholds.valid = true;
    r.thresholds.gamma_low = options.fallback_gamma_low;
    r.thresholds.gamma_high = options.fallback_gamma_high;
    r.fallback = true;
    char buf[200];
    std::snprintf(buf, sizeof(buf),
                  "only %d of %d pseudo-queries are reliably localised with all k = %d images "
                  "(need %d): no evidence, using the fallback thresholds",
                  reliable_full, n, options.k, options.min_reliable);
    r.reason = buf;
    r.num_hard = n;
    r.mean_pairs = options.k;
    r.reliable_rate_air = r.reliable_rate_full;
    *result = r;
    return true;
  }

  // Class boundaries may only fall between distinct scores: a threshold cannot split ties.
  std::vector<int> cuts;
  for (int i = 0; i <= n; ++i) {
    if (i == 0 || i == n || sorted[i - 1]->score > sorted[i]->score) cuts.push_back(i);
  }
  // Increase of the failure rate over [begin, end) at a reduced k; 0 for an empty class.
  auto increase = [&](const std::vector<int>& fail_reduced, int begin, int end) {
    if (end <= begin) return 0.0;
    const int extra =
        (fail_reduced[end] - fail_reduced[begin]) - (fail_full[end] - fail_full[begin]);
    return static_cast<double>(extra) / (end - begin);
  };
  // Small slack so that a rate exactly at the tolerance passes despite rounding.
  const double limit = options.tolerance + 1e-12;
  long best_cost = -1;
  int best_e = 0, best_h = 0;
  for (int e : cuts) {  // easy: [0, e)
    if (increase(fail_easy, 0, e) > limit) continue;
    for (int h : cuts) {  // medium: [e, h); hard: [h, n)
      if (h < e) continue;
      if (increase(fail_medium, e, h) > limit) continue;
      const long cost = static_cast<long>(e) * r.k_easy + static_cast<long>(h - e) * r.k_medium +
                        static_cast<long>(n - h) * options.k;
      // Strictly better only: of equal costs the first found (smallest e, then h) wins,
      // i.e. the higher, more conservative thresholds.
      if (best_cost < 0 || cost < best_cost) {
        best_cost = cost;
        best_e = e;
        best_h = h;
      }
    }
  }
  // (e, h) = (0, 0) always satisfies the constraints, so best_cost >= 0 here.
  r.thresholds.valid = true;
  r.thresholds.gamma_high = best_e > 0 ? sorted[best_e - 1]->score : 1.0;
  r.thresholds.gamma_low = best_h > best_e ? sorted[best_h - 1]->score : r.thresholds.gamma_high;
  r.num_easy = best_e;
  r.num_medium = best_h - best_e;
  r.num_hard = n - best_h;
  r.mean_pairs = static_cast<double>(best_cost) / n;
  r.easy_rate_increase = increase(fail_easy, 0, best_e);
  r.medium_rate_increase = increase(fail_medium, best_e, best_h);
  const int fail_air = fail_easy[best_e] + (fail_medium[best_h] - fail_medium[best_e]) +
                       (fail_full[n] - fail_full[best_h]);
  r.reliable_rate_air = static_cast<double>(n - fail_air) / n;
  char buf[300];
  std::snprintf(buf, sizeof(buf),
                "%d easy (k*=%d), %d medium (k*=%d), %d hard (k*=%d); mean pairs %.2f of %d; "
                "reliable %.3f (full k %.3f)",
                r.num_easy, r.k_easy, r.num_medium, r.k_medium, r.num_hard, options.k, r.mean_pairs,
                options.k, r.reliable_rate_air, r.reliable_rate_full);
  r.reason = buf;
  *result = r;
  return true;
}

bool ParseFrameName(const std::string& name, std::string* sequence, int* frame) {
  const size_t slash = name.rfind('/');
  if (slash == std::string::npos || slash == 0) return false;
  const std::string base = name.substr(slash + 1);
  const std::string prefix = "frame-";
  if (base.compare(0, prefix.size(), prefix) != 0) return false;
  size_t i = prefix.size();
  long value = 0;
  const size_t start = i;
  while (i < base.size() && std::isdigit(static_cast<unsigned char>(base[i])) && i - start < 9) {
    value = value * 10 + (base[i] - '0');
    ++i;
  }
  if (i == start) return false;
  if (i < base.size() && std::isdigit(static_cast<unsigned char>(base[i]))) return false;
  *sequence = name.substr(0, slash);
  *frame = static_cast<int>(value);
  return true;
}

std::vector<int> SelectPseudoQueries(const Map& map, int num) {
  const int total = map.NumImages();
  const int count = std::max(0, std::min(num, total));
  std::vector<int> ids;
  for (int j = 0; j < count; ++j) {
    // Centre of the j-th of count equal strata: evenly spread, never the same index twice.
    ids.push_back(static_cast<int>((static_cast<long>(2 * j + 1) * total) / (2L * count)));
  }
  return ids;
}

std::vector<bool> ExcludedImages(const Map& map, int query_idx, int exclude_frames,
                                 double radius_m) {
  const int total = map.NumImages();
  std::vector<bool> excluded(total, false);
  if (query_idx < 0 || query_idx >= total) return excluded;
  excluded[query_idx] = true;
  std::string query_seq;
  int query_frame = 0;
  const bool has_frame = ParseFrameName(map.images[query_idx].name, &query_seq, &query_frame);
  const Eigen::Vector3d centre = ProjectionCenter(map.images[query_idx].cam_from_world);
  for (int i = 0; i < total; ++i) {
    if (has_frame) {
      std::string seq;
      int frame = 0;
      if (ParseFrameName(map.images[i].name, &seq, &frame) && seq == query_seq &&
          std::abs(frame - query_frame) <= exclude_frames) {
        excluded[i] = true;
      }
    }
    if (radius_m > 0 &&
        (ProjectionCenter(map.images[i].cam_from_world) - centre).norm() <= radius_m) {
      excluded[i] = true;
    }
  }
  return excluded;
}

bool ObservePseudoQuery(const Localiser& localiser, int query_idx,
                        const std::vector<bool>& excluded, int k,
                        PseudoQueryObservation* observation, std::string* error) {
  const Map& map = localiser.map();
  if (query_idx < 0 || query_idx >= map.NumImages()) {
    *error = "pseudo-query index " + std::to_string(query_idx) + " is out of range";
    return false;
  }
  if (static_cast<int>(excluded.size()) != map.NumImages()) {
    *error = "exclusion mask has " + std::to_string(excluded.size()) + " entries, the map " +
             std::to_string(map.NumImages()) + " images";
    return false;
  }
  if (k < 1) {
    *error = "pseudo-query k must be >= 1";
    return false;
  }
  const MapImage& image = map.images[query_idx];
  PseudoQueryObservation obs;
  obs.name = image.name;

  const Eigen::VectorXf global = map.global_descriptors.row(query_idx).transpose();
  std::vector<RetrievalHit> hits;
  for (const RetrievalHit& hit : localiser.Retrieve(global)) {
    if (!excluded[hit.image_idx]) hits.push_back(hit);
  }
  // The score as AIR computes it (n, clamping), on the ranking a real query would see.
  AirOptions air = localiser.effective_air();
  air.mode = RetrievalMode::kFixed;
  air.k = k;
  const AirDecision decision = DecideK(air, Similarities(hits));
  obs.score = decision.score;

  std::vector<int> ids;
  for (int i = 0; i < decision.k; ++i) ids.push_back(hits[i].image_idx);
  obs.retrieved = ids;
  LocalFeatures features;
  map.CopyFeatures(query_idx, &features);
  QueryMatches matches;
  localiser.Match(features, ids, decision.k, &matches);
  const Camera& camera = map.cameras[image.camera_id];
  for (int j = 1; j <= decision.k; ++j) {
    const PoseAttempt& r = localiser.EstimatePose(features, camera, j, &matches);
    PseudoQueryOutcome outcome;
    outcome.localised = r.success;
    outcome.inliers = r.pose.num_inliers;
    if (r.success) {
      outcome.position_m = PositionErrorMeters(image.cam_from_world, r.pose.cam_from_world);
      outcome.rotation_deg = RotationErrorDegrees(image.cam_from_world, r.pose.cam_from_world);
    }
    obs.outcomes.push_back(outcome);
  }
  *observation = std::move(obs);
  return true;
}

bool WriteObservationsCsv(const std::string& path,
                          const std::vector<PseudoQueryObservation>& observations,
                          std::string* error) {
  std::string out = "name,score,k,localised,position_m,rotation_deg,inliers\n";
  char buf[160];
  for (const PseudoQueryObservation& obs : observations) {
    for (size_t j = 0; j < obs.outcomes.size(); ++j) {
      const PseudoQueryOutcome& o = obs.outcomes[j];
      std::snprintf(buf, sizeof(buf), ",%.6f,%zu,%d,%.6g,%.6g,%d\n", obs.score, j + 1,
                    o.localised ? 1 : 0, o.position_m, o.rotation_deg, o.inliers);
      out += CsvQuote(obs.name);
      out += buf;
    }
  }
  return WriteFileAtomically(path, out, error);
}

namespace {

// Splits one CSV line, undoing CsvQuote on quoted fields.
bool SplitCsvLine(const std::string& line, std::vector<std::string>* fields) {
  fields->clear();
  size_t i = 0;
  while (true) {
    std::string field;
    if (i < line.size() && line[i] == '"') {
      ++i;
      while (true) {
        if (i >= line.size()) return false;  // unterminated quote
        if (line[i] == '"') {
          if (i + 1 < line.size() && line[i + 1] == '"') {
            field += '"';
            i += 2;
            continue;
          }
          ++i;
          break;
        }
        field += line[i++];
      }
      if (i < line.size() && line[i] != ',') return false;
    } else {
      const size_t end = std::min(line.find(',', i), line.size());
      field = line.substr(i, end - i);
      i = end;
    }
    fields->push_back(field);
    if (i >= line.size()) return true;
    ++i;  // the comma
  }
}

// Finite numbers or "inf" (an unlocalised outcome's error).
bool ParseErrorValue(const std::string& token, double* value) {
  if (token == "inf") {
    *value = std::numeric_limits<double>::infinity();
    return true;
  }
  return ParseDouble(token, value) && *value >= 0;
}

}  // namespace

bool ReadObservationsCsv(const std::string& path, std::vector<PseudoQueryObservation>* observations,
                         std::string* error) {
  std::string text;
  if (!ReadFileToString(path, &text, error)) return false;
  const std::vector<std::string> lines = SplitLines(text);
  if (lines.empty() || lines[0] != "name,score,k,localised,position_m,rotation_deg,inliers") {
    *error = path + ":1: not a pseudo-query observations file (unexpected header)";
    return false;
  }
  std::vector<PseudoQueryObservation> result;
  std::vector<std::string> f;
  for (size_t ln = 1; ln < lines.size(); ++ln) {
    if (lines[ln].empty()) continue;
    const std::string where = path + ":" + std::to_string(ln + 1) + ": ";
    PseudoQueryOutcome o;
    double score = 0;
    int k = 0, localised = 0;
    if (!SplitCsvLine(lines[ln], &f) || f.size() != 7 || !ParseDouble(f[1], &score) ||
        !ParseInt(f[2], &k) || !ParseInt(f[3], &localised) || (localised != 0 && localised != 1) ||
        !ParseErrorValue(f[4], &o.position_m) || !ParseErrorValue(f[5], &o.rotation_deg) ||
        !ParseInt(f[6], &o.inliers)) {
      *error = where +
               "malformed row (need name,score,k,localised,position_m,rotation_deg,"
               "inliers)";
      return false;
    }
    o.localised = localised == 1;
    if (k == 1) {
      result.emplace_back();
      result.back().name = f[0];
      result.back().score = score;
    } else if (result.empty() || result.back().name != f[0] ||
               static_cast<int>(result.back().outcomes.size()) + 1 != k) {
      *error = where + "rows of '" + f[0] + "' are not consecutive with k = 1, 2, ...";
      return false;
    }
    result.back().outcomes.push_back(o);
  }
  *observations = std::move(result);
  return true;
}

}  // namespace air_hloc
