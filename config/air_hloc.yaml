# Parameters of air_hloc_node (private namespace). Loaded by launch/air_hloc.launch; every
# value is checked at start-up and a bad one stops the node with one error line.
# Defaults below are the node's built-in defaults.

# --- map and frames ---------------------------------------------------------------------
# map_path: set by the launch file's `map` argument (a file from air_hloc_build_map).
map_mmap: true              # memory-map the map: start-up and memory do not grow with it
map_verify_checksum: true   # CRC over the whole map at start-up (false: faster start-up,
                            # a corrupted descriptor goes unnoticed; truncation still fails)
map_frame: map              # REP-105 frame the map (and ~pose) is in
odom_frame: odom            # the VIO's frame; the node broadcasts map_frame -> odom_frame
publish_tf: true            # false: only ~pose and ~result, no map->odom
transform_tolerance: 0.1    # s, map->odom is stamped this far ahead (lookups at "now" work)
tf_timeout: 0.1             # s, wait for odom->camera at the image stamp before giving up
tf_republish_rate: 20.0     # Hz, republication of the last correction (0: only on updates)
base_frame: base_link       # ~pose is map_from_base_link (base->camera from tf); "": the camera's

# --- gated corrections (docs/ros.md "Gated corrections") ---------------------------------
correction_dof: 6           # 6: full correction; 4: x, y, z, yaw (VIO roll/pitch kept; z-up map)
gate_probability: 0.999     # chi-square mass of the Mahalanobis gate around the predicted pose
correction_agreement_frames: 2   # consecutive agreeing out-of-gate poses that move map->odom
correction_agreement_min_seconds: 0.5  # ... spanning this long, away from an existing correction
first_correction_confidence: 0.995  # a first pose this confident corrects alone (>1: never)
vio_drift_rate: 0.02        # VIO position std per metre travelled since the last correction
vio_rotation_drift_rate: 0.002  # rad per metre travelled
gate_min_position_sigma: 0.05   # m, floor under a pose's position std in the gate
gate_min_rotation_sigma_deg: 0.5  # deg, floor under a pose's rotation std in the gate
correction_blend_time: 0.0  # s, blend small accepted changes of map->odom in (0: at once)

# --- scheduling -------------------------------------------------------------------------
max_rate: 0.0               # Hz, localise at most this often by image stamp (0: no limit;
                            # frames arriving while busy are dropped either way)
skip_hard_queries: false    # skip queries AIR rates hard while the VIO is healthy (the
                            # other queries then match all k* images: no early exit)
skip_hard_max_age: 5.0      # s, VIO counts as healthy this long after a correction
prior_retrieval: true       # re-rank retrieval by the pose the correction and VIO predict
prior_max_failures: 3       # this many failures in a row: retrieval is global again
relocalise_timeout: 5.0     # s, ~relocalise with no image waits this long for a frame
relocalise_max_k: 100       # largest k a ~relocalise call may ask for (larger: refused)
time_jump_threshold: 1.0    # s, a stamp this far before the newest is a clock jump back
                            # (looping bag): tf buffer and correction cleared; less: jitter

# --- rviz (docs/ros.md "Operator controls and rviz") -----------------------------------
map_points_max: 50000       # ~map_points (latched) carries at most this many map points (0: off)
map_camera_scale: 0.2       # m, depth of the map's camera frustums on ~map_cameras (0: off)

# --- retrieval and AIR (adaptive k) -----------------------------------------------------
mode: air                   # air: match the top k* <= k; fixed: match all k (HLoc)
k: 10                       # images retrieved
# The map's calibrated thresholds (air_hloc_calibrate) are used unless
# use_calibrated_thresholds is false or a preset or gamma_* is given (as in
# air_hloc_localise): thresholds you name are the ones you get, gamma_* over the preset.
use_calibrated_thresholds: true
preset: ""                  # threshold preset: netvlad, netvlad_aachen, eigenplaces, or ""
# gamma_low: 0.4            # S < gamma_low: hard (k* = k)
# gamma_high: 0.6           # S >= gamma_high: easy (k* = ceil(alpha k)); between: medium
alpha: 0.5                  # fraction of k matched for easy queries
beta: 0.7                   # fraction of k matched for medium queries
n: 3                        # retrievals averaged for the score S

# --- matching (feature extraction settings are stored in the map) -----------------------
ratio: 0.8                  # Lowe's ratio test (1: off)
mutual: true                # mutual nearest neighbours only
max_distance: 2.0           # descriptor distance cap (unit vectors: 0..2; 2: off)

