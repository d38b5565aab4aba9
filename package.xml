<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!--
  ROS 2 package manifest of the gearbox_twin node, for a colcon workspace with colcon-ros-cargo
  and cargo-ament-build (build type ament_cargo). The message package is msg/ (gearbox_twin_msgs,
  ament_cmake + rosidl). With a full Jazzy install:

    mkdir -p ws/src && ln -s /path/to/gearbox_twin ws/src/
    cd ws && pip install colcon-cargo colcon-ros-cargo && cargo install cargo-ament-build
    colcon build && source install/setup.bash
    ros2 run gearbox_twin gearbox_twin_node          # or
    ros2 launch gearbox_twin gearbox_twin.launch.py

  What could NOT be proven on the development machines (no ros2 CLI, no colcon-ros-cargo
  workspace with a sourced Jazzy underlay; see README): that colcon build of this manifest
  succeeds end to end, that `ros2 run` / `ros2 launch` find the installed executable and
  launch file. What is proven: the message package builds with cmake against the Jazzy wheels
  (launch_scripts/setup_ros_env.sh) and rclpy uses it; the node's command line is the one
  launch_ros produces (tests/interop/test_node_graph.py, src/ros/args.rs); this manifest is
  well-formed format 3 (tests/interop/test_node_launch.py).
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
