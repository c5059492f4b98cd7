<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fpr_sim</name>
  <version>0.1.0</version>
  <description>The plant of the flying parallel robot: full 18-DoF multibody model (Pinocchio), integrator, disturbances, sensor noise and the simulator node.</description>
  <maintainer email="fpr@example.com">fpr maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every import is declared by its rosdep key; fpr_bringup/test/test_package_dependencies.py holds it. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>fpr_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <!-- and at build time: its share/fpr_control/cmake holds the recipe of the compiled plant step (setup.py) -->
  <depend>fpr_control</depend>
  <!-- Python libraries (rosdep keys; from PyPI in this workspace, see requirements.txt) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pymavlink-pip</exec_depend>
  <!-- Pinocchio: its Python module at run time, its C++ library and headers for the plant step
       (src/plant_step.cpp; see fpr_control's package.xml for the rest of the C++ tool chain) -->
  <depend>pinocchio</depend>
  <!-- the plant's compiled step (src/plant_step.cpp, built by setup.py with fpr_control's CMake recipe) -->
  <buildtool_depend>cmake</buildtool_depend>
  <buildtool_depend>pkg-config</buildtool_depend>
  <build_depend>pybind11-dev</build_depend>
  <build_depend>python3-dev</build_depend>
  <build_depend>eigen</build_depend>
  <exec_depend>python3-numba</exec_depend>
  <!-- fpr-sweep, fpr-tune: ray[tune] and pyarrow, pinned in requirements.txt (PyPI; no rosdep keys) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
