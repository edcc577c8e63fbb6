<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pdsr_bag</name>
  <version>0.1.0</version>
  <description>Record every topic to rosbag2 MCAP bags, replay, inspect and repair them.</description>
  <maintainer email="pdsr@example.org">pdsr developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>pdsr_msgs</exec_depend>
  <exec_depend>pdsr_common</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- PyPI only (pinned in requirements-python.txt): rosbags, mcap, mcap-ros2-support -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
