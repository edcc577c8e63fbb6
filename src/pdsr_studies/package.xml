<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pdsr_studies</name>
  <version>0.1.0</version>
  <description>Studies of the PDSR without ROS: the offline runner pdsr_offline (plant, slope and controller in one process), its Monte Carlo and sweep batches, the offline bag, the metrics and pdsr_plot (figures and metrics of bags and studies).</description>
  <maintainer email="pdsr@example.org">pdsr developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>pdsr_common</exec_depend>
  <exec_depend>pdsr_sim</exec_depend>
  <exec_depend>pdsr_control</exec_depend>
  <exec_depend>pdsr_driver</exec_depend>
  <!-- pdsr_bag: the bag writer of the offline runner (its bag option), the readers of pdsr_plot -->
  <exec_depend>pdsr_bag</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
