// air_hloc_sweep: the evaluation sweep of the paper (issue 4). For every test query it
// extracts features and retrieves once, matches the top max(k) images once, and then
// evaluates every setting from the cached matches:
//   hloc k    the pose from the top k images (HLoc's fixed k),
//   air k     AIR's k* <= k from the score S, the pose from the top k*,
//   air_ee k  AIR with the localiser's early exit,
//   air_plus k  AIR with early exit, escalation and guided matching (air_hloc_localise's
//               default),
// each AIR setting through Localiser::RunMatchSchedule (and PolishPose) on the cached
// matches.
// Because EstimatePose is deterministic (seeded RANSAC), a setting evaluated from cached
// matches gives the pose Localiser::Localise would give; the timing pass runs the real
// Localise per setting and reports any disagreement with the emulation.
// A grid of hand-picked (gamma_low, gamma_high) pairs is evaluated the same way at one k,
// next to the calibrated pair, for the paper's rule and the default one.
// Outputs (OUTDIR): runs.csv, pairs.csv, grid.csv, timing.csv, sweep_meta.csv.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <unordered_set>

#include "air_hloc/dataset/seven_scenes.h"
#include "air_hloc/eval/localise_log.h"
#include "air_hloc/eval/metrics.h"
#include "air_hloc/features/matcher.h"
#include "air_hloc/localiser.h"
#include "air_hloc/map/map_file.h"
#include "air_hloc/util/file_util.h"
#include "air_hloc/util/parallel.h"
#include "air_hloc/util/text_parse.h"
#include "air_hloc/util/timer.h"
#include "tool_util.h"

namespace {

using namespace air_hloc;

constexpr char kTool[] = "air_hloc_sweep: error: ";
constexpr double kInf = std::numeric_limits<double>::infinity();

bool ParseKList(const std::string& text, std::vector<int>* ks, std::string* error) {
  ks->clear();
  std::stringstream ss(text);
  std::string token;
  while (std::getline(ss, token, ',')) {
    int k = 0;
    if (!ParseInt(token, &k) || k < 1) {
      *error = "bad k '" + token + "' in '" + text + "' (need positive integers, comma-separated)";
      return false;
    }
    ks->push_back(k);
  }
  if (ks->empty()) {
    *error = "empty k list";
    return false;
  }
  std::sort(ks->begin(), ks->end());
  ks->erase(std::unique(ks->begin(), ks->end()), ks->end());
  return true;
}

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

// Poses from the top j cached pairs, memoised: EstimatePose is deterministic.
class PoseCache {
 public:
  PoseCache(const Localiser& localiser, const LocalFeatures& query, const Camera& camera,
            const std::vector<PairMatches>& pairs)
      : localiser_(localiser), query_(query), camera_(camera), pairs_(pairs) {}

  const LocaliseResult& Get(int j) {
    auto it = cache_.find(j);
    if (it != cache_.end()) return it->second;
    LocaliseResult r;
    const std::vector<PairMatches> prefix(pairs_.begin(), pairs_.begin() + j);
    localiser_.EstimatePose(query_, camera_, prefix, &r);
    return cache_.emplace(j, std::move(r)).first->second;
  }

