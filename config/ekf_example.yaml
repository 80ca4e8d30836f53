# robot_localization example: an EKF in the map frame that fuses the VIO's odometry with
# air_hloc's ~pose (map_from_base_link, published only for poses the correction gate
# accepted, covariance never zero). Start it with
#   <node pkg="robot_localization" type="ekf_localization_node" name="ekf_map">
#     <rosparam command="load" file="$(find air_hloc)/config/ekf_example.yaml"/>
#   </node>
# and run air_hloc with publish_tf: false: this EKF then publishes map -> odom, and there
# must be only one publisher of that transform. Topic names are examples; remap to yours.
frequency: 30
two_d_mode: false
publish_tf: true
map_frame: map
odom_frame: odom
base_link_frame: base_link
world_frame: map            # fuse absolute poses in the map frame

# The VIO: velocities only, so that its drift does not fight the map poses.
odom0: /vio/odometry
odom0_config: [false, false, false,   # x, y, z
               false, false, false,   # roll, pitch, yaw
               true,  true,  true,    # vx, vy, vz
               true,  true,  true,    # vroll, vpitch, vyaw
               false, false, false]   # ax, ay, az
odom0_differential: false

# air_hloc: absolute pose of base_link in the map with its covariance.
pose0: /air_hloc/pose
pose0_config: [true,  true,  true,
               true,  true,  true,
               false, false, false,
               false, false, false,
               false, false, false]
pose0_differential: false
pose0_rejection_threshold: 5.0   # Mahalanobis, a second line of defence behind the gate
