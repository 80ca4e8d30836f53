# One localisation attempt of the air_hloc node, for monitoring and evaluation.
std_msgs/Header header              # stamp of the image, frame_id = map frame
string child_frame_id               # the camera's (optical) frame, from the image header
bool success
string message                      # why not localised, empty on success
bool corrected                      # map->odom now follows this pose (status accepted)
geometry_msgs/PoseWithCovariance pose   # map_from_camera (optical frame), REP-103 covariance order
bool covariance_valid               # false: pose.covariance is the "unknown" diagonal (docs/ros.md)
# What the correction gate made of this frame. Only accepted poses reach ~pose and map->odom.
uint8 STATUS_REJECTED=0             # not localised, or no VIO pose to gate against
uint8 STATUS_CANDIDATE=1            # localised, but outside the gate (or no correction yet): held
uint8 STATUS_ACCEPTED=2
uint8 status
string status_reason                # why (gate distance, candidates agreeing, ...)
float64 gate_mahalanobis2           # squared Mahalanobis distance to the predicted pose (-1: none)
float64 score                       # AIR score S: mean cosine similarity of the top n retrievals
uint8 DIFFICULTY_EASY=0
uint8 DIFFICULTY_MEDIUM=1
uint8 DIFFICULTY_HARD=2
uint8 difficulty
uint32 k                            # images retrieved
uint32 k_star                       # images AIR chose to match
uint32 pairs_matched                # pairs actually matched (early exit may stop sooner)
int32[] retrieved_ids               # map image indices, best first
float32[] retrieved_similarities    # their cosine similarities to the query
bool prior_used                     # retrieval re-ranked by the VIO's predicted pose (prior_retrieval)
uint32 prior_demoted                # retrieved images that prior moved behind the others
float64 prior_mahalanobis2          # squared Mahalanobis distance of the pose from the VIO's prediction (-1: none)
bool prior_supported                # the trust model rejected the pose; its agreement with a tight prediction localised it (trust_prior_support)
uint32 matches                      # 2D-2D matches over the matched pairs
uint32 correspondences              # 2D-3D correspondences given to PnP
uint32 inliers                      # PnP RANSAC inliers
uint32 runner_up_inliers            # inliers of the best competing pose (0: none)
float64 distinct_support            # distinctive support of the pose (repeated structure)
float64 confidence                  # support / (support + runner-up's + minimum), in [0, 1)
float64 t_features_ms
float64 t_retrieval_ms
float64 t_matching_ms
float64 t_pose_ms
float64 delay_ms                    # image stamp to result publication (ROS time)
