<library path="lib/libair_hloc_nodelet">
  <class name="air_hloc/AirHlocNodelet" type="air_hloc::AirHlocNodelet"
         base_class_type="nodelet::Nodelet">
    <description>
      air_hloc's relocaliser as a nodelet: images from a camera driver nodelet in the same
      manager arrive without a copy. Same parameters, topics and services as air_hloc_node.
    </description>
  </class>
</library>
