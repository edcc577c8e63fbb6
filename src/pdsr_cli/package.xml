<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pdsr_cli</name>
  <version>0.1.0</version>
  <description>A `ros2` command for installs without ros2cli (the ROS 2 PyPI wheels): run, topic, node, param and bag verbs with the real CLI's syntax and output shape, on rclpy's graph API and pdsr_bag.</description>
  <maintainer email="pdsr@example.org">pdsr developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>pdsr_bag</exec_depend>
  <exec_depend>pdsr_common</exec_depend>
  <exec_depend>pdsr_viz</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
