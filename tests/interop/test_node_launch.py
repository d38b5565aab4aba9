"""Packaging and launch: package.xml (ament_cargo) and msg/package.xml are valid format-3
manifests (catkin_pkg, as colcon reads them); the launch file is a launch_ros Node action of
gearbox_twin_node (checked structurally: the `launch` package is not installable here); and
the node accepts exactly the command line launch_ros generates for it (parameters written to
a temporary `/**: ros__parameters:` file, -r __node / __ns)."""

import ast
import os

from node_helpers import REPO, NodeProcess, unique_ns, wait_for_node


def test_manifests_are_valid_format_3(ros_venv):
    from catkin_pkg.package import parse_package

    node_pkg = parse_package(os.path.join(REPO, "package.xml"))
    assert node_pkg.name == "gearbox_twin"
    assert node_pkg.get_build_type() == "ament_cargo"
    assert "gearbox_twin_msgs" in {d.name for d in node_pkg.exec_depends}
    msg_pkg = parse_package(os.path.join(REPO, "msg", "package.xml"))
    assert msg_pkg.name == "gearbox_twin_msgs" and msg_pkg.get_build_type() == "ament_cmake"


def test_launch_file_declares_a_launch_ros_node():
    path = os.path.join(REPO, "launch_scripts", "gearbox_twin.launch.py")
    tree = ast.parse(open(path).read(), path)
    funcs = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in funcs
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "Node"]
    assert len(calls) == 1
    kw = {k.arg: k.value for k in calls[0].keywords}
    assert kw["package"].value == "gearbox_twin"
    assert kw["executable"].value == "gearbox_twin_node"
    assert kw["name"].value == "gearbox_twin"
    assert "parameters" in kw and "namespace" in kw
    imports = {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module == "launch_ros.actions" for a in n.names}
    assert "Node" in imports


def test_node_accepts_launch_ros_command_line(ros_venv, private_netns, rclpy_node, tmp_path):
    # launch_ros writes the dict parameters of a Node action to a temporary file like this:
    generated = tmp_path / "launch_params_abc.yaml"
    generated.write_text("/**:\n  ros__parameters:\n    time_mode: fast\n")
    ns = unique_ns("launch")
    gb = NodeProcess(
        ns,
        name="gearbox_twin",
        extra_args=["--params-file", str(generated), "--log-level", "info"],
    )
    try:
        assert wait_for_node(rclpy_node, ns), gb.log_text()[-2000:]
        assert "time_mode fast" in gb.log_text()
    finally:
        assert gb.stop() == 0
