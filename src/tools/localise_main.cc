// air_hloc_localise: batch localisation of query images against a map.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>

#include "air_hloc/dataset/hloc_io.h"
#include "air_hloc/dataset/seven_scenes.h"
#include "air_hloc/eval/localise_log.h"
#include "air_hloc/eval/metrics.h"
#include "air_hloc/localiser.h"
#include "air_hloc/map/map_file.h"
#include "air_hloc/util/file_util.h"
#include "air_hloc/util/timer.h"
#include "tool_util.h"

namespace {

constexpr char kTool[] = "air_hloc_localise: error: ";

struct Query {
  std::string name;
  std::string path;
  air_hloc::Camera camera;
  bool has_truth = false;
  air_hloc::Rigid3d cam_from_world;  // ground truth (--dataset only)
};

// A stand-in for a VIO prediction, for benchmarks only: the previous query frame's true
// pose (same sequence), moved by Gaussian noise of the given sigmas, with that noise as
// its covariance. The true motion since that frame is error the covariance does not
// hold, as a VIO's drift would be.
struct PriorSimulator {
  double sigma_position_m = 0;
  double sigma_rotation_deg = 0;
  std::mt19937 rng{7};

  air_hloc::PosePrior Predict(const air_hloc::Rigid3d& previous) {
    std::normal_distribution<double> n(0, 1);
    const double sr = sigma_rotation_deg * M_PI / 180;
    const Eigen::Vector3d dtheta(sr * n(rng), sr * n(rng), sr * n(rng));
    const Eigen::Vector3d dc(sigma_position_m * n(rng), sigma_position_m * n(rng),
                             sigma_position_m * n(rng));
    // world_from_cam = (Exp(dtheta) R_wc, c + dc), the covariance convention of refine.h.
    const Eigen::Quaterniond world_from_cam =
        Eigen::Quaterniond(Eigen::AngleAxisd(dtheta.norm(), dtheta.normalized())) *
        previous.rotation.inverse();
    const Eigen::Vector3d centre = air_hloc::ProjectionCenter(previous) + dc;
    air_hloc::PosePrior prior;
    prior.cam_from_world.rotation = world_from_cam.inverse();
    prior.cam_from_world.translation = -(prior.cam_from_world.rotation * centre);
    prior.covariance.setZero();
    for (int i = 0; i < 3; ++i) prior.covariance(i, i) = std::max(sr * sr, 1e-12);
    for (int i = 3; i < 6; ++i)
      prior.covariance(i, i) = std::max(sigma_position_m * sigma_position_m, 1e-12);
    return prior;
  }
};

// The sequence folder of a 7-Scenes name ("seq-05/frame-000012.color.jpg" -> "seq-05").
std::string SequenceOf(const std::string& name) { return name.substr(0, name.find('/')); }

}  // namespace

