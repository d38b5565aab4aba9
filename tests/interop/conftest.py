"""Fixtures of the ROS 2 interop tests (run them with tests/interop/run.sh).

The tests need the ROS 2 Jazzy venv made by launch_scripts/setup_ros_env.sh
(default <repo>/.venv-ros, or $GEARBOX_TWIN_VENV) and, because they open DDS, a private
network namespace with only loopback (launch_scripts/netns.sh). run.sh provides both.

* If the venv is missing, every test is skipped with a message saying how to build it.
* If the venv exists but pytest runs under another interpreter, or DDS would be opened outside
  a private network namespace, the tests fail (they never run rclpy on the host network).
"""

import os
import socket
import sys

import pytest

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
VENV = os.path.abspath(os.environ.get("GEARBOX_TWIN_VENV", os.path.join(REPO, ".venv-ros")))


def pytest_configure(config):
    # lark (used by rosidl_parser) imports the deprecated sre_parse / sre_constants modules.
    config.addinivalue_line("filterwarnings", "ignore::DeprecationWarning:lark.*")


def _in_venv():
    return os.path.realpath(sys.prefix) == os.path.realpath(VENV)


def _private_netns_problem():
    """None if only loopback is visible, else a description of what is visible."""
    # socket.if_nameindex() asks the kernel about the CURRENT network namespace;
    # /sys/class/net would show the namespace sysfs was mounted in (the host's).
    try:
        interfaces = sorted(name for _, name in socket.if_nameindex())
    except OSError as err:  # pragma: no cover
        return f"cannot list network interfaces: {err}"
    if interfaces != ["lo"]:
        return f"network interfaces {interfaces} are visible (expected only 'lo')"
    return None


@pytest.fixture(scope="session")
def ros_venv():
    """Path of the ROS venv; skips if it was not built, fails if not running inside it."""
    if not os.path.isfile(os.path.join(VENV, "bin", "python")):
        pytest.skip(
            f"ROS 2 venv missing at {VENV}: run launch_scripts/setup_ros_env.sh "
            "(tests/interop/run.sh does it first)"
        )
    if not _in_venv():
        pytest.fail(
            f"pytest runs under {sys.executable}, not the ROS venv {VENV}: "
            f"use tests/interop/run.sh (or {VENV}/bin/python -m pytest inside netns.sh)"
        )
    return VENV


@pytest.fixture(scope="session")
def msgs(ros_venv):
    """The gearbox_twin_msgs.msg module (no DDS is opened by importing it)."""
    import importlib

    return importlib.import_module("gearbox_twin_msgs.msg")


@pytest.fixture(scope="session")
def golden(ros_venv):
    """The cdr_golden module (sample contents, encoder, rclpy serialization)."""
    sys.path.insert(0, os.path.dirname(__file__))
    import cdr_golden

    return cdr_golden


@pytest.fixture(scope="session")
def private_netns():
    """Fails unless the process is in a private network namespace with only loopback."""
    problem = _private_netns_problem()
    if problem:
        pytest.fail(
            f"refusing to open DDS: {problem}. Run the tests inside a private network "
            "namespace: tests/interop/run.sh or launch_scripts/netns.sh"
        )


@pytest.fixture()
def rclpy_node(ros_venv, private_netns, request):
    """An initialised rclpy context and node (destroyed after the test)."""
    import rclpy

    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(
        "gearbox_twin_interop_" + request.node.name.replace("[", "_").replace("]", "")[:40],
        context=context,
    )
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
