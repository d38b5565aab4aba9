"""The golden CDR files the Rust test (tests/cdr_golden.rs) compares against are what rclpy
makes of the samples today: regenerate each with rclpy and compare with the committed file,
so the golden can never go stale against msg/ or the sample definitions."""

import os

import pytest

import cdr_golden

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "cdr")


@pytest.mark.parametrize("name", cdr_golden.msg_types_on_disk())
def test_committed_golden_hex_equals_rclpy_today(ros_venv, name):
    path = os.path.join(DATA, f"{name}.hex")
    assert os.path.isfile(path), (
        f"missing {path}: regenerate with "
        f"launch_scripts/netns.sh '.venv-ros/bin/python tests/interop/cdr_golden.py {name} > tests/data/cdr/{name}.hex'"
    )
    with open(path) as f:
        committed = f.read().strip()
    assert committed == cdr_golden.golden_bytes(name).hex(), (
        f"{path} is stale: regenerate it (see tests/cdr_golden.rs)"
    )
