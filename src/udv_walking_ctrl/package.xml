<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>udv_walking_ctrl</name>
  <version>0.1.0</version>
  <description>Walking stability controller (paper section 4.2 (1-3), 5.2): K-means stability grading, variable-universe fuzzy control and ADRC of the X and Y COM sliders.</description>
  <maintainer email="udv-stack@example.com">UDV stability stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>udv_model</exec_depend>
  <exec_depend>udv_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-sklearn</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
