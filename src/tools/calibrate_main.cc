// air_hloc_calibrate: derives AIR's gamma_low / gamma_high from the map itself (no query
// ground truth) with held-out mapping images as pseudo-queries, and stores them in the
// map (Map::calibrated), which air_hloc_localise --mode air then uses by default.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <set>
#include <sstream>

#include "air_hloc/eval/calibration.h"
#include "air_hloc/eval/metrics.h"
#include "air_hloc/eval/trust_calibration.h"
#include "air_hloc/features/matcher.h"
#include "air_hloc/localiser.h"
#include "air_hloc/map/map_file.h"
#include "air_hloc/options/localiser_options_registry.h"
#include "air_hloc/util/text_parse.h"
#include "air_hloc/util/timer.h"
#include "cli_options.h"
#include "tool_util.h"

namespace {

constexpr char kTool[] = "air_hloc_calibrate: error: ";

bool ParseRadii(const std::string& text, std::vector<double>* radii, std::string* error) {
  radii->clear();
  if (text.empty() || text == "none") return true;
  std::stringstream ss(text);
  std::string token;
  while (std::getline(ss, token, ',')) {
    double r = 0;
    if (!air_hloc::ParseDouble(token, &r) || r < 0) {
      *error = "bad radius '" + token + "' in --exclude-radii '" + text + "'";
      return false;
    }
    radii->push_back(r);
  }
  return true;
}

// Percentiles of a score list, for the report.
std::string Percentiles(const std::vector<double>& v) {
  if (v.empty()) return "-";
  char buf[160];
  std::snprintf(buf, sizeof(buf), "p1 %.3f p5 %.3f p50 %.3f p95 %.3f p99 %.3f",
                air_hloc::Percentile(v, 1), air_hloc::Percentile(v, 5), air_hloc::Percentile(v, 50),
                air_hloc::Percentile(v, 95), air_hloc::Percentile(v, 99));
  return buf;
}

std::vector<bool> Union(std::vector<bool> a, const std::vector<bool>& b) {
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) a[i] = a[i] || b[i];
  return a;
}

// One pseudo-query's line (localised ones only).
void Report(const air_hloc::TrustSample& s, size_t j, size_t n, bool quiet) {
  if (quiet || !s.localised) return;
  std::fprintf(stderr, "[trust %zu/%zu] %s %s: %.3f m %.2f deg, %d inliers\n", j + 1, n,
               s.name.c_str(), air_hloc::PseudoQueryKindName(s.kind), s.position_m, s.rotation_deg,
               s.evidence.inliers);
}

// A piece of pseudo-query j: inside the rest of a pseudo-query half the list away whose
// place it does not see (composite: that place and j's neighbourhood removed from
// retrieval), or alone (crop: j's neighbourhood removed). False (pieces off, said once) for
// a global model that needs images.
bool AddPiece(const air_hloc::Localiser& localiser, const air_hloc::TrustCalibrationOptions& tc,
              bool composite, const std::vector<int>& ids, size_t j,
              const std::vector<bool>& held_out, const std::vector<bool>& sees_place, bool quiet,
              std::vector<air_hloc::TrustSample>* samples) {
  using namespace air_hloc;
  const Map& map = localiser.map();
  int foreign = -1;
  std::vector<bool> excluded = held_out;
  if (composite) {
    for (size_t t = 0; t < ids.size() && foreign < 0; ++t) {
      const int candidate = ids[(j + ids.size() / 2 + t) % ids.size()];
      if (!sees_place[candidate]) foreign = candidate;
    }
    if (foreign < 0) return true;  // every other pseudo-query sees this place
    excluded = Union(ImagesSeeingPlace(map, foreign), held_out);
  }
  std::mt19937_64 rng((composite ? 0x9e3779b97f4a7c15ULL : 0xc2b2ae3d27d4eb4fULL) ^
                      static_cast<uint64_t>(ids[j]));
  const double area =
      composite ? std::uniform_real_distribution<double>(tc.composite_min_area,
                                                         tc.composite_max_area)(rng)
                : std::uniform_real_distribution<double>(tc.crop_min_area, tc.crop_max_area)(rng);
  TrustSample s;
  std::string error;
  if (!ObserveCompositeSample(localiser, ids[j], foreign, area, rng(), excluded, &s, &error)) {
    std::fprintf(stderr, "trust: %s pseudo-queries skipped: %s\n",
                 composite ? "composite" : "cropped", error.c_str());
    return false;
  }
  samples->push_back(std::move(s));
  Report(samples->back(), j, ids.size(), quiet);
  return true;
}

