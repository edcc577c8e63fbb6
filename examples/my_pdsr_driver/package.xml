<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>my_pdsr_driver</name>
  <version>0.1.0</version>
  <description>Template of a pdsr robot driver package: a DriverNode subclass on a stand-in first-order plant; copy it and replace the plant by the robot's I/O (docs/driver-contract.md).</description>
  <maintainer email="you@example.org">you</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>pdsr_common</exec_depend>
  <exec_depend>pdsr_driver</exec_depend>
  <exec_depend>pdsr_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
