<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vuf_description</name>
  <version>0.1.0</version>
  <description>The arms (Kong &amp; Huang Table 2, UR5e) as one numpy-only description: model, URDF generator, per-arm start pose.</description>
  <maintainer email="dev@vuf-force.invalid">vuf-force developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>vuf_msgs_py</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