struct CalibrateArgs {
  std::string map_path, out_path, observations_path, radii_text = "0.25,0.5,0.75,1.0";
  std::string from_observations, trust_samples_path;
  // The mapping images (the dataset the map was built from): degraded pseudo-queries.
  std::string trust_images;
  air_hloc::CalibrationOptions cal;
  air_hloc::PseudoQueryOptions pq;
  air_hloc::TrustCalibrationOptions tc;
  int trust_queries = 200;
  bool dry_run = false, quiet = false, no_trust = false, composites = false;
};

// Pseudo-query j's mapping image under images_root, blurred (even j) or darkened (odd j),
// localised held out. False with *error when the image cannot be read or localised.
bool AddDegraded(const air_hloc::Localiser& localiser, const air_hloc::TrustCalibrationOptions& tc,
                 const std::string& images_root, const std::vector<int>& ids, size_t j,
                 const std::vector<bool>& held_out, bool quiet,
                 std::vector<air_hloc::TrustSample>* samples, std::string* error) {
  using namespace air_hloc;
  const MapImage& mapped = localiser.map().images[ids[j]];
  const std::string path = images_root + "/" + mapped.name;
  const cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
  if (image.empty()) {
    *error = "cannot read mapping image " + path +
             " (--trust-images must be the dataset the map was built from)";
    return false;
  }
  const Degradation type = j % 2 == 0 ? Degradation::kMotionBlur : Degradation::kLowLight;
  const cv::Mat degraded =
      DegradeImage(image, type, tc.degradation, 0x5851f42d4c957f2dULL ^ ids[j]);
  TrustSample s;
  if (!ObserveImageSample(localiser, ids[j], degraded, held_out, PseudoQueryKind::kDegraded, &s,
                          error))
    return false;
  samples->push_back(std::move(s));
  Report(samples->back(), j, ids.size(), quiet);
  return true;
}

