<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pdsr_sim</name>
  <version>0.1.0</version>
  <description>Plant simulator of the PDSR on a variable-slope plane: Lagrangian model, slope profiles, plant_node and slope_scheduler_node.</description>
  <maintainer email="pdsr@example.org">pdsr developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>pdsr_msgs</exec_depend>
  <exec_depend>pdsr_common</exec_depend>
  <exec_depend>pdsr_driver</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
