<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!--
  ROS 2 package manifest of the gearbox_twin node, for a colcon workspace with colcon-ros-cargo
  and cargo-ament-build (build type ament_cargo). The message package is msg/ (gearbox_twin_msgs,
  ament_cmake + rosidl); colcon stops crawling at this manifest, so msg/ needs its own entry in
  src/. With a full Jazzy install (launch_scripts/colcon_build.sh does the same against the
  project's wheel venv):

    mkdir -p ws/src && ln -s /path/to/gearbox_twin ws/src/gearbox_twin
    ln -s /path/to/gearbox_twin/msg ws/src/gearbox_twin_msgs
    pip install colcon-common-extensions colcon-cargo colcon-ros-cargo cargo-ament-build
    cd ws && colcon build (passing cargo the release flag: docs/ros_node.md) && source install/setup.bash
    ros2 run gearbox_twin gearbox_twin_node          # or
    ros2 launch gearbox_twin gearbox_twin.launch.py

  Proven on the development machines (tests/interop/test_colcon_install.py): colcon builds both
  packages against the Jazzy wheels; the ament index finds them in the workspace; the node is
  installed at lib/gearbox_twin/gearbox_twin_node, where `ros2 run` looks, and starts from there
  with share/gearbox_twin/config/gearbox_twin_node.yaml; the launch file is installed in share.
  Not provable there (the wheels have no ros2 CLI and no `launch` package): running `ros2 run`
  and `ros2 launch` themselves.
  Note: the node's Rust crate does not link any ROS library (ros2-client is pure Rust), so
  the <depend>s below are run-time (message packages for peers) and build tool entries only.
-->
<package format="3">
  <name>gearbox_twin</name>
  <version>0.1.0</version>
  <description>Virtual gearbox vibration sensor: a nonlinear dynamic model of a herringbone star gearbox as a ROS 2 node (ros2-client / RustDDS).</description>
  <maintainer email="gearbox_twin@example.invalid">gearbox_twin developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>gearbox_twin_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