// The trust model (in-map score and covariance calibration) from held-out, place-removed,
// composite, cropped and degraded pseudo-queries localised as air_hloc_localise --mode air
// would.
int CalibrateTrust(const air_hloc::Map& map, const air_hloc::LocaliserOptions& query_options,
                   const CalibrateArgs& a, air_hloc::TrustModel* model) {
  using namespace air_hloc;
  const PseudoQueryOptions& pq = a.pq;
  const TrustCalibrationOptions& tc = a.tc;
  const bool quiet = a.quiet;
  std::unique_ptr<Localiser> localiser;
  try {
    localiser = std::make_unique<Localiser>(map, query_options);
  } catch (const std::invalid_argument& e) {
    std::cerr << kTool << e.what() << "\n";
    return 2;
  }
  Timer timer;
  std::string error;
  std::vector<TrustSample> samples;
  const std::vector<int> ids = SelectPseudoQueries(map, a.trust_queries);
  bool composites = tc.composites, crops = tc.crops;
  const bool degraded = !a.trust_images.empty();
  for (size_t j = 0; j < ids.size(); ++j) {
    const double radius =
        pq.exclude_radii.empty() ? 0.0 : pq.exclude_radii[j % pq.exclude_radii.size()];
    const std::vector<bool> held_out = ExcludedImages(map, ids[j], pq.exclude_frames, radius);
    const std::vector<bool> removed = Union(ImagesSeeingPlace(map, ids[j]), held_out);
    std::vector<std::pair<PseudoQueryKind, std::vector<bool>>> masks = {
        {PseudoQueryKind::kHeldOut, held_out}, {PseudoQueryKind::kPlaceRemoved, removed}};
    if (tc.other_views) {
      masks.emplace_back(PseudoQueryKind::kOtherView,
                         Union(ImagesSharingViewpoint(map, ids[j], tc.other_view_radius_m,
                                                      tc.other_view_max_angle_deg),
                               held_out));
    }
    for (const auto& [kind, excluded] : masks) {
      TrustSample s;
      if (!ObserveTrustSample(*localiser, ids[j], excluded, kind, &s, &error)) {
        std::cerr << kTool << error << "\n";
        return 1;
      }
      samples.push_back(std::move(s));
      Report(samples.back(), j, ids.size(), quiet);
    }
    if (composites)
      composites = AddPiece(*localiser, tc, true, ids, j, held_out, removed, quiet, &samples);
    if (crops) crops = AddPiece(*localiser, tc, false, ids, j, held_out, removed, quiet, &samples);
    if (degraded &&
        !AddDegraded(*localiser, tc, a.trust_images, ids, j, held_out, quiet, &samples, &error)) {
      std::cerr << kTool << error << "\n";
      return 1;
    }
  }
  if (!a.trust_samples_path.empty() &&
      !WriteTrustSamplesCsv(a.trust_samples_path, samples, &error)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }
  TrustCalibrationReport report;
  *model = TrustModel();
  if (!FitCovarianceCalibration(tc, samples, model, &report, &error) ||
      !FitTrustModel(tc, samples, model, &report, &error)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }
  std::printf("trust: %zu pseudo-queries x %d in %.0f s: %d positives, %d negatives, %d left out\n",
              ids.size(), 2 + tc.other_views + composites + crops + degraded,
              timer.ElapsedMs() / 1000, report.positives, report.negatives, report.left_out);
  if (!report.reason.empty()) std::printf("trust: %s\n", report.reason.c_str());
  std::printf("trust: a guided find verifies the predicted view from similarity %.3f\n",
              localiser->verify_min_similarity());
  std::printf("trust: in-map score positives %s\n", Percentiles(report.positive_scores).c_str());
  std::printf("trust: in-map score negatives %s\n", Percentiles(report.negative_scores).c_str());
  std::printf(
      "trust: min_score %.4f rejects %.1f %% of positives, accepts %.1f %% of negatives "
      "(%.1f %% of the %d composites)\n",
      model->min_score, 100 * report.positives_rejected, 100 * report.negatives_accepted,
      100 * report.composites_accepted, report.composites);
  std::printf(
      "trust: min_verified_view %.3f: %.1f %% of positives below it; it rejects %.1f %% of "
      "negatives that the score accepts\n",
      model->min_verified_view, 100 * report.view_positives_rejected,
      100 * report.view_negatives_rejected);
  std::printf("trust: weights");
  for (int i = 0; i < TrustEvidence::kNumFeatures; ++i)
    std::printf(" %s=%.3f", TrustEvidence::FeatureName(i), model->weights(i));
  std::printf(" bias=%.3f\n", model->bias);
  std::printf(
      "trust: covariance scale %.3g, floors %.3g rad^2 %.3g m^2; positives inside their 95 %% "
      "ellipsoid %.1f %% -> %.1f %% (%d samples)\n",
      model->covariance_scale, model->rotation_floor_rad2, model->position_floor_m2,
      100 * report.coverage_before, 100 * report.coverage_after, report.covariance_samples);
  return 0;
}

