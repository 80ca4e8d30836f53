<?xml version="1.0"?>
<package format="2">
  <name>air_hloc</name>
  <version>0.1.0</version>
  <description>
    AIR-HLoc: hierarchical visual relocalisation with an adaptive number of retrieved
    images, as a core C++ library, command-line tools and a roscpp node that publishes
    pose and map-&gt;odom corrections for a VIO stack.
  </description>
  <maintainer email="dev@air-hloc.invalid">air_hloc developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>

  <depend>roscpp</depend>
  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>sensor_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>tf2</depend>
  <depend>tf2_ros</depend>
  <depend>tf2_msgs</depend>
  <depend>cv_bridge</depend>
  <depend>image_transport</depend>
  <depend>diagnostic_updater</depend>
  <depend>rosbag</depend>
  <depend>visualization_msgs</depend>
  <depend>nodelet</depend>
  <depend>pluginlib</depend>
  <depend>xmlrpcpp</depend>
  <!-- System libraries, by their rosdep keys (Debian: libopencv-dev, libeigen3-dev,
       libceres-dev, libopenblas-dev, zlib1g-dev, libhdf5-dev, libssl-dev, libcli11-dev,
       libbenchmark-dev). -->
  <depend>libopencv-dev</depend>
  <depend>eigen</depend>
  <depend>libceres-dev</depend>
  <depend>boost</depend>
  <depend>libopenblas-dev</depend>
  <depend>zlib</depend>
  <depend>hdf5</depend>
  <depend>libssl-dev</depend>
  <build_depend>cli11</build_depend>
  <!-- Google Benchmark: air_hloc_matcher_bench (built only when found). -->
  <build_depend>benchmark</build_depend>

  <build_depend>message_generation</build_depend>
  <exec_depend>message_runtime</exec_depend>
  <!-- scripts/: wait_for_service.py (rosgraph), replay_report.py (rosbag's Python API,
       numpy), paper_eval.py (numpy, matplotlib). -->
  <exec_depend>rosgraph</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>rostest</test_depend>
  <test_depend>rosgraph_msgs</test_depend>
  <test_depend>gtest</test_depend>

  <export>
    <nodelet plugin="${prefix}/nodelet_plugins.xml"/>
  </export>
</package>
