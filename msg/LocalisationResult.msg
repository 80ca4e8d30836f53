# One localisation attempt of the air_hloc node, for monitoring and evaluation.
std_msgs/Header header              # stamp of the image, frame_id = map frame
bool success
string message                      # why not localised, empty on success
geometry_msgs/PoseWithCovariance pose   # map_from_camera (optical frame), REP-103 covariance order
float64 score                       # AIR score S: mean cosine similarity of the top n retrievals
uint8 DIFFICULTY_EASY=0
uint8 DIFFICULTY_MEDIUM=1
uint8 DIFFICULTY_HARD=2
uint8 difficulty
uint32 k                            # images retrieved
uint32 k_star                       # images AIR chose to match
uint32 pairs_matched                # pairs actually matched (early exit may stop sooner)
int32[] retrieved_ids               # map image indices, best first
uint32 matches
uint32 inliers
float64 t_features_ms
float64 t_retrieval_ms
float64 t_matching_ms
float64 t_pose_ms
float64 delay_ms                    # image stamp to result publication