void AddThresholdFlags(CLI::App* app, CalibrateArgs* a) {
  app->add_option("--map", a->map_path, "map file from air_hloc_build_map")->required();
  app->add_option("--out", a->out_path, "map file to write (default: update --map in place)");
  app->add_option("--pseudo-queries", a->pq.num_pseudo_queries, "mapping images held out")
      ->capture_default_str();
  app->add_option("--exclude-frames", a->pq.exclude_frames,
                  "same-sequence neighbours (+-frames) removed from retrieval")
      ->capture_default_str();
  app->add_option("--exclude-radii", a->radii_text,
                  "radii (m) around the pseudo-query removed from retrieval, cycled; 'none'")
      ->capture_default_str();
  app->add_option("--max-position", a->cal.max_position_m, "reliable: position error below (m)")
      ->capture_default_str();
  app->add_option("--max-rotation", a->cal.max_rotation_deg, "reliable: rotation error below (deg)")
      ->capture_default_str();
  app->add_option("--tolerance", a->cal.tolerance, "allowed failure-rate increase per class")
      ->capture_default_str();
  app->add_option("--min-reliable", a->cal.min_reliable,
                  "reliable pseudo-queries at full k needed, else fall back")
      ->capture_default_str();
  app->add_option("--observations", a->observations_path, "write per-pseudo-query outcomes (CSV)");
  app->add_option("--from-observations", a->from_observations,
                  "re-run the choice on a saved --observations CSV instead of localising");
}

void AddTrustFlags(CLI::App* app, CalibrateArgs* a) {
  app->add_flag("--trust-composites", a->composites,
                "add composite pseudo-queries (a piece of one mapping image inside another "
                "place) to the trust model's negatives: rejects shared pictures seen from "
                "another place, at a cost in in-map recall (docs/evaluation.md)");
  app->add_flag("--trust-crops", a->tc.crops,
                "add cropped pseudo-queries (part of a mapping image, held out) to the trust "
                "model's positives and the covariance fit: harder in-map views than whole "
                "images (docs/evaluation.md)");
  app->add_option("--trust-images", a->trust_images,
                  "the mapping images (the dataset directory the map was built from): adds one "
                  "blurred or darkened copy of each pseudo-query, its features extracted "
                  "afresh, to the covariance fit: in-map views in motion and at dusk, which "
                  "the map's stored features cannot show (docs/evaluation.md)");
  app->add_flag("--trust-degraded-positives", a->tc.degraded_positives,
                "with --trust-images: the degraded pseudo-queries are also positives of the "
                "in-map score: more recall at night and in motion, more out-of-map poses "
                "accepted (docs/evaluation.md)");
  app->add_flag("--trust-other-views", a->tc.other_views,
                "add other-view pseudo-queries (held out, and the mapping images near them that "
                "look the same way removed) to the trust model's positives and the covariance "
                "fit: in-map views from off the mapping path (docs/evaluation.md)");
  app->add_option("--trust-other-view-radius", a->tc.other_view_radius_m,
                  "other-view pseudo-queries: remove the images within this radius (m)...")
      ->capture_default_str();
  app->add_option("--trust-other-view-angle", a->tc.other_view_max_angle_deg,
                  "...whose optical axes lie within this angle (deg) of the pseudo-query's")
      ->capture_default_str();
  app->add_flag("--no-trust", a->no_trust,
                "skip the in-map score and covariance calibration (the map keeps none)");
  app->add_option("--trust-pseudo-queries", a->trust_queries,
                  "mapping images localised held out and with their place removed")
      ->capture_default_str();
  app->add_option("--trust-false-accept", a->tc.max_false_accept,
                  "fraction of place-removed (negative) poses the in-map score may accept")
      ->capture_default_str();
  app->add_option("--trust-view-reject", a->tc.max_view_reject,
                  "fraction of the positives below the verified-view floor "
                  "(TrustModel::min_verified_view; 0: the lowest positive's)")
      ->capture_default_str();
  app->add_option("--trust-coverage", a->tc.coverage,
                  "fraction of held-out errors inside their calibrated 95 % ellipsoid")
      ->capture_default_str();
  app->add_option("--trust-samples", a->trust_samples_path, "write the trust samples (CSV)");
  app->add_flag("--dry-run", a->dry_run, "report only, write no map");
  app->add_flag("--quiet", a->quiet, "no per-pseudo-query output");
}

