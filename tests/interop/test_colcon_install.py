"""The colcon workspace build (launch_scripts/colcon_build.sh, run by tests/interop/run.sh before
the tests; its workspace is $GEARBOX_TWIN_COLCON_WS): what `colcon build` installed is what
`ros2 run` and `ros2 launch` need, and the installed node runs.

The wheels have no ros2 CLI, so the executable is found exactly the way `ros2 run PKG EXE`
(ros2run -> ros2pkg.api.get_executable_paths) finds it: the package prefix from the ament
index (ament_index_python.get_package_prefix), then the executable files in <prefix>/lib/<PKG>.
This runs with the environment of the workspace's install/setup.bash, as a user's shell has it.
"""

import json
import os
import subprocess

import pytest

from node_helpers import REPO, spin_until, unique_ns, wait_for_node

WS = os.environ.get("GEARBOX_TWIN_COLCON_WS")
UNDERLAY = os.path.join(REPO, "launch_scripts", "ros_env.sh")


@pytest.fixture(scope="module")
def ws_env():
    """os.environ after sourcing the underlay (launch_scripts/ros_env.sh, the wheel venv; a full
    install has /opt/ros/jazzy/setup.bash) and then `$WS/install/setup.bash`, as a user's shell
    does (fails when run.sh did not build the workspace)."""
    if not WS:
        pytest.fail("GEARBOX_TWIN_COLCON_WS is not set: run the interop tests with tests/interop/run.sh")
    setup = os.path.join(WS, "install", "setup.bash")
    assert os.path.isfile(setup), f"{setup} missing: launch_scripts/colcon_build.sh did not finish"
    out = subprocess.run(
        [
            "bash",
            "-c",
            f'source "{UNDERLAY}" && source "{setup}" && python3 -c "import json, os; print(json.dumps(dict(os.environ)))"',
        ],
        check=True,
        capture_output=True,
        text=True,
        timeout=60,
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def _in_ws_env(env, code):
    """stdout of `python3 -c code` in the workspace environment (its python3 is the venv's)."""
    r = subprocess.run(["python3", "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout.strip()


def ros2_run_executables(env, package):
    """{name: path} of what `ros2 run <package> <name>` can start (ros2pkg's rule)."""
    code = (
        "import json, os\n"
        "from ament_index_python.packages import get_package_prefix\n"
        f"d = os.path.join(get_package_prefix({package!r}), 'lib', {package!r})\n"
        "print(json.dumps({f: os.path.join(d, f) for f in sorted(os.listdir(d))"
        " if os.path.isfile(os.path.join(d, f)) and os.access(os.path.join(d, f), os.X_OK)}))\n"
    )
    return json.loads(_in_ws_env(env, code))


def test_ament_index_finds_both_packages_in_the_workspace(ws_env):
    code = (
        "from ament_index_python.packages import get_package_prefix, get_package_share_directory\n"
        "print(get_package_prefix('gearbox_twin')); print(get_package_prefix('gearbox_twin_msgs'))\n"
        "print(get_package_share_directory('gearbox_twin'))\n"
    )
    node_prefix, msgs_prefix, share = _in_ws_env(ws_env, code).splitlines()
    install = os.path.realpath(os.path.join(WS, "install"))
    assert os.path.realpath(node_prefix) == os.path.join(install, "gearbox_twin")
    # The workspace's own message package shadows the copy setup_ros_env.sh put in the venv.
    assert os.path.realpath(msgs_prefix) == os.path.join(install, "gearbox_twin_msgs")
    # What ros2 launch needs: the launch file and the parameter file in share/gearbox_twin.
    assert os.path.isfile(os.path.join(share, "launch_scripts", "gearbox_twin.launch.py"))
    assert os.path.isfile(os.path.join(share, "config", "gearbox_twin_node.yaml"))
    assert os.path.isfile(os.path.join(share, "package.xml"))


def test_workspace_message_package_is_the_one_python_imports(ws_env):
    path = _in_ws_env(ws_env, "import gearbox_twin_msgs.msg as m; print(m.__file__)")
    assert os.path.realpath(path).startswith(os.path.realpath(os.path.join(WS, "install", "gearbox_twin_msgs")))


def test_ros2_run_finds_and_starts_the_installed_node(ws_env, private_netns, rclpy_node):
    from gearbox_twin_msgs.msg import VibrationBatch

    from node_helpers import Collector

    exes = ros2_run_executables(ws_env, "gearbox_twin")
    assert "gearbox_twin_node" in exes, f"`ros2 run gearbox_twin` would offer only {sorted(exes)}"
    node_exe = exes["gearbox_twin_node"]
    # The installed binary is this repository's node: same command-line contract.
    ver = subprocess.run([node_exe, "--help"], env=ws_env, capture_output=True, text=True, timeout=30)
    assert ver.returncode == 0 and "--ros-args" in ver.stdout + ver.stderr

    share = _in_ws_env(
        ws_env,
        "from ament_index_python.packages import get_package_share_directory as g; print(g('gearbox_twin'))",
    )
    ns = unique_ns("colcon")
    vib = Collector(rclpy_node, VibrationBatch, f"{ns}/vibration")
    log_path = f"/tmp/gearbox_twin_colcon{ns.replace('/', '_')}.log"
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(
            [node_exe, "--ros-args", "-r", f"__ns:={ns}", "--params-file", os.path.join(share, "config", "gearbox_twin_node.yaml")],
            env=ws_env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        try:
            assert wait_for_node(rclpy_node, ns), open(log_path).read()[-2000:]
            assert spin_until(rclpy_node, lambda: len(vib.msgs) >= 3, 20.0), open(log_path).read()[-2000:]
            m = vib.msgs[-1]
            assert m.sample_rate_hz == 51200.0 and len(m.data) == m.samples_per_channel * len(m.channel_names)
        finally:
            proc.send_signal(2)
            try:
                rc = proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                rc = proc.wait(timeout=5)
    assert rc == 0, open(log_path).read()[-2000:]


def test_workspace_installs_the_offline_cli_of_this_repository(ws_env):
    import yaml

    from node_helpers import node_binary

    exes = ros2_run_executables(ws_env, "gearbox_twin")
    assert "gearbox_twin" in exes, "the offline CLI is installed beside the node"

    def config_of(exe):
        return subprocess.run([exe, "config"], capture_output=True, text=True, timeout=30, check=True).stdout

    installed = config_of(exes["gearbox_twin"])
    # The CLI the other interop tests run (tests/interop/run.sh exports it; else the one next
    # to the node binary, target/release).
    cli = os.environ.get("GEARBOX_TWIN_CLI_BIN") or os.path.join(os.path.dirname(node_binary()), "gearbox_twin")
    built = config_of(cli)
    assert installed == built
    assert yaml.safe_load(installed)["gears"]["sun_teeth"] == 48
