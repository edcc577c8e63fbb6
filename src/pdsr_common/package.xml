<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pdsr_common</name>
  <version>0.1.0</version>
  <description>Infrastructure shared by the pdsr nodes and by a robot driver: parameter specifications and their ROS declaration, the stream QoS, the spin loop, a node main() with one exit-code policy and a diagnostics helper. Depends on neither the controller nor the simulator.</description>
  <maintainer email="pdsr@example.org">pdsr developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>pdsr_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
