<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fpr_bringup</name>
  <version>0.1.0</version>
  <description>Parameter YAML, launch scripts, MAVLink bridge node, recorder, and the demo of the flying parallel robot suite.</description>
  <maintainer email="fpr@example.com">fpr maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every import is declared by its rosdep key; test/test_package_dependencies.py holds it. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>fpr_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>fpr_control</exec_depend>
  <exec_depend>fpr_sim</exec_depend>
  <!-- Python libraries (rosdep keys; from PyPI in this workspace, see requirements.txt) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-pymavlink-pip</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- rosbags writes the recordings (rosdep/python.yaml: pip package rosbags) -->
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>rosidl_parser</test_depend>
  <test_depend>visualization_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