 private:
  const Localiser& localiser_;
  const LocalFeatures& query_;
  const Camera& camera_;
  const std::vector<PairMatches>& pairs_;
  std::map<int, LocaliseResult> cache_;
};

// The localiser options of one setting: hloc is plain HLoc; air is the paper's rule;
// air_ee adds early exit; air_plus adds escalation and guided matching too
// (air_hloc_localise's default).
LocaliserOptions SettingOptions(const LocaliserOptions& base, const AirOptions& air,
                                const std::string& method, int k) {
  LocaliserOptions o = base;
  o.air = air;
  o.air.k = k;
  o.air.mode = method == "hloc" ? RetrievalMode::kFixed : RetrievalMode::kAir;
  o.use_calibrated_thresholds = false;  // air already holds the thresholds in effect
  o.early_exit.enabled = method == "air_ee" || method == "air_plus";
  o.escalate_on_failure = method == "air_plus";
  o.escalate_unverified = method == "air_plus";
  o.guided.enabled = method == "air_plus";
  return o;
}

struct Query {
  PosedImage image;
  Camera camera;
};

struct Setting {
  std::string method;  // hloc, air, air_ee, air_plus
  int k;
};

// A hand-picked threshold pair, evaluated at one k against the calibrated one.
struct GridSetting {
  std::string method;  // air or air_plus
  double gamma_low, gamma_high;
  std::unique_ptr<Localiser> localiser;
};

// What the sweep found for one (query, setting), to compare with the real Localise.
struct Emulated {
  int k_star = 0;
  int pairs_matched = 0;
  bool success = false;
  Rigid3d cam_from_world;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"AIR-HLoc evaluation sweep over k (HLoc, AIR, AIR + early exit)."};
  std::string map_path, dataset, out_dir, hloc_ks_text = "1,2,3,4,5,10,20,30",
                                          air_ks_text = "4,5,10,20,30";
  LocaliserOptions base;
  base.num_threads = 1;
  int timing_queries = -1, max_queries = 0, grid_k = 10;
  std::string grid_text = "0.1,0.15,0.2,0.25,0.3,0.35,0.4,0.45,0.5";
  bool quiet = false;
  app.add_option("--map", map_path, "map file from air_hloc_build_map")->required();
  app.add_option("--dataset", dataset, "7-Scenes dataset: its TestSplit are the queries")
      ->required();
  app.add_option("--out", out_dir, "output folder (created)")->required();
  app.add_option("--hloc-ks", hloc_ks_text, "HLoc's fixed k values")->capture_default_str();
  app.add_option("--air-ks", air_ks_text, "AIR's k values")->capture_default_str();
  auto* gl = app.add_option("--gamma-low", base.air.gamma_low, "AIR hard/medium threshold");
  auto* gh = app.add_option("--gamma-high", base.air.gamma_high, "AIR medium/easy threshold");
  app.add_option("--alpha", base.air.alpha, "k fraction for easy queries")->capture_default_str();
  app.add_option("--beta", base.air.beta, "k fraction for medium queries")->capture_default_str();
  app.add_option("--n", base.air.n, "retrievals averaged for the score")->capture_default_str();
  app.add_option("--min-inliers", base.confidence.min_inliers, "PnP inliers to count as localised")
      ->capture_default_str();
  app.add_option("--timing-queries", timing_queries,
                 "queries (evenly spread) timed with the real Localise per setting; -1: all")
      ->capture_default_str();
  app.add_option("--grid-gammas", grid_text,
                 "hand-picked thresholds: every gamma_low <= gamma_high pair from this list is "
                 "evaluated at --grid-k against the calibrated pair (grid.csv); empty: none")
      ->capture_default_str();
  app.add_option("--grid-k", grid_k, "k of the threshold grid")->capture_default_str();
  app.add_option("--max-queries", max_queries, "only the first N queries (0: all), for trials")
      ->capture_default_str();
  app.add_option("--threads", base.num_threads, "matching threads (timings are per setting)")
      ->capture_default_str();
  app.add_flag("--quiet", quiet, "no per-query output");
  CLI11_PARSE(app, argc, argv);

  std::string error;
  std::vector<int> hloc_ks, air_ks;
  if (!ParseKList(hloc_ks_text, &hloc_ks, &error) || !ParseKList(air_ks_text, &air_ks, &error)) {
    std::cerr << kTool << error << "\n";
    return 2;
  }
  std::vector<double> grid_gammas;
  {
    std::stringstream ss(grid_text);
    std::string token;
    while (std::getline(ss, token, ',')) {
      double v = 0;
      if (!ParseDouble(token, &v)) {
        std::cerr << kTool << "bad --grid-gammas value '" << token << "'\n";
        return 2;
      }
      grid_gammas.push_back(v);
    }
    std::sort(grid_gammas.begin(), grid_gammas.end());
  }
  if (grid_k < 1) {
    std::cerr << kTool << "--grid-k must be >= 1\n";
    return 2;
  }
  if ((gl->count() == 0) != (gh->count() == 0)) {
    std::cerr << kTool << "give both --gamma-low and --gamma-high, or neither\n";
    return 2;
  }
  base.air.mode = RetrievalMode::kAir;
  base.use_calibrated_thresholds = gl->count() == 0;
  base.early_exit.enabled = false;

