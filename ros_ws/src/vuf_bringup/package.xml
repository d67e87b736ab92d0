<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vuf_bringup</name>
  <version>0.1.0</version>
  <description>Orchestrator, scenarios, MCAP recorder, replay, analysis and figures, and the vuf command line.</description>
  <maintainer email="dev@vuf-force.invalid">vuf-force developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>vuf_msgs_py</exec_depend>
  <exec_depend>vuf_description</exec_depend>
  <exec_depend>vuf_arm_sim</exec_depend>
  <exec_depend>vuf_controller</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- From PyPI (no rosdep keys; the Dockerfile and requirements.lock install them):
       mcap, mcap-ros2-support, rosbags, zstandard, lz4 -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
