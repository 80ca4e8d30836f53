<!-- Replays a bag (from air_hloc_make_bag or a robot) through air_hloc_node on simulated
     time. The bag starts once the node has loaded its map.
     roslaunch air_hloc replay.launch bag:=/path/demo.bag map:=/path/demo.map rate:=0.5 -->
<launch>
  <arg name="bag" doc="bag with /camera/image_raw, /camera/camera_info, /tf, /tf_static"/>
  <arg name="map" doc="map file written by air_hloc_build_map"/>
  <arg name="config" default="$(find air_hloc)/config/air_hloc.yaml"/>
  <arg name="rate" default="1.0" doc="playback rate (rosbag play -r)"/>
  <arg name="play_args" default="" doc="more rosbag play options, e.g. --loop (the node resets
                                        when the stamps jump back)"/>
  <arg name="record" default="" doc="if set: record tf, results and ground truth to this bag"/>
  <arg name="required" default="true" doc="end the launch when the bag (or the node) ends"/>
  <arg name="node_name" default="air_hloc"/>
  <arg name="output" default="screen"/>
  <arg name="ready_timeout" default="300" doc="s to wait for the node's map to load"/>
  <arg name="play_delay" default="1.0" doc="s between advertising and playing, so that every
                                          subscriber is connected before the first message"/>

  <param name="use_sim_time" value="true"/>

  <include file="$(find air_hloc)/launch/air_hloc.launch">
    <arg name="map" value="$(arg map)"/>
    <arg name="config" value="$(arg config)"/>
    <arg name="node_name" value="$(arg node_name)"/>
    <arg name="output" value="$(arg output)"/>
    <arg name="required" value="$(arg required)"/>
  </include>

  <node pkg="rosbag" type="play" name="player" required="$(arg required)" output="$(arg output)"
        args="--clock --hz=1000 --quiet -d $(arg play_delay) -r $(arg rate) $(arg play_args) $(arg bag)"
        launch-prefix="$(find air_hloc)/scripts/wait_for_service.py /$(arg node_name)/relocalise $(arg ready_timeout) --"/>

  <node if="$(eval record != '')" pkg="rosbag" type="record" name="recorder"
        args="-O $(arg record) /tf /tf_static /$(arg node_name)/result /$(arg node_name)/pose /ground_truth/camera_pose /diagnostics"/>
</launch>
