<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pdsr_viz</name>
  <version>0.1.0</version>
  <description>Live view of a pdsr graph or a bag: a Foxglove WebSocket server relaying every topic raw (CDR, ros2msg schemas), plus a 3D scene of the robot.</description>
  <maintainer email="pdsr@example.org">pdsr developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>pdsr_msgs</exec_depend>
  <exec_depend>pdsr_common</exec_depend>
  <!-- pdsr_bag: bag_io (the bag replay, the ros2msg schemas of the graph's types) -->
  <exec_depend>pdsr_bag</exec_depend>
  <!-- pdsr_sim: robot_parameters (the scene is drawn at the run's robot.shell_radius, robot.pendulum_length) -->
  <exec_depend>pdsr_sim</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- PyPI only (pinned in requirements.txt): foxglove-sdk -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
