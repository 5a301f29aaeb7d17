<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>neuroloop_nodes</name>
  <version>0.1.0</version>
  <description>NeuroLoop: fNIRS replay, decoder, sim, learner and recorder nodes over a ROS-free core.</description>
  <maintainer email="neuroloop@example.org">NeuroLoop developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>neuroloop_msgs</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
