<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uw_arm</name>
  <version>0.1.0</version>
  <description>
    Simulation of an undersea serial arm (the Kim and Choi paper's arm, or any arm
    from an arm file or a URDF): an ocean environment node (currents and waves), a plant
    node integrating the arm's hydrodynamic dynamics, an adaptive-robust controller node,
    and a recorder that writes runs to MCAP bags; every topic relative, so a namespace
    moves a whole graph.
  </description>
  <maintainer email="maintainer@example.com">uw_arm maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every run and test dependency. rosdep keys where rosdistro has one
       (rosdep install, README); the ones it has none for are marked "pip" and
       come with one pip install (README, "From a colcon workspace"). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <!-- Pinocchio's ROS package brings its Python bindings (import pinocchio; pip: pin) -->
  <exec_depend>pinocchio</exec_depend>
  <!-- a rosdep key of pip type: rosdep installs it with pip -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- pip: mcap (bags), dask[distributed] (uwarm sweep on dask): no rosdep key -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <!-- pip: pymcap-cli (a bag's check), colcon-common-extensions (the colcon build test),
       ruff, mypy (test.sh): no rosdep key -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