# --- pose -------------------------------------------------------------------------------
ransac_max_error: 8.0       # px, PnP inlier threshold
ransac_confidence: 0.9999
ransac_min_iterations: 50
ransac_max_iterations: 10000
ransac_seed: 0              # RANSAC sampling seed (repeatable poses)
ransac_lo_min_inliers: 6    # local optimisation of new best models with this many inliers
min_inliers: 20             # fewer PnP inliers: not localised
refine_loss_scale: 1.0      # px, Cauchy loss of the refinement
refine_max_iterations: 50
compute_covariance: true    # pose covariance on ~pose (off: the "unknown" diagonal, never zeros)
early_exit: true            # match in rank order, stop at the first verified pose (AIR mode)
escalate_on_failure: true   # AIR: no pose from the k* images -> match the rest of the top k
escalate_unverified: true   # AIR + early exit: no verified pose by k* -> the rest of the top k too
escalation_depth: 2         # AIR: no pose from k images -> 2k (3: then 3k; 1: stop at k)
escalate_weak_beyond_k: false  # AIR: a weak pose at k goes beyond k too
escalate_untrusted: false  # AIR: a pose the map's trust model rejects escalates too
early_exit_min_inliers: 60  # a pose counts as verified with this many inliers...
early_exit_min_next_inlier_ratio: 0.3  # ...this fraction of the next image's matches agreeing
early_exit_min_next_agreeing: 12       # ...at least this many of them
early_exit_min_confidence: 0.75        # ...and this confidence (see below)
early_exit_batch_size: 2               # images matched per early-exit step (not the core count)
guided: true                # AIR: guided matching of the top-k images' 3D points, then refinement
guided_radius: 2.0          # px, search radius around each projected point
guided_ratio: 0.8           # Lowe ratio of a guided match
guided_min_similarity: 0.7  # descriptor similarity floor of a guided match
# --- confidence against repeated structure (pose/pose_confidence.h) -----------------------
distinct_similarity: 0.85   # query keypoints this similar are repeats of one pattern
distinct_min_separation: 8.0 # px, similar keypoints closer than this are one spot, not repeats
min_distinct_support: 4.0   # less distinctive support: not confident, not localised (0: off)
ambiguity_ratio: 0.7        # a second pose with this share of the support: not localised (0: off)
min_confidence: 0.5         # support / (support + runner-up + min support) below this: not localised
ambiguity_min_distance: 0.5 # m, how far apart two poses must be to compete
ambiguity_min_angle: 10.0   # deg, or this far turned
covisibility_clustering: false  # a pose per cluster of matched images sharing 3D points (hloc's localize_sfm)
covisibility_min_shared_points: 1  # images sharing this many 3D points are covisible
reextract: false            # a query not localised: extracted again with more keypoints, localised once more
reextract_max_keypoints: 8192  # that extraction's keypoint cap
reextract_contrast_scale: 0.5  # and its contrast threshold, times the map's
# --- trust model and prior (pose/trust_model.h, retrieval with the VIO's prediction) -------
trust_use_map_model: true   # the map's trust model: in-map score and covariance calibration
trust_min_score: -1.0       # in-map score below which a pose is rejected (< 0: the map's)
trust_plane_tolerance: 0.02 # m, inliers this close to a plane (or 1 % of depth) lie on it
trust_verify_chance_rate: 0.01  # a guided find verifies the predicted view above this chance rate's similarity
trust_predict_max_angle: 180.0  # deg, < 180: a missed map point is predicted only if seen within this of its mapping view
trust_prior_support: true   # a pose the trust model rejects is localised if it agrees with a tight VIO prediction
trust_prior_support_max_mahalanobis2: 16.81  # agreement: squared Mahalanobis distance under the prediction's covariance (chi2 6 DoF, 99 %)
trust_prior_support_max_sigma: 0.12          # m, only a prediction this tight (largest position sigma) supports
trust_prior_support_max_sigma_deg: 1.2       # deg, ...and this tight in rotation (4.1 sigma: 0.5 m, 5 deg)
prior_max_distance: 3.0     # m, images farther from the prediction (+3 sigma) are demoted
prior_max_angle: 60.0       # deg, images whose axis is off by more (+3 sigma) are demoted
num_threads: 0              # matching threads (0: all cores)
# --- learned backends (docs/onnx.md): only for maps built with ONNX models ------------------
local_model: ""             # the map's local-feature ONNX model (SHA-256 checked)
global_model: ""            # the map's global-descriptor ONNX model (SHA-256 checked)
dnn_engine: opencv          # ONNX engine: opencv (cv::dnn), onnxruntime (builds with it only)
dnn_backend: opencv         # cv::dnn backend: opencv, cuda (OpenCV built with CUDA)
dnn_target: cpu             # cpu, cuda, cuda_fp16
