<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pdsr_driver</name>
  <version>0.1.0</version>
  <description>The driver contract of the PDSR as code: a ROS-free driver core (lockstep stepper, realtime scheduler, command watchdog by state age, one-commander lock, bad-command rejection, actuator limits) and a thin rclpy node base that a robot driver (or the simulator) subclasses.</description>
  <maintainer email="pdsr@example.org">pdsr developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>pdsr_msgs</exec_depend>
  <exec_depend>pdsr_common</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