  PosedImageSet set;
  if (!ReadSevenScenes(dataset, Split::kTest, &set, &error)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }
  std::vector<Query> queries;
  for (const PosedImage& im : set.images) {
    if (!im.has_pose) {
      std::cerr << kTool << "test frame " << im.name << " has no ground-truth pose\n";
      return 1;
    }
    queries.push_back({im, set.cameras[im.camera_id]});
  }
  if (max_queries > 0 && static_cast<int>(queries.size()) > max_queries)
    queries.resize(max_queries);
  if (queries.empty()) {
    std::cerr << kTool << "no test queries in " << dataset << "\n";
    return 1;
  }
  if (!MakeDirectories(out_dir, &error)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }

  Map map;
  std::unique_ptr<Localiser> localiser;
  if (const int rc = LoadMapAndLocaliser(kTool, map_path, MapLoadOptions(), base, &map, &localiser))
    return rc;
  const AirOptions air = localiser->effective_air();
  const bool calibrated = base.use_calibrated_thresholds && map.calibrated.valid;
  const int max_k = std::max(hloc_ks.back(), air_ks.back());
  if (!quiet) {
    std::fprintf(stderr,
                 "map: %d images; %zu queries; gamma=(%.4f, %.4f)%s alpha=%.2f beta=%.2f n=%d; "
                 "matching the top %d per query\n",
                 map.NumImages(), queries.size(), air.gamma_low, air.gamma_high,
                 calibrated ? " (calibrated)" : "", air.alpha, air.beta, air.n, max_k);
  }

  std::vector<Setting> settings;
  for (int k : hloc_ks) settings.push_back({"hloc", k});
  for (int k : air_ks) settings.push_back({"air", k});
  for (int k : air_ks) settings.push_back({"air_ee", k});
  for (int k : air_ks) settings.push_back({"air_plus", k});
  // One localiser per setting (the map is shared): the sweep runs each setting's matching
  // schedule on cached matches, the timing pass runs its real Localise.
  std::vector<std::unique_ptr<Localiser>> setting_localisers;
  for (const Setting& s : settings) {
    setting_localisers.push_back(
        std::make_unique<Localiser>(map, SettingOptions(base, air, s.method, s.k)));
  }

  // The threshold grid: every gamma_low <= gamma_high from the list, for the paper's rule
  // and for the default one, next to the thresholds in effect (calibrated or given).
  std::vector<GridSetting> grid;
  if (!grid_gammas.empty()) {
    for (const char* method : {"air", "air_plus"}) {
      std::vector<std::pair<double, double>> pairs = {{air.gamma_low, air.gamma_high}};
      for (size_t i = 0; i < grid_gammas.size(); ++i)
        for (size_t j = i; j < grid_gammas.size(); ++j)
          pairs.emplace_back(grid_gammas[i], grid_gammas[j]);
      for (const auto& [gl_value, gh_value] : pairs) {
        AirOptions a = air;
        a.gamma_low = gl_value;
        a.gamma_high = gh_value;
        grid.push_back({method, gl_value, gh_value,
                        std::make_unique<Localiser>(map, SettingOptions(base, a, method, grid_k))});
      }
    }
  }
  std::string grid_csv =
      "query,method,gamma_low,gamma_high,k,k_star,pairs_matched,success,ate_m,are_deg\n";

  std::string runs =
      "query,condition,method,k,k_star,pairs_matched,success,ate_m,are_deg,score,difficulty,"
      "inliers,correspondences,distance_to_map_m,emulated_matching_ms\n";
  std::string pairs_csv =
      "query,rank,image,similarity,num_matches,num_query_keypoints,match_ratio,"
      "num_2d3d,gt_inliers,image_distance_m,match_ms\n";
  std::map<std::pair<int, int>, Emulated> emulated;  // (query, setting)
  Timer total_timer;

