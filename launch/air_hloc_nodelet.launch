<!-- air_hloc/AirHlocNodelet in a nodelet manager: next to a camera driver nodelet in the same
     manager, images arrive without a copy. Same parameters, topics and services as
     air_hloc.launch. Own manager (default), or an existing one:
     roslaunch air_hloc air_hloc_nodelet.launch map:=/path/to/scene.map manager:=camera_manager start_manager:=false -->
<launch>
  <arg name="map" doc="map file written by air_hloc_build_map"/>
  <arg name="config" default="$(find air_hloc)/config/air_hloc.yaml" doc="parameter file"/>
  <arg name="image" default="/camera/image_raw" doc="image topic (image_transport base topic)"/>
  <arg name="camera_info" default="/camera/camera_info" doc="camera_info topic"/>
  <arg name="image_transport" default="raw" doc="raw, compressed, ... (compressed works without a plugin)"/>
  <arg name="node_name" default="air_hloc"/>
  <arg name="manager" default="air_hloc_manager" doc="nodelet manager to load into"/>
  <arg name="start_manager" default="true" doc="start the manager here (false: it exists)"/>
  <arg name="output" default="screen"/>

  <node if="$(arg start_manager)" pkg="nodelet" type="nodelet" name="$(arg manager)"
        args="manager" output="$(arg output)"/>

  <node pkg="nodelet" type="nodelet" name="$(arg node_name)" output="$(arg output)"
        args="load air_hloc/AirHlocNodelet $(arg manager)">
    <rosparam file="$(arg config)" command="load"/>
    <param name="map_path" value="$(arg map)"/>
    <param name="image_transport" value="$(arg image_transport)"/>
    <remap from="image" to="$(arg image)"/>
    <remap from="camera_info" to="$(arg camera_info)"/>
  </node>
</launch>