// What calibration decides or replaces itself: the thresholds, and the trust model (its own
// --no-trust skips fitting one). Every other localiser option is a flag, as in
// air_hloc_localise, so that the pseudo-queries run as the queries will.
const std::set<std::string> kCalibratedOptions = {"mode",
                                                  "preset",
                                                  "gamma_low",
                                                  "gamma_high",
                                                  "use_calibrated_thresholds",
                                                  "trust_use_map_model",
                                                  "trust_min_score"};

// The pseudo-queries' localiser options; -1: go on, otherwise the exit code.
int ParseArgs(int argc, char** argv, CalibrateArgs* a, air_hloc::LocaliserOptions* options) {
  using namespace air_hloc;
  CLI::App app{"Calibrate AIR's thresholds from the map (pseudo-queries, no ground truth)."};
  AddThresholdFlags(&app, a);
  AddTrustFlags(&app, a);
  options->num_threads = 1;
  std::string preset;
  OptionRegistry registry;
  RegisterLocaliserOptions(options, &preset, &registry);
  CliOptions cli(&registry, &app, kCalibratedOptions);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  std::string error;
  if (!cli.Apply(&error) || !ResolveAirOptions(registry, preset, options, &error) ||
      !ParseRadii(a->radii_text, &a->pq.exclude_radii, &error)) {
    std::cerr << kTool << error << "\n";
    return 2;
  }
  // The schedule being calibrated is the one the queries will run.
  a->cal.k = options->air.k;
  a->cal.alpha = options->air.alpha;
  a->cal.beta = options->air.beta;
  options->use_calibrated_thresholds = false;
  try {
    a->cal.Check();
    a->pq.Check();
    options->Check();
  } catch (const std::invalid_argument& e) {
    std::cerr << kTool << e.what() << "\n";
    return 2;
  }
  if (a->out_path.empty()) a->out_path = a->map_path;
  return -1;
}

// From --from-observations, or by localising held-out pseudo-queries; 0 or the exit code.
int GatherObservations(const CalibrateArgs& a, const air_hloc::Map& map,
                       const air_hloc::Localiser& localiser,
                       std::vector<air_hloc::PseudoQueryObservation>* observations) {
  using namespace air_hloc;
  std::string error;
  if (!a.from_observations.empty()) {
    if (ReadObservationsCsv(a.from_observations, observations, &error)) return 0;
    std::cerr << kTool << error << "\n";
    return 1;
  }
  const std::vector<int> ids = SelectPseudoQueries(map, a.pq.num_pseudo_queries);
  for (size_t j = 0; j < ids.size(); ++j) {
    const std::vector<double>& radii = a.pq.exclude_radii;
    const double radius = radii.empty() ? 0.0 : radii[j % radii.size()];
    const std::vector<bool> excluded = ExcludedImages(map, ids[j], a.pq.exclude_frames, radius);
    PseudoQueryObservation obs;
    if (!ObservePseudoQuery(localiser, ids[j], excluded, a.cal.k, &obs, &error)) {
      std::cerr << kTool << error << "\n";
      return 1;
    }
    if (!a.quiet) {
      const PseudoQueryOutcome full =
          obs.outcomes.empty() ? PseudoQueryOutcome() : obs.outcomes.back();
      std::fprintf(
          stderr, "[%zu/%zu] %s r=%.2f S=%.3f full k: %s %.3f m %.2f deg\n", j + 1, ids.size(),
          obs.name.c_str(), radius, obs.score,
          IsReliable(a.cal, full) ? "reliable" : (full.localised ? "inaccurate" : "failed"),
          full.position_m, full.rotation_deg);
    }
    observations->push_back(std::move(obs));
  }
  return 0;
}

