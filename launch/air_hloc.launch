<!-- air_hloc_node with a map and a config: images in, ~pose, ~result and map->odom out.
     roslaunch air_hloc air_hloc.launch map:=/path/to/scene.map image:=/camera/image_raw [rviz:=true] -->
<launch>
  <arg name="map" doc="map file written by air_hloc_build_map"/>
  <arg name="config" default="$(find air_hloc)/config/air_hloc.yaml" doc="parameter file"/>
  <arg name="image" default="/camera/image_raw" doc="image topic (image_transport base topic)"/>
  <arg name="camera_info" default="/camera/camera_info" doc="camera_info topic"/>
  <arg name="image_transport" default="raw" doc="raw, compressed (works without a plugin), ... (plugins installed)"/>
  <arg name="node_name" default="air_hloc"/>
  <arg name="output" default="screen"/>
  <arg name="required" default="false" doc="end the launch when the node dies"/>
  <arg name="rviz" default="false" doc="also start rviz with rviz/air_hloc.rviz"/>
  <arg name="launch_prefix" default="" doc="run the node under this (gdb -ex run --args, nice -n 5, ...)"/>

  <node pkg="air_hloc" type="air_hloc_node" name="$(arg node_name)" output="$(arg output)"
        required="$(arg required)" launch-prefix="$(arg launch_prefix)">
    <rosparam file="$(arg config)" command="load"/>
    <param name="map_path" value="$(arg map)"/>
    <param name="image_transport" value="$(arg image_transport)"/>
    <remap from="image" to="$(arg image)"/>
    <remap from="camera_info" to="$(arg camera_info)"/>
  </node>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz"
        args="-d $(find air_hloc)/rviz/air_hloc.rviz"/>
</launch>
