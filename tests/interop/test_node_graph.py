"""gearbox_twin_node on a real ROS 2 Jazzy graph: rclpy sees the node, its topics with their
types, its services and parameter services; namespaces, remaps, node renames and
ROS_DOMAIN_ID behave as in rcl; SIGINT and SIGTERM end it cleanly (exit 0)."""

import signal

import pytest

from node_helpers import NodeProcess, spin_until, unique_ns, wait_for_node

EXPECTED_TOPICS = {
    "vibration": "gearbox_twin_msgs/msg/VibrationBatch",
    "mesh_forces": "gearbox_twin_msgs/msg/MeshForceBatch",
    "bearing_forces": "gearbox_twin_msgs/msg/BearingForceBatch",
    "load_sharing": "gearbox_twin_msgs/msg/LoadSharing",
    "energies": "gearbox_twin_msgs/msg/Energies",
    "joint_states": "sensor_msgs/msg/JointState",
    "input_speed": "std_msgs/msg/Float64",
    "load_torque": "std_msgs/msg/Float64",
}


@pytest.fixture(scope="module")
def gb(ros_venv, private_netns):
    ns = unique_ns("graph")
    node = NodeProcess(ns)
    yield node
    assert node.stop() == 0, node.log_text()[-3000:]


def _topics(node):
    return {name: types for name, types in node.get_topic_names_and_types()}


def test_node_and_topics_are_visible_with_types(rclpy_node, gb):
    assert wait_for_node(rclpy_node, gb.namespace), gb.log_text()[-2000:]
    want = {gb.topic(k): v for k, v in EXPECTED_TOPICS.items()}
    want["/diagnostics"] = "diagnostic_msgs/msg/DiagnosticArray"
    want["/rosout"] = "rcl_interfaces/msg/Log"

    def all_there():
        t = _topics(rclpy_node)
        return all(v in t.get(k, []) for k, v in want.items())

    assert spin_until(rclpy_node, all_there, 15.0), _topics(rclpy_node)


def test_services_are_visible(rclpy_node, gb):
    want = {
        f"{gb.fq_name}/reset": "std_srvs/srv/Trigger",
        f"{gb.fq_name}/pause": "std_srvs/srv/SetBool",
        f"{gb.fq_name}/set_parameters": "rcl_interfaces/srv/SetParameters",
        f"{gb.fq_name}/get_parameters": "rcl_interfaces/srv/GetParameters",
        f"{gb.fq_name}/list_parameters": "rcl_interfaces/srv/ListParameters",
    }

    def all_there():
        s = dict(rclpy_node.get_service_names_and_types())
        return all(v in s.get(k, []) for k, v in want.items())

    assert spin_until(rclpy_node, all_there, 15.0), dict(rclpy_node.get_service_names_and_types())


def test_remaps_and_node_rename(rclpy_node, ros_venv):
    ns = unique_ns("remap")
    node = NodeProcess(ns, name="gb_renamed", extra_args=["-r", "vibration:=/elsewhere/vib", "-r", "energies:=en"])
    try:
        assert wait_for_node(rclpy_node, ns, "gb_renamed"), node.log_text()[-2000:]

        def there():
            t = _topics(rclpy_node)
            return (
                "gearbox_twin_msgs/msg/VibrationBatch" in t.get("/elsewhere/vib", [])
                and "gearbox_twin_msgs/msg/Energies" in t.get(f"{ns}/en", [])
                and f"{ns}/mesh_forces" in t
            )

        assert spin_until(rclpy_node, there, 15.0), _topics(rclpy_node)
        assert f"{ns}/vibration" not in _topics(rclpy_node)
    finally:
        assert node.stop(signal.SIGTERM) == 0, node.log_text()[-2000:]


def test_ros_domain_id_is_honoured(ros_venv, private_netns):
    """A node started with ROS_DOMAIN_ID=17 is seen by an rclpy node in domain 17 only."""
    import rclpy

    ns = unique_ns("domain")
    node = NodeProcess(ns, env={"ROS_DOMAIN_ID": "17"})
    contexts = []
    try:
        found = {}
        for domain in (17, 0):
            ctx = rclpy.context.Context()
            rclpy.init(context=ctx, domain_id=domain)
            contexts.append(ctx)
            peer = rclpy.create_node(f"domain_probe_{domain}", context=ctx)
            ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
            ex.add_node(peer)
            limit = 15.0 if domain == 17 else 5.0
            found[domain] = spin_until(
                peer,
                lambda: ("gearbox_twin", ns) in peer.get_node_names_and_namespaces(),
                limit,
                executor=ex,
            )
            ex.shutdown()
            peer.destroy_node()
        assert found[17], "node not visible in its domain 17"
        assert not found[0], "node leaked into domain 0"
        assert "DDS domain 17" in node.log_text()
    finally:
        for ctx in contexts:
            rclpy.shutdown(context=ctx)
        node.stop()


def test_localhost_discovery_range_is_logged_and_works(rclpy_node, ros_venv):
    ns = unique_ns("lh")
    node = NodeProcess(ns, env={"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    try:
        assert wait_for_node(rclpy_node, ns), node.log_text()[-2000:]
        assert "discovery range LOCALHOST" in node.log_text()
    finally:
        node.stop()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signals_shut_down_cleanly(rclpy_node, ros_venv, sig):
    ns = unique_ns("sig")
    node = NodeProcess(ns)
    assert wait_for_node(rclpy_node, ns), node.log_text()[-2000:]
    code = node.stop(sig, timeout=10.0)
    assert code == 0, node.log_text()[-2000:]
    assert "shutting down (SIG" in node.log_text()


def test_bad_command_line_is_refused():
    import subprocess

    from node_helpers import node_binary

    r = subprocess.run([node_binary(), "--ros-args", "--bogus"], capture_output=True, timeout=20)
    assert r.returncode != 0
    assert b"unknown ROS argument" in r.stderr