int main(int argc, char** argv) {
  using namespace air_hloc;
  CLI::App app{"Localise query images against an AIR-HLoc map."};
  std::string map_path, dataset, queries_path, images_root, out, log_path, mode = "air", preset;
  LocaliserOptions options;
  options.early_exit.enabled = true;
  bool no_calibrated = false, no_early_exit = false, no_escalate = false,
       no_escalate_unverified = false, no_guided = false, quiet = false;
  app.add_option("--map", map_path, "map file from air_hloc_build_map")->required();
  auto* ds = app.add_option("--dataset", dataset, "7-Scenes dataset: localise its TestSplit");
  auto* ql = app.add_option("--queries", queries_path, "hloc query list: name MODEL w h params");
  app.add_option("--images", images_root, "image root for --queries");
  ds->excludes(ql);
  app.add_option("--out", out, "results file (name qw qx qy qz tx ty tz)")->required();
  app.add_option("--log", log_path, "per-query CSV log");
  app.add_option("--mode", mode, "air or fixed")->capture_default_str();
  app.add_option("--k", options.air.k, "images retrieved")->capture_default_str();
  app.add_option("--preset", preset, "AIR thresholds: netvlad, netvlad_aachen, eigenplaces");
  auto* gl = app.add_option("--gamma-low", options.air.gamma_low, "AIR hard/medium threshold");
  auto* gh = app.add_option("--gamma-high", options.air.gamma_high, "AIR medium/easy threshold");
  app.add_option("--alpha", options.air.alpha, "k fraction for easy queries")
      ->capture_default_str();
  app.add_option("--beta", options.air.beta, "k fraction for medium queries")
      ->capture_default_str();
  app.add_option("--n", options.air.n, "retrievals averaged for the score")->capture_default_str();
  app.add_option("--min-inliers", options.min_inliers, "PnP inliers to count as localised")
      ->capture_default_str();
  app.add_option("--ratio", options.matcher.ratio, "Lowe ratio")->capture_default_str();
  app.add_option("--ransac-threshold", options.ransac.max_error, "RANSAC threshold (px)")
      ->capture_default_str();
  app.add_option("--ransac-iterations", options.ransac.max_iterations, "RANSAC iteration cap")
      ->capture_default_str();
  app.add_option("--ambiguity-ratio", options.ambiguity_ratio,
                 "reject a pose when a distinct second pose has this fraction of its inliers "
                 "(0: off)")
      ->capture_default_str();
  app.add_option("--min-distinct-support", options.min_distinct_support,
                 "distinctive inlier support needed to count as localised")
      ->capture_default_str();
  app.add_option("--min-confidence", options.min_confidence,
                 "pose confidence below which a query is not localised (0: off)")
      ->capture_default_str();
  app.add_option("--distinct-similarity", options.distinct_similarity,
                 "descriptor similarity above which query keypoints count as repeats")
      ->capture_default_str();
  app.add_flag("--no-calibrated", no_calibrated, "ignore the map's calibrated thresholds");
  app.add_flag("--no-early-exit", no_early_exit, "match all k* images");
  app.add_option("--early-exit-batch", options.early_exit.batch_size,
                 "images matched per early-exit step")
      ->capture_default_str();
  app.add_flag("--no-escalate", no_escalate,
               "AIR: never match the rest of the top k (implies --no-escalate-unverified)");
  app.add_flag("--no-escalate-unverified", no_escalate_unverified,
               "AIR + early exit: match the rest of the top k only when the k* images give no "
               "pose, not when they give an unverified one");
  app.add_flag(
      "--no-guided", no_guided,
      "AIR: no guided matching of the top-k images' 3D points before the final refinement");
  app.add_option("--guided-radius", options.guided.radius_px, "guided matching radius (px)")
      ->capture_default_str();
  app.add_option("--guided-ratio", options.guided.ratio, "guided matching Lowe ratio")
      ->capture_default_str();
  app.add_option("--threads", options.num_threads, "matching threads (0: all cores)")
      ->capture_default_str();
  MapLoadOptions load_options;
  bool no_map_checksum = false;
  app.add_flag("--map-mmap", load_options.memory_map,
               "memory-map the map instead of copying it (start-up and memory do not grow with "
               "the map's features; same results)");
  app.add_flag("--map-no-checksum", no_map_checksum,
               "skip the map's CRC check (with --map-mmap: start-up without reading the file; "
               "structure and 3D ids are still checked)");
  app.add_option("--local-model", options.backends.local_model,
                 "ONNX model of the map's local features (maps built with one; its SHA-256 "
                 "must be the map's)");
  app.add_option("--global-model", options.backends.global_model,
                 "ONNX model of the map's global descriptor (likewise)");
  app.add_option("--dnn-backend", options.backends.dnn.backend, "cv::dnn backend: opencv, cuda")
      ->capture_default_str();
  app.add_option("--dnn-target", options.backends.dnn.target,
                 "cv::dnn target: cpu, cuda, cuda_fp16")
      ->capture_default_str();
  bool no_trust = false;
  std::string covariance_out, sim_prior;
  app.add_flag("--no-trust", no_trust,
               "ignore the map's trust model (in-map score and covariance calibration)");
  app.add_option("--min-trust-score", options.trust.min_score,
                 "in-map score below which a pose is rejected (default: the map's)");
  app.add_option("--covariance-out", covariance_out,
                 "write the covariance of each localised query with a valid one");
  app.add_option("--sim-prior", sim_prior,
                 "benchmark: SIGMA_M,SIGMA_DEG: a simulated VIO prior from the previous query "
                 "frame's true pose plus noise (needs --dataset)");
  app.add_option("--prior-max-distance", options.prior.max_distance_m,
                 "prior: demote images farther than this (+3 sigma, m)")
      ->capture_default_str();
  app.add_option("--prior-max-angle", options.prior.max_angle_deg,
                 "prior: demote images whose axis is off by more (+3 sigma, deg)")
      ->capture_default_str();
  app.add_flag("--quiet", quiet, "no per-query output");
  CLI11_PARSE(app, argc, argv);
  load_options.verify_checksum = !no_map_checksum;

  if (dataset.empty() && queries_path.empty()) {
    std::cerr << kTool << "give --dataset DIR or --queries LIST --images ROOT\n";
    return 2;
  }
  if (!queries_path.empty() && images_root.empty()) {
    std::cerr << kTool << "--queries needs --images ROOT\n";
    return 2;
  }
  if (!RetrievalModeFromName(mode, &options.air.mode)) {
    std::cerr << kTool << "--mode '" << mode << "' is not air or fixed\n";
    return 2;
  }
  if (!preset.empty()) {
    const AirOptions keep = options.air;
    if (!ApplyAirPreset(preset, &options.air)) {
      std::cerr << kTool << "unknown --preset '" << preset << "'\n";
      return 2;
    }
    options.air.mode = keep.mode;
    options.air.k = keep.k;
    options.air.alpha = keep.alpha;
    options.air.beta = keep.beta;
    options.air.n = keep.n;
  }
  // Explicit thresholds win over the map's calibrated ones.
  options.use_calibrated_thresholds =
      !no_calibrated && preset.empty() && gl->count() == 0 && gh->count() == 0;
  options.early_exit.enabled = !no_early_exit;
  options.escalate_on_failure = !no_escalate;
  options.escalate_unverified = !no_escalate && !no_escalate_unverified;
  options.guided.enabled = !no_guided;
  options.trust.use_map_model = !no_trust;
  PriorSimulator simulator;
  const bool simulate_prior = !sim_prior.empty();
  if (simulate_prior) {
    char comma = 0;
    std::stringstream ss(sim_prior);
    if (!(ss >> simulator.sigma_position_m >> comma >> simulator.sigma_rotation_deg) ||
        comma != ',' || !(simulator.sigma_position_m >= 0) ||
        !(simulator.sigma_rotation_deg >= 0)) {
      std::cerr << kTool << "--sim-prior '" << sim_prior << "' is not SIGMA_M,SIGMA_DEG >= 0\n";
      return 2;
    }
    if (dataset.empty()) {
      std::cerr << kTool << "--sim-prior needs --dataset (ground truth)\n";
      return 2;
    }
  }

  std::string error;
  std::vector<Query> queries;
  if (!dataset.empty()) {
    PosedImageSet set;
    if (!ReadSevenScenes(dataset, Split::kTest, &set, &error)) {
      std::cerr << kTool << error << "\n";
      return 1;
    }
    for (const PosedImage& im : set.images)
      queries.push_back(
          {im.name, im.image_path, set.cameras[im.camera_id], true, im.cam_from_world});
  } else {
    std::vector<QueryEntry> entries;
    if (!ReadQueryList(queries_path, &entries, &error)) {
      std::cerr << kTool << error << "\n";
      return 1;
    }
    for (const QueryEntry& e : entries)
      queries.push_back({e.name, JoinPath(images_root, e.name), e.camera, false, Rigid3d()});
  }
  for (const Query& q : queries) {
    if (!FileExists(q.path)) {
      std::cerr << kTool << "query image " << q.path << " does not exist\n";
      return 1;
    }
  }

  Map map;
  std::unique_ptr<Localiser> localiser;
  double load_ms = 0;
  if (const int rc =
          LoadMapAndLocaliser(kTool, map_path, load_options, options, &map, &localiser, &load_ms))
    return rc;
  const std::string preset_warning = PresetWarning(preset, map.global_model);
  if (!preset_warning.empty())
    std::cerr << "air_hloc_localise: warning: " << preset_warning << "\n";
  const AirOptions& air = localiser->effective_air();
  {
    std::fprintf(stderr, "map: %d images, %zu points, loaded in %.0f ms%s; mode %s k=%d",
                 map.NumImages(), map.points3d.size(), load_ms,
                 map.IsMemoryMapped() ? " (memory-mapped)" : "", mode.c_str(), air.k);
    if (air.mode == RetrievalMode::kAir)
      std::fprintf(stderr, " gamma=(%.3f, %.3f)%s early_exit=%s escalate=%s guided=%s",
                   air.gamma_low, air.gamma_high,
                   options.use_calibrated_thresholds && map.calibrated.valid ? " (calibrated)" : "",
                   options.early_exit.enabled ? "on" : "off",
                   options.escalate_on_failure ? "on" : "off",
                   options.guided.enabled ? "on" : "off");
    std::fprintf(stderr, "\n");
  }

  std::vector<PoseResult> results;
  std::vector<PoseCovariance> covariances;
  std::vector<LocaliseLogRow> rows;
  std::vector<double> ratios, t1, t2, t3, t4, pairs;
  for (size_t i = 0; i < queries.size(); ++i) {
    const Query& q = queries[i];
    LocaliseLogRow row;
    row.name = q.name;
    const cv::Mat image = cv::imread(q.path, cv::IMREAD_COLOR);
    LocaliseOverrides overrides;
    if (simulate_prior && i > 0 && queries[i - 1].has_truth &&
        SequenceOf(queries[i - 1].name) == SequenceOf(q.name)) {
      overrides.prior = simulator.Predict(queries[i - 1].cam_from_world);
    }
    if (image.empty()) {
      row.result.message = "cannot read image " + q.path;
      std::cerr << "air_hloc_localise: warning: " << row.result.message << "\n";
    } else if (!localiser->Localise(image, q.camera, overrides, &row.result)) {
      std::cerr << "air_hloc_localise: warning: " << q.name << ": " << row.result.message << "\n";
    }
    const LocaliseResult& r = row.result;
    if (r.success) results.push_back({q.name, r.cam_from_world});
    if (r.success && r.covariance_valid) covariances.push_back({q.name, r.covariance});
    if (r.k > 0) ratios.push_back(static_cast<double>(r.k_star) / r.k);
    pairs.push_back(r.pairs_matched);
    t1.push_back(r.times.features_ms);
    t2.push_back(r.times.retrieval_ms);
    t3.push_back(r.times.matching_ms);
    t4.push_back(r.times.pose_ms);
    if (!quiet) {
      std::fprintf(stderr, "[%zu/%zu] %s S=%.3f %s k*=%d pairs=%d inliers=%d %s %.0f ms\n", i + 1,
                   queries.size(), q.name.c_str(), r.score, DifficultyName(r.difficulty).c_str(),
                   r.k_star, r.pairs_matched, r.num_inliers,
                   r.success ? "ok" : ("FAILED: " + r.message).c_str(), r.times.total_ms());
    }
    rows.push_back(std::move(row));
  }
  if (!WriteResults(out, results, &error) ||
      (!log_path.empty() && !WriteLocaliseLog(log_path, rows, &error)) ||
      (!covariance_out.empty() && !WriteCovariances(covariance_out, covariances, &error))) {
    std::cerr << kTool << error << "\n";
    return 1;
  }
  double mean_ratio = 0, mean_pairs = 0;
  for (double r : ratios) mean_ratio += r / ratios.size();
  for (double p : pairs) mean_pairs += p / pairs.size();
  std::printf("localised %zu / %zu queries; retrieved ratio k*/k %.3f; pairs matched %.2f\n",
              results.size(), queries.size(), mean_ratio, mean_pairs);
  std::printf("median ms: features %.1f, retrieval %.1f, matching %.1f, pose %.1f\n", Median(t1),
              Median(t2), Median(t3), Median(t4));
  return 0;
}
