<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fpr_control</name>
  <version>0.1.0</version>
  <description>Robot model used by control (reduced 9-DoF passive architecture), trajectory generation, the passive-architecture and sliding-mode attitude controllers, and their ROS 2 nodes.</description>
  <maintainer email="fpr@example.com">fpr maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every import is declared by its rosdep key; fpr_bringup/test/test_package_dependencies.py holds it. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>fpr_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <!-- imported through importlib where present (scene_messages: TF on a full install) -->
  <exec_depend>tf2_msgs</exec_depend>
  <!-- Python libraries (rosdep keys; from PyPI in this workspace, see requirements.txt) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- Pinocchio: its Python module at run time, its C++ library and headers for the bridge
       (src/pinocchio_bridge.cpp, built by setup.py through src/CMakeLists.txt: a CMake package,
       pkg-config, or the pip wheel pin) -->
  <depend>pinocchio</depend>
  <buildtool_depend>cmake</buildtool_depend>
  <buildtool_depend>pkg-config</buildtool_depend>
  <build_depend>pybind11-dev</build_depend>
  <build_depend>python3-dev</build_depend>
  <build_depend>eigen</build_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
