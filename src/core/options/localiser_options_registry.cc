#include "air_hloc/options/localiser_options_registry.h"

namespace air_hloc {
namespace {

void RegisterAir(AirOptions* air, std::string* preset, bool* use_calibrated, OptionRegistry* r) {
  r->AddCustom("mode",
               OptionValue(std::string(air->mode == RetrievalMode::kFixed ? "fixed" : "air")),
               "air: match the top k* <= k retrieved images; fixed: match all k (HLoc)",
               [air](const OptionValue& v, std::string* e) {
                 if (RetrievalModeFromName(std::get<std::string>(v), &air->mode)) return true;
                 *e = "unknown mode '" + std::get<std::string>(v) + "' (air or fixed)";
                 return false;
               });
  r->Add("k", &air->k, "images retrieved").Min(1);
  r->Add("preset", preset,
         "AIR thresholds: netvlad, netvlad_aachen, eigenplaces (turns the map's calibrated "
         "ones off)");
  r->Add("gamma_low", &air->gamma_low,
         "AIR hard/medium threshold on S (given: the map's calibrated ones are off)")
      .Min(-1)
      .Max(1);
  r->Add("gamma_high", &air->gamma_high,
         "AIR medium/easy threshold on S (given: the map's calibrated ones are off)")
      .Min(-1)
      .Max(1);
  r->Add("alpha", &air->alpha, "fraction of k matched for easy queries").Min(0, kOpen).Max(1);
  r->Add("beta", &air->beta, "fraction of k matched for medium queries").Min(0, kOpen).Max(1);
  r->Add("n", &air->n, "retrievals averaged for the score S").Min(1);
  r->Add("use_calibrated_thresholds", use_calibrated,
         "use the map's calibrated thresholds unless a preset or gamma_* is given")
      .cli_aliases = {"!--no-calibrated"};
}

void RegisterMatching(MatcherOptions* matcher, RansacOptions* ransac, OptionRegistry* r) {
  r->Add("ratio", &matcher->ratio, "Lowe's ratio test (1: off)").Min(0, kOpen).Max(1);
  r->Add("mutual", &matcher->mutual, "mutual nearest neighbours only");
  r->Add("max_distance", &matcher->max_distance, "descriptor distance cap (unit vectors: 2 is off)")
      .Min(0, kOpen)
      .Max(2);
  r->Add("ransac_max_error", &ransac->max_error, "PnP RANSAC inlier threshold (px)")
      .Min(0, kOpen)
      .cli_aliases = {"--ransac-threshold"};
  r->Add("ransac_confidence", &ransac->confidence, "RANSAC stopping confidence")
      .Min(0, kOpen)
      .Max(1, kOpen);
  r->Add("ransac_min_iterations", &ransac->min_iterations, "RANSAC iterations at least").Min(0);
  r->Add("ransac_max_iterations", &ransac->max_iterations, "RANSAC iteration cap")
      .Min(1)
      .cli_aliases = {"--ransac-iterations"};
  r->Add("ransac_lo_min_inliers", &ransac->lo_min_inliers,
         "local optimisation runs on new best models with this many inliers");
  // An int: seeds up to 2^31 - 1 are plenty for repeatable runs.
  r->AddCustom("ransac_seed", OptionValue(static_cast<int>(ransac->seed)),
               "seed of RANSAC's sampling (each query's runs are repeatable)",
               [ransac](const OptionValue& v, std::string*) {
                 ransac->seed = static_cast<uint64_t>(std::get<int>(v));
                 return true;
               })
      .Min(0);
}

void RegisterRefinement(PoseRefinementOptions* refine, OptionRegistry* r) {
  r->Add("refine_loss_scale", &refine->loss_scale, "Cauchy loss scale of the refinement (px)")
      .Min(0, kOpen);
  r->Add("refine_max_iterations", &refine->max_num_iterations, "refinement iteration cap").Min(1);
  r->Add("compute_covariance", &refine->compute_covariance,
         "pose covariance (off: the \"unknown\" diagonal, never zeros)");
}

void RegisterSchedule(LocaliserOptions* o, OptionRegistry* r) {
  EarlyExitOptions* ee = &o->early_exit;
  r->Add("early_exit", &ee->enabled, "AIR: match in rank order, stop at the first verified pose")
      .cli_aliases = {"!--no-early-exit"};
  r->Add("escalate_on_failure", &o->escalate_on_failure,
         "AIR: no pose from the k* images -> match the rest of the top k")
      .cli_aliases = {"!--no-escalate"};
  r->Add("escalate_unverified", &o->escalate_unverified,
         "AIR + early exit: no verified pose by k* -> match the rest of the top k too")
      .cli_aliases = {"!--no-escalate-unverified"};
  r->Add("escalation_depth", &o->escalation_depth,
         "AIR: no pose from k images -> 2k, then 3k, ... up to this many times k (1: stop at "
         "k)")
      .Min(1)
      .Max(100);
  r->Add("escalate_weak_beyond_k", &o->escalate_weak_beyond_k,
         "AIR: a weak pose at k (below early exit's inlier and confidence bar) goes beyond k "
         "too");
  r->Add("escalate_untrusted", &o->escalate_untrusted,
         "AIR: a pose the map's trust model rejects counts as no pose for escalation (to k "
         "and beyond k)");
  r->Add("early_exit_min_inliers", &ee->min_inliers,
         "early exit: a pose counts as verified with this many inliers...")
      .Min(4);
  r->Add("early_exit_min_next_inlier_ratio", &ee->min_next_inlier_ratio,
         "...this fraction of the next image's correspondences agreeing...")
      .Min(0)
      .Max(1);
  r->Add("early_exit_min_next_agreeing", &ee->min_next_agreeing, "...at least this many...").Min(0);
  r->Add("early_exit_min_confidence", &ee->min_confidence, "...and this pose confidence")
      .Min(0)
      .Max(1);
  r->Add("early_exit_batch_size", &ee->batch_size,
         "images matched per early-exit step (fixed, so results do not depend on the cores)")
      .Min(1)
      .cli_aliases = {"--early-exit-batch"};
}

void RegisterGuided(GuidedMatchingOptions* guided, OptionRegistry* r) {
  r->Add("guided", &guided->enabled,
         "AIR: guided matching of the top-k images' 3D points before the final refinement")
      .cli_aliases = {"!--no-guided"};
  r->Add("guided_radius", &guided->radius_px, "guided matching search radius (px)").Min(0, kOpen);
  r->Add("guided_ratio", &guided->ratio, "guided matching Lowe ratio").Min(0, kOpen).Max(1);
  r->Add("guided_min_similarity", &guided->min_similarity,
         "guided matching descriptor similarity floor")
      .Min(-1)
      .Max(1);
}

void RegisterConfidence(PoseConfidenceOptions* c, OptionRegistry* r) {
  r->Add("min_inliers", &c->min_inliers, "fewer PnP inliers: not localised").Min(4);
  r->Add("distinct_similarity", &c->distinct_similarity,
         "query keypoints this similar are repeats of one pattern")
      .Min(-1, kOpen)
      .Max(1);
  r->Add("distinct_min_separation", &c->min_separation_px,
         "px, similar keypoints closer than this are one spot, not repeats")
      .Min(0);
  r->Add("min_distinct_support", &c->min_distinct_support,
         "less distinctive support: not confident, not localised (0: off)")
      .Min(0);
  r->Add("ambiguity_ratio", &c->ambiguity_ratio,
         "a competing pose with this share of the support: not localised (0: off)")
      .Min(0)
      .Max(1);
  r->Add("min_confidence", &c->min_confidence, "pose confidence below this: not localised (0: off)")
      .Min(0)
      .Max(1, kOpen);
  r->Add("ambiguity_min_distance", &c->ambiguity_min_distance,
         "m, how far apart two poses must be to compete")
      .Min(0);
  r->Add("ambiguity_min_angle", &c->ambiguity_min_angle, "deg, or this far turned").Min(0);
}

void RegisterCovisibility(CovisibilityOptions* c, OptionRegistry* r) {
  r->Add("covisibility_clustering", &c->enabled,
         "a pose per cluster of matched images sharing 3D points, the best kept (hloc's "
         "localize_sfm); off: one pose from all pairs");
  r->Add("covisibility_min_shared_points", &c->min_shared_points,
         "images sharing this many 3D points are covisible")
      .Min(1);
}

void RegisterReextract(ReextractOptions* x, OptionRegistry* r) {
  r->Add("reextract", &x->enabled,
         "a query not localised is extracted again with more keypoints and localised once "
         "more (SIFT maps)");
  r->Add("reextract_max_keypoints", &x->max_keypoints, "the second extraction's keypoint cap")
      .Min(1);
  r->Add("reextract_contrast_scale", &x->contrast_scale,
         "the second extraction's contrast threshold: the map's times this")
      .Min(0, kOpen)
      .Max(1);
}

void RegisterTrustAndPrior(TrustOptions* trust, PriorRetrievalOptions* prior, OptionRegistry* r) {
  r->Add("trust_use_map_model", &trust->use_map_model,
         "use the map's trust model (in-map score and covariance calibration)")
      .cli_aliases = {"!--no-trust"};
  r->Add("trust_min_score", &trust->min_score,
         "in-map score below which a pose is rejected (< 0: the map's)")
      .Max(1)
      .cli_aliases = {"--min-trust-score"};
  r->Add("trust_plane_tolerance", &trust->plane_tolerance_m,
         "m, inliers this close to a plane (or 1 % of their depth) lie on it")
      .Min(0);
  r->Add("trust_verify_chance_rate", &trust->verify_chance_rate,
         "a guided find verifies the predicted view only above the similarity this "
         "fraction of the map's pairs of different points reaches")
      .Min(0, kOpen)
      .Max(1, kOpen);
  r->Add("trust_predict_max_angle", &trust->predict_max_angle_deg,
         "deg, a point the inliers miss is predicted only if the query sees it within this "
         "angle of its mapping image's view")
      .Min(0, kOpen)
      .Max(180);
  r->Add("trust_prior_support", &trust->prior_support,
         "a pose the trust model rejects is localised when it agrees with a tight VIO prior")
      .cli_aliases = {"!--no-prior-support"};
  r->Add("trust_prior_support_max_mahalanobis2", &trust->prior_support_max_mahalanobis2,
         "agreement: squared Mahalanobis distance from the prior at most this")
      .Min(0, kOpen);
  r->Add("trust_prior_support_max_sigma", &trust->prior_support_max_sigma_m,
         "m, only a prior whose largest position sigma is at most this supports a pose")
      .Min(0, kOpen);
  r->Add("trust_prior_support_max_sigma_deg", &trust->prior_support_max_sigma_deg,
         "deg, ...and whose largest rotation sigma is at most this")
      .Min(0, kOpen)
      .Max(180);
  r->Add("prior_max_distance", &prior->max_distance_m,
         "prior: demote images farther than this (+3 sigma, m)")
      .Min(0);
  r->Add("prior_max_angle", &prior->max_angle_deg,
         "prior: demote images whose axis is off by more (+3 sigma, deg)")
      .Min(0)
      .Max(180);
}

void RegisterBackends(LocaliserOptions* o, OptionRegistry* r) {
  r->Add("num_threads", &o->num_threads, "matching threads (0: all cores)").Min(0).cli_aliases = {
      "--threads"};
  r->Add("local_model", &o->backends.local_model,
         "ONNX model of the map's local features (maps built with one; SHA-256 checked)");
  r->Add("global_model", &o->backends.global_model,
         "ONNX model of the map's global descriptor (likewise)");
  DnnOptions* dnn = &o->backends.dnn;
  r->AddCustom("dnn_engine", OptionValue(dnn->engine),
               "ONNX engine: opencv (cv::dnn), onnxruntime (builds with ONNX Runtime only)",
               [dnn](const OptionValue& v, std::string* e) {
                 const std::string& name = std::get<std::string>(v);
                 if (IsDnnEngineName(name)) {
                   dnn->engine = name;
                   return true;
                 }
                 *e = "unknown engine '" + name + "' (opencv or onnxruntime)";
                 return false;
               });
  r->Add("dnn_backend", &o->backends.dnn.backend, "cv::dnn backend: opencv, cuda");
  r->Add("dnn_target", &o->backends.dnn.target, "cv::dnn target: cpu, cuda, cuda_fp16");
}

}  // namespace

void RegisterLocaliserOptions(LocaliserOptions* options, std::string* preset,
                              OptionRegistry* registry) {
  RegisterAir(&options->air, preset, &options->use_calibrated_thresholds, registry);
  RegisterMatching(&options->matcher, &options->ransac, registry);
  RegisterRefinement(&options->refine, registry);
  RegisterSchedule(options, registry);
  RegisterGuided(&options->guided, registry);
  RegisterConfidence(&options->confidence, registry);
  RegisterCovisibility(&options->covisibility, registry);
  RegisterReextract(&options->reextract, registry);
  RegisterTrustAndPrior(&options->trust, &options->prior, registry);
  RegisterBackends(options, registry);
}

void RegisterMapLoadOptions(bool* memory_map, bool* verify_checksum, OptionRegistry* registry) {
  registry->Add("map_mmap", memory_map,
                "memory-map the map instead of copying it (start-up and memory do not grow "
                "with the map's features; same results)");
  registry
      ->Add("map_verify_checksum", verify_checksum,
            "CRC over the whole map at load (false: with map_mmap, start-up without reading "
            "the file; structure and 3D ids are still checked)")
      .cli_aliases = {"!--map-no-checksum"};
}

bool ResolveAirOptions(const std::string& preset, bool gamma_low_given, bool gamma_high_given,
                       LocaliserOptions* options, std::string* error) {
  if (!preset.empty()) {
    AirOptions from_preset = options->air;
    if (!ApplyAirPreset(preset, &from_preset)) {
      if (error) *error = "unknown preset '" + preset + "' (netvlad, netvlad_aachen, eigenplaces)";
      return false;
    }
    if (!gamma_low_given) options->air.gamma_low = from_preset.gamma_low;
    if (!gamma_high_given) options->air.gamma_high = from_preset.gamma_high;
  }
  if (!preset.empty() || gamma_low_given || gamma_high_given) {
    options->use_calibrated_thresholds = false;
  }
  return true;
}

bool ResolveAirOptions(const OptionRegistry& registry, const std::string& preset,
                       LocaliserOptions* options, std::string* error) {
  // No escalation means none at all, unless escalate_unverified is asked for by name.
  if (!options->escalate_on_failure && !registry.IsSet("escalate_unverified"))
    options->escalate_unverified = false;
  return ResolveAirOptions(preset, registry.IsSet("gamma_low"), registry.IsSet("gamma_high"),
                           options, error);
}

}  // namespace air_hloc
