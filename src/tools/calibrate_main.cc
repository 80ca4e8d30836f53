// air_hloc_calibrate: derives AIR's gamma_low / gamma_high from the map itself (no query
// ground truth) with held-out mapping images as pseudo-queries, and stores them in the
// map (Map::calibrated), which air_hloc_localise --mode air then uses by default.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <sstream>

#include <CLI/CLI.hpp>

#include "air_hloc/eval/calibration.h"
#include "air_hloc/features/matcher.h"
#include "air_hloc/localiser.h"
#include "air_hloc/map/map_file.h"
#include "tool_util.h"
#include "air_hloc/util/text_parse.h"
#include "air_hloc/util/timer.h"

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

}  // namespace

int main(int argc, char** argv) {
  using namespace air_hloc;
  CLI::App app{"Calibrate AIR's thresholds from the map (pseudo-queries, no ground truth)."};
  std::string map_path, out_path, observations_path, radii_text = "0.25,0.5,0.75,1.0";
  CalibrationOptions cal;
  PseudoQueryOptions pq;
  int n = AirOptions().n, threads = 1;
  bool dry_run = false, quiet = false;
  app.add_option("--map", map_path, "map file from air_hloc_build_map")->required();
  app.add_option("--out", out_path, "map file to write (default: update --map in place)");
  app.add_option("--k", cal.k, "AIR's k at query time")->capture_default_str();
  app.add_option("--alpha", cal.alpha, "k fraction for easy queries")->capture_default_str();
  app.add_option("--beta", cal.beta, "k fraction for medium queries")->capture_default_str();
  app.add_option("--n", n, "retrievals averaged for the score")->capture_default_str();
  app.add_option("--pseudo-queries", pq.num_pseudo_queries, "mapping images held out")
      ->capture_default_str();
  app.add_option("--exclude-frames", pq.exclude_frames,
                 "same-sequence neighbours (+-frames) removed from retrieval")
      ->capture_default_str();
  app.add_option("--exclude-radii", radii_text,
                 "radii (m) around the pseudo-query removed from retrieval, cycled; 'none'")
      ->capture_default_str();
  app.add_option("--max-position", cal.max_position_m, "reliable: position error below (m)")
      ->capture_default_str();
  app.add_option("--max-rotation", cal.max_rotation_deg, "reliable: rotation error below (deg)")
      ->capture_default_str();
  app.add_option("--tolerance", cal.tolerance, "allowed failure-rate increase per class")
      ->capture_default_str();
  app.add_option("--min-reliable", cal.min_reliable,
                 "reliable pseudo-queries at full k needed, else fall back")
      ->capture_default_str();
  std::string from_observations;
  app.add_option("--observations", observations_path, "write per-pseudo-query outcomes (CSV)");
  app.add_option("--from-observations", from_observations,
                 "re-run the choice on a saved --observations CSV instead of localising");
  app.add_option("--threads", threads, "matching threads")->capture_default_str();
  app.add_flag("--dry-run", dry_run, "report only, write no map");
  app.add_flag("--quiet", quiet, "no per-pseudo-query output");
  CLI11_PARSE(app, argc, argv);

  std::string error;
  if (!ParseRadii(radii_text, &pq.exclude_radii, &error)) {
    std::cerr << kTool << error << "\n";
    return 2;
  }
  LocaliserOptions options;
  options.air.k = cal.k;
  options.air.alpha = cal.alpha;
  options.air.beta = cal.beta;
  options.air.n = n;
  options.use_calibrated_thresholds = false;
  options.num_threads = threads;
  try {
    cal.Check();
    pq.Check();
    options.Check();
  } catch (const std::invalid_argument& e) {
    std::cerr << kTool << e.what() << "\n";
    return 2;
  }
  if (out_path.empty()) out_path = map_path;

  // A full load: the calibrated map is written back, possibly over this file.
  Map map;
  std::unique_ptr<Localiser> localiser;
  if (const int rc = LoadMapAndLocaliser(kTool, map_path, MapLoadOptions(), options, &map,
                                         &localiser))
    return rc;

  std::vector<PseudoQueryObservation> observations;
  Timer timer;
  if (!from_observations.empty()) {
    if (!ReadObservationsCsv(from_observations, &observations, &error)) {
      std::cerr << kTool << error << "\n";
      return 1;
    }
  } else {
    const std::vector<int> ids = SelectPseudoQueries(map, pq.num_pseudo_queries);
    for (size_t j = 0; j < ids.size(); ++j) {
      const double radius =
          pq.exclude_radii.empty() ? 0.0 : pq.exclude_radii[j % pq.exclude_radii.size()];
      const std::vector<bool> excluded = ExcludedImages(map, ids[j], pq.exclude_frames, radius);
      PseudoQueryObservation obs;
      if (!ObservePseudoQuery(*localiser, ids[j], excluded, cal.k, &obs, &error)) {
        std::cerr << kTool << error << "\n";
        return 1;
      }
      if (!quiet) {
        const PseudoQueryOutcome full =
            obs.outcomes.empty() ? PseudoQueryOutcome() : obs.outcomes.back();
        std::fprintf(
            stderr, "[%zu/%zu] %s r=%.2f S=%.3f full k: %s %.3f m %.2f deg\n", j + 1, ids.size(),
            obs.name.c_str(), radius, obs.score,
            IsReliable(cal, full) ? "reliable" : (full.localised ? "inaccurate" : "failed"),
            full.position_m, full.rotation_deg);
      }
      observations.push_back(std::move(obs));
    }
  }
  if (!observations_path.empty() &&
      !WriteObservationsCsv(observations_path, observations, &error)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }

  CalibrationResult result;
  if (!CalibrateThresholds(cal, observations, &result, &error)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }

  // Reliability against S: quartiles of the pseudo-queries' scores.
  std::vector<const PseudoQueryObservation*> sorted;
  for (const auto& o : observations) sorted.push_back(&o);
  std::sort(sorted.begin(), sorted.end(),
            [](const auto* a, const auto* b) { return a->score < b->score; });
  auto reliable_at = [&](const PseudoQueryObservation& o, int k) {
    if (o.outcomes.empty()) return false;
    return IsReliable(cal, o.outcomes[std::min<size_t>(k, o.outcomes.size()) - 1]);
  };
  std::printf("pseudo-queries: %zu in %.0f s; reliable = within %.2f m, %.1f deg\n",
              observations.size(), timer.ElapsedMs() / 1000, cal.max_position_m,
              cal.max_rotation_deg);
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

  if (dry_run) return 0;
  map.calibrated = result.thresholds;
  if (!WriteMap(out_path, map, &error)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }
  std::printf("wrote %s\n", out_path.c_str());
  return 0;
}