// Reliability against S: quartiles of the pseudo-queries' scores.
void PrintReliability(const air_hloc::CalibrationOptions& cal,
                      const std::vector<air_hloc::PseudoQueryObservation>& observations,
                      const air_hloc::CalibrationResult& result) {
  using namespace air_hloc;
  std::vector<const PseudoQueryObservation*> sorted;
  for (const auto& o : observations) sorted.push_back(&o);
  std::sort(sorted.begin(), sorted.end(),
            [](const auto* a, const auto* b) { return a->score < b->score; });
  auto reliable_at = [&](const PseudoQueryObservation& o, int k) {
    if (o.outcomes.empty()) return false;
    return IsReliable(cal, o.outcomes[std::min<size_t>(k, o.outcomes.size()) - 1]);
  };
  const std::string ka = "rel@" + std::to_string(result.k_easy);
  const std::string kb = "rel@" + std::to_string(result.k_medium);
  const std::string kf = "rel@" + std::to_string(cal.k);
  std::printf("%-20s %6s %12s %12s %12s\n", "S range", "count", ka.c_str(), kb.c_str(), kf.c_str());
  const int bins = std::min<int>(4, static_cast<int>(sorted.size()));
  for (int b = 0; b < bins; ++b) {
    const size_t lo = sorted.size() * b / bins, hi = sorted.size() * (b + 1) / bins;
    int ra = 0, rb = 0, rf = 0;
    for (size_t i = lo; i < hi; ++i) {
      ra += reliable_at(*sorted[i], result.k_easy);
      rb += reliable_at(*sorted[i], result.k_medium);
      rf += reliable_at(*sorted[i], cal.k);
    }
    const double c = static_cast<double>(hi - lo);
    char range[64];
    std::snprintf(range, sizeof(range), "[%.3f, %.3f]", sorted[lo]->score, sorted[hi - 1]->score);
    std::printf("%-20s %6zu %12.3f %12.3f %12.3f\n", range, hi - lo, ra / c, rb / c, rf / c);
  }
  std::printf("gamma_low %.4f gamma_high %.4f%s\n%s\n", result.thresholds.gamma_low,
              result.thresholds.gamma_high, result.fallback ? " (FALLBACK)" : "",
              result.reason.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  using namespace air_hloc;
  CalibrateArgs args;
  LocaliserOptions options;
  if (const int rc = ParseArgs(argc, argv, &args, &options); rc >= 0) return rc;

  // A full load: the calibrated map is written back, possibly over this file.
  Map map;
  std::unique_ptr<Localiser> localiser;
  if (const int rc =
          LoadMapAndLocaliser(kTool, args.map_path, MapLoadOptions(), options, &map, &localiser))
    return rc;

  std::vector<PseudoQueryObservation> observations;
  Timer timer;
  if (const int rc = GatherObservations(args, map, *localiser, &observations)) return rc;
  std::string error;
  if (!args.observations_path.empty() &&
      !WriteObservationsCsv(args.observations_path, observations, &error)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }
  CalibrationResult result;
  if (!CalibrateThresholds(args.cal, observations, &result, &error)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }
  std::printf("pseudo-queries: %zu in %.0f s; reliable = within %.2f m, %.1f deg\n",
              observations.size(), timer.ElapsedMs() / 1000, args.cal.max_position_m,
              args.cal.max_rotation_deg);
  PrintReliability(args.cal, observations, result);

  map.calibrated = result.thresholds;
  map.trust = TrustModel();
  if (!args.no_trust) {
    args.tc.composites = args.composites;
    try {
      args.tc.Check();
    } catch (const std::invalid_argument& e) {
      std::cerr << kTool << e.what() << "\n";
      return 2;
    }
    // As air_hloc_localise --mode air runs, with the thresholds just chosen.
    LocaliserOptions query_options = options;
    query_options.air.mode = RetrievalMode::kAir;
    query_options.use_calibrated_thresholds = true;
    query_options.trust.use_map_model = false;
    if (const int rc = CalibrateTrust(map, query_options, args, &map.trust)) return rc;
  }
  if (args.dry_run) return 0;
  if (!WriteMap(args.out_path, map, &error)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }
  std::printf("wrote %s\n", args.out_path.c_str());
  return 0;
}