  for (size_t qi = 0; qi < queries.size(); ++qi) {
    const Query& q = queries[qi];
    const Rigid3d& gt = q.image.cam_from_world;
    const std::string qname = CsvQuote(q.image.name);
    const std::string prefix = qname + "," + CsvQuote(q.image.condition) + ",";
    LocalFeatures features;
    Eigen::VectorXf global;
    bool ok = false;
    const cv::Mat image = cv::imread(q.image.image_path, cv::IMREAD_COLOR);
    if (image.empty()) {
      error = "cannot read image " + q.image.image_path;
    } else if (image.cols != q.camera.width || image.rows != q.camera.height) {
      error = "image size does not match the camera";
    } else {
      ok = localiser->ExtractQuery(image, &features, &global, &error);
    }
    if (!ok) {
      // Counted as a failure of every setting.
      std::cerr << "air_hloc_sweep: warning: " << q.image.name << ": " << error << "\n";
      for (size_t si = 0; si < settings.size(); ++si) {
        runs += prefix + settings[si].method + "," + std::to_string(settings[si].k) +
                ",0,0,0,inf,inf,0,hard,0,0," + Num(q.image.distance_to_map_m) + ",0\n";
        emulated[{static_cast<int>(qi), static_cast<int>(si)}] = Emulated();
      }
      continue;
    }
    const std::vector<RetrievalHit> hits = localiser->Retrieve(global);
    const AirDecision class_decision = localiser->Decide(hits, air);
    const int num_pairs = std::min<int>(max_k, static_cast<int>(hits.size()));
    const bool enough_keypoints = features.size() >= base.confidence.min_inliers;

    // Match each of the top num_pairs images once, timing each pair.
    std::vector<PairMatches> pairs;
    std::vector<double> match_ms;
    if (enough_keypoints) {
      for (int r = 0; r < num_pairs; ++r) {
        Timer t;
        std::vector<PairMatches> one;
        localiser->MatchPairs(features, {hits[r].image_idx}, &one);
        match_ms.push_back(t.ElapsedMs());
        pairs.push_back(std::move(one[0]));
      }
    }
    for (size_t r = 0; r < pairs.size(); ++r) {
      const MapImage& db = map.images[pairs[r].image_idx];
      int num_2d3d = 0;
      const int gt_inliers = localiser->CountAgreeing(features, q.camera, pairs[r], gt, &num_2d3d);
      const double dist = (ProjectionCenter(db.cam_from_world) - ProjectionCenter(gt)).norm();
      const int m = static_cast<int>(pairs[r].matches.size());
      pairs_csv += qname + "," + std::to_string(r + 1) + "," + CsvQuote(db.name) + "," +
                   Num(hits[r].similarity) + "," + std::to_string(m) + "," +
                   std::to_string(features.size()) + "," +
                   Num(features.size() > 0 ? static_cast<double>(m) / features.size() : 0) + "," +
                   std::to_string(num_2d3d) + "," + std::to_string(gt_inliers) + "," + Num(dist) +
                   "," + Num(match_ms[r]) + "\n";
    }

    PoseCache cache(*localiser, features, q.camera, pairs);
    std::vector<int> hits_ids;
    for (const RetrievalHit& hit : hits) hits_ids.push_back(hit.image_idx);
    LocaliseResult polished;
    LocaliseResult no_keypoints;
    no_keypoints.message = "too few query keypoints";
    // One setting on the cached matches: the schedule, then guided matching if enabled.
    auto evaluate = [&](const Localiser& setting, const AirDecision& d, int* pairs_matched,
                        double* ms) -> const LocaliseResult* {
      *pairs_matched = 0;
      *ms = 0;
      if (!enough_keypoints || d.k_star == 0) return &no_keypoints;
      // Every pair is cached already: matching is a no-op, poses come from the cache.
      const MatchSchedule schedule = setting.RunMatchSchedule(
          features, q.camera, d, pairs, [](int) {},
          [&](int n) -> const LocaliseResult& { return cache.Get(n); });
      *pairs_matched = schedule.pairs_used;
      for (int i = 0; i < *pairs_matched; ++i) *ms += match_ms[i];
      const LocaliseResult* r = &cache.Get(*pairs_matched);
      if (setting.options().guided.enabled && r->success) {
        polished = *r;
        polished.times = StageTimes();
        setting.PolishPose(
            features, q.camera, std::vector<int>(hits_ids.begin(), hits_ids.begin() + d.k),
            std::vector<PairMatches>(pairs.begin(), pairs.begin() + *pairs_matched), &polished);
        *ms += polished.times.matching_ms;
        r = &polished;
      }
      return r;
    };
    for (size_t si = 0; si < settings.size(); ++si) {
      const Setting& s = settings[si];
      const AirDecision d = setting_localisers[si]->Decide(hits);
      int pairs_matched = 0;
      double ms = 0;
      const LocaliseResult* r = evaluate(*setting_localisers[si], d, &pairs_matched, &ms);
      const double ate = r->success ? PositionErrorMeters(gt, r->cam_from_world) : kInf;
      const double are = r->success ? RotationErrorDegrees(gt, r->cam_from_world) : kInf;
      runs += prefix + s.method + "," + std::to_string(s.k) + "," + std::to_string(d.k_star) + "," +
              std::to_string(pairs_matched) + "," + (r->success ? "1," : "0,") + Num(ate) + "," +
              Num(are) + "," + Num(d.score) + "," + DifficultyName(class_decision.difficulty) +
              "," + std::to_string(r->num_inliers) + "," + std::to_string(r->num_correspondences) +
              "," + Num(q.image.distance_to_map_m) + "," + Num(ms) + "\n";
      emulated[{static_cast<int>(qi), static_cast<int>(si)}] = {d.k_star, pairs_matched, r->success,
                                                                r->cam_from_world};
    }
    for (const GridSetting& g : grid) {
      const AirDecision d = g.localiser->Decide(hits);
      int pairs_matched = 0;
      double ms = 0;
      const LocaliseResult* r = evaluate(*g.localiser, d, &pairs_matched, &ms);
      grid_csv += qname + "," + g.method + "," + Num(g.gamma_low) + "," + Num(g.gamma_high) + "," +
                  std::to_string(d.k) + "," + std::to_string(d.k_star) + "," +
                  std::to_string(pairs_matched) + "," + (r->success ? "1," : "0,") +
                  Num(r->success ? PositionErrorMeters(gt, r->cam_from_world) : kInf) + "," +
                  Num(r->success ? RotationErrorDegrees(gt, r->cam_from_world) : kInf) + "\n";
    }
    if (!quiet) {
      const LocaliseResult& full = cache.Get(std::min<int>(10, static_cast<int>(pairs.size())));
      std::fprintf(stderr, "[%zu/%zu] %s S=%.3f %s; hloc k=10: %s %.3f m\n", qi + 1, queries.size(),
                   q.image.name.c_str(), class_decision.score,
                   DifficultyName(class_decision.difficulty).c_str(),
                   full.success ? "ok" : "FAILED",
                   full.success ? PositionErrorMeters(gt, full.cam_from_world) : kInf);
    }
  }
  if ((!grid.empty() && !WriteFileAtomically(JoinPath(out_dir, "grid.csv"), grid_csv, &error)) ||
      !WriteFileAtomically(JoinPath(out_dir, "runs.csv"), runs, &error) ||
      !WriteFileAtomically(JoinPath(out_dir, "pairs.csv"), pairs_csv, &error)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }
  const double sweep_s = total_timer.ElapsedMs() / 1000;

