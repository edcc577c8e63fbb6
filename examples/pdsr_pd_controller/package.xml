<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pdsr_pd_controller</name>
  <version>0.1.0</version>
  <description>Worked example of a pdsr controller plug-in: PD with gravity compensation, registered as controller 'pd_example' (docs/controllers.md).</description>
  <maintainer email="pdsr@example.org">pdsr developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>pdsr_common</exec_depend>
  <exec_depend>pdsr_control</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
