<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dragline_perception</name>
  <version>0.1.0</version>
  <description>
    Onboard stereo perception (DragNet detector, stereo matching and ranging) and offline DEM
    excavation simulation for walking draglines. Installs the Python packages
    dragline_perception (ROS 2 node) and dragline_sim (ROS-free simulation).
  </description>
  <maintainer email="dragline@example.com">dragline maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Live node: ROS 2 client library and the message packages it uses. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <!-- Numerics, vision and learning, as rosdep keys. torch, numba, xgboost, rosbags, mcap,
       trimesh and dask are not declared here: they are pinned in requirements.txt and
       installed with pip (make venv), like the rest of this package's environment. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-sklearn</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <!-- Tests: pytest; rosidl_adapter parses msg/*.msg; colcon builds the package. Lint is ruff
       (pinned in requirements.txt), not ament_flake8. -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>rosidl_adapter</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