  // Timing: the real Localise per setting, on an evenly spread subset of the queries.
  const int num_timed = timing_queries < 0
                            ? static_cast<int>(queries.size())
                            : std::min<int>(timing_queries, static_cast<int>(queries.size()));
  std::string timing =
      "query,method,k,k_star,pairs_matched,success,features_ms,retrieval_ms,matching_ms,"
      "pose_ms,total_ms,agrees_with_sweep\n";
  int mismatches = 0, compared = 0;
  Timer timing_timer;
  for (int t = 0; t < num_timed; ++t) {
    const int qi =
        static_cast<int>((static_cast<long>(2 * t + 1) * queries.size()) / (2L * num_timed));
    const Query& q = queries[qi];
    const cv::Mat image = cv::imread(q.image.image_path, cv::IMREAD_COLOR);
    if (image.empty()) continue;
    for (size_t si = 0; si < settings.size(); ++si) {
      LocaliseResult r;
      if (!setting_localisers[si]->Localise(image, q.camera, &r)) continue;
      const Emulated& e = emulated[{qi, static_cast<int>(si)}];
      // Same decision, same pairs, same outcome and (up to float noise) the same pose.
      bool agrees =
          e.k_star == r.k_star && e.pairs_matched == r.pairs_matched && e.success == r.success;
      if (agrees && r.success)
        agrees = PositionErrorMeters(e.cam_from_world, r.cam_from_world) < 1e-6;
      ++compared;
      if (!agrees) {
        ++mismatches;
        std::fprintf(stderr,
                     "air_hloc_sweep: warning: %s %s k=%d: Localise gives k*=%d pairs=%d "
                     "success=%d, the sweep k*=%d pairs=%d success=%d\n",
                     q.image.name.c_str(), settings[si].method.c_str(), settings[si].k, r.k_star,
                     r.pairs_matched, r.success, e.k_star, e.pairs_matched, e.success);
      }
      timing += CsvQuote(q.image.name) + "," + settings[si].method + "," +
                std::to_string(settings[si].k) + "," + std::to_string(r.k_star) + "," +
                std::to_string(r.pairs_matched) + "," + (r.success ? "1," : "0,") +
                Num(r.times.features_ms) + "," + Num(r.times.retrieval_ms) + "," +
                Num(r.times.matching_ms) + "," + Num(r.times.pose_ms) + "," +
                Num(r.times.total_ms()) + "," + (agrees ? "1" : "0") + "\n";
    }
    if (!quiet) std::fprintf(stderr, "timing [%d/%d] %s\n", t + 1, num_timed, q.image.name.c_str());
  }
  const double timing_s = timing_timer.ElapsedMs() / 1000;

