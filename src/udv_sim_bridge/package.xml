<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>udv_sim_bridge</name>
  <version>0.1.0</version>
  <description>Simulated plant standing in for the lower computer: vehicle, COM sliders, sensors with seeded noise, lockstep and real-time clocks; and the scenario driver.</description>
  <maintainer email="udv-stack@example.com">UDV stability stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>udv_model</exec_depend>
  <exec_depend>udv_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
