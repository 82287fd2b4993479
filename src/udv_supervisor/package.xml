<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>udv_supervisor</name>
  <version>0.1.0</version>
  <description>Upper-level hybrid automaton (paper section 4.1) that selects the mode Q1-Q4, arbitrates slider commands and (de)activates the controllers; plus the udv command line: launcher, recorder, library loop.</description>
  <maintainer email="udv-stack@example.com">UDV stability stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>udv_model</exec_depend>
  <exec_depend>udv_msgs_py</exec_depend>
  <exec_depend>udv_steering_ctrl</exec_depend>
  <exec_depend>udv_sim_bridge</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