  auto join = [](const std::vector<int>& v) {
    std::string s;
    for (size_t i = 0; i < v.size(); ++i) s += (i ? ";" : "") + std::to_string(v[i]);
    return s;
  };
  std::string meta = "key,value\n";
  meta += "map," + CsvQuote(map_path) + "\n";
  meta += "dataset," + CsvQuote(dataset) + "\n";
  meta += "map_images," + std::to_string(map.NumImages()) + "\n";
  meta += "queries," + std::to_string(queries.size()) + "\n";
  meta += "gamma_low," + Num(air.gamma_low) + "\n";
  meta += "gamma_high," + Num(air.gamma_high) + "\n";
  meta += std::string("thresholds,") +
          (calibrated    ? "calibrated"
           : gl->count() ? "given"
                         : "default") +
          "\n";
  meta +=
      "alpha," + Num(air.alpha) + "\nbeta," + Num(air.beta) + "\nn," + std::to_string(air.n) + "\n";
  meta += "hloc_ks," + join(hloc_ks) + "\nair_ks," + join(air_ks) + "\n";
  meta += "min_inliers," + std::to_string(base.confidence.min_inliers) + "\n";
  meta += "early_exit_min_inliers," + std::to_string(base.early_exit.min_inliers) + "\n";
  meta += "early_exit_min_next_inlier_ratio," + Num(base.early_exit.min_next_inlier_ratio) + "\n";
  meta +=
      "early_exit_min_next_agreeing," + std::to_string(base.early_exit.min_next_agreeing) + "\n";
  meta += "early_exit_batch_size," + std::to_string(base.early_exit.batch_size) + "\n";
  meta += "threads," + std::to_string(base.num_threads) + "\n";
  meta += "timing_queries," + std::to_string(num_timed) + "\n";
  meta += "timing_compared," + std::to_string(compared) + "\n";
  meta += "timing_mismatches," + std::to_string(mismatches) + "\n";
  meta += "sweep_seconds," + Num(sweep_s) + "\ntiming_seconds," + Num(timing_s) + "\n";
  if (!WriteFileAtomically(JoinPath(out_dir, "timing.csv"), timing, &error) ||
      !WriteFileAtomically(JoinPath(out_dir, "sweep_meta.csv"), meta, &error)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }
  std::printf(
      "swept %zu queries x %zu settings in %.0f s; timed %d queries in %.0f s; "
      "%d of %d timed runs disagree with the sweep\n",
      queries.size(), settings.size(), sweep_s, num_timed, timing_s, mismatches, compared);
  return 0;
}
