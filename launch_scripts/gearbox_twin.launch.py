"""ROS 2 launch file of gearbox_twin_node (for users with a full ROS 2 Jazzy install).

    ros2 launch gearbox_twin gearbox_twin.launch.py                      # one gearbox in /
    ros2 launch gearbox_twin gearbox_twin.launch.py namespace:=gb1 time_mode:=fast
    ros2 launch gearbox_twin gearbox_twin.launch.py params_file:=/path/to/my.yaml

launch_ros passes `--ros-args -r __node:=... -r __ns:=... --params-file ... -p ...`, which the
node parses (see crates/gearbox_twin_node/src/args.rs). The `launch` package is not installable from the wheels
here, so this file is checked for syntax and structure by tests/interop/test_node_launch.py,
not executed.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _default_params_file():
    try:
        from ament_index_python.packages import get_package_share_directory

        return os.path.join(get_package_share_directory("gearbox_twin"), "config", "gearbox_twin_node.yaml")
    except Exception:  # not installed: the file next to this one in the source tree
        return os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "config", "gearbox_twin_node.yaml")


def generate_launch_description():
    namespace = LaunchConfiguration("namespace")
    params_file = LaunchConfiguration("params_file")
    time_mode = LaunchConfiguration("time_mode")
    log_level = LaunchConfiguration("log_level")
    return LaunchDescription(
        [
            DeclareLaunchArgument("namespace", default_value="", description="namespace of the gearbox"),
            DeclareLaunchArgument("params_file", default_value=_default_params_file(), description="ROS parameter YAML"),
            DeclareLaunchArgument("time_mode", default_value="realtime", description="realtime | fast | external"),
            DeclareLaunchArgument("log_level", default_value="info", description="debug | info | warn | error"),
            Node(
                package="gearbox_twin",
                executable="gearbox_twin_node",
                name="gearbox_twin",
                namespace=namespace,
                output="screen",
                parameters=[params_file, {"time_mode": time_mode}],
                arguments=["--ros-args", "--log-level", log_level],
                emulate_tty=True,
            ),
        ]
    )
