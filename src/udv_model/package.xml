<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>udv_model</name>
  <version>0.1.0</version>
  <description>Physical model of the unmanned deformable vehicle: paper numbers, derived parameters, COM slider electromechanics, 2-DOF and single-track vehicle models, fuzzy inference engine. Pure numpy, no rclpy.</description>
  <maintainer email="udv-stack@example.com">UDV stability stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
