"""Bad input never breaks the node: NaN / infinite / negative / absurd speed or torque, a
flood of input messages and a malformed parameter file each give a warning (rosout) and a
diagnostic, the node keeps its last good state, and no output carries NaN."""

import time

import numpy as np
import pytest

from node_helpers import (
    level_of,
    RATED_TORQUE_N_M,
    SPEED_9000_RPM,
    Collector,
    NodeProcess,
    diag_values,
    float64,
    reliable_qos,
    spin_for,
    spin_until,
    unique_ns,
    node_rig,
)


@pytest.fixture(scope="module")
def rig(ros_venv, private_netns):
    from diagnostic_msgs.msg import DiagnosticArray
    from gearbox_twin_msgs.msg import MeshForceBatch, VibrationBatch
    from rcl_interfaces.msg import Log

    def endpoints(r):
        r.input_publishers()
        r.vib = Collector(r.node, VibrationBatch, r.gb.topic("vibration"), keep=300)
        r.mesh = Collector(r.node, MeshForceBatch, r.gb.topic("mesh_forces"), keep=300)
        r.rosout = Collector(r.node, Log, "/rosout", qos=reliable_qos(200))
        r.diag = Collector(r.node, DiagnosticArray, "/diagnostics", keep=30)

    for r in node_rig("bad", "bad_input_probe", endpoints):
        r.wait_inputs_matched()
        yield r


def latest_inputs(r):
    for m in reversed(r.diag.msgs):
        vals, st = diag_values(m, ": inputs")
        if vals and st.hardware_id == r.gb.fq_name:
            return vals, st
    return None, None


@pytest.mark.parametrize(
    "topic,value",
    [
        ("input_speed", float("nan")),
        ("input_speed", float("inf")),
        ("input_speed", -10.0),
        ("input_speed", 1e9),
        ("load_torque", float("nan")),
        ("load_torque", float("-inf")),
        ("load_torque", -500.0),
        ("load_torque", 1e12),
    ],
)
def test_bad_value_is_rejected_with_warning_and_last_good_kept(rig, topic, value):
    good = SPEED_9000_RPM if topic == "input_speed" else RATED_TORQUE_N_M
    pub = rig.speed if topic == "input_speed" else rig.torque
    pub.publish(float64(good))
    spin_for(rig.node, 1.1)  # the warning throttle is 1 s per topic
    rig.rosout.clear()
    vals0, _ = latest_inputs(rig)
    rejected0 = int(vals0["rejected_inputs"]) if vals0 else 0
    pub.publish(float64(value))

    def warned():
        return any(m.level == 30 and "rejected" in m.msg and topic in m.msg for m in rig.rosout.msgs)

    assert spin_until(rig.node, warned, 5.0), [m.msg for m in rig.rosout.msgs]

    def counted():
        vals, st = latest_inputs(rig)
        return vals is not None and int(vals["rejected_inputs"]) > rejected0 and level_of(st) == 1

    assert spin_until(rig.node, counted, 5.0)
    vals, _ = latest_inputs(rig)
    key = "target_speed_rad_s" if topic == "input_speed" else "target_torque_n_m"
    assert abs(float(vals[key]) - good) < 1e-6 * good, vals
    # Outputs stay finite and keep flowing.
    rig.vib.clear()
    rig.mesh.clear()
    assert spin_until(rig.node, lambda: len(rig.vib.msgs) >= 10 and len(rig.mesh.msgs) >= 10, 5.0)
    for m in rig.vib.msgs:
        assert np.all(np.isfinite(m.data))
    for m in rig.mesh.msgs:
        assert np.all(np.isfinite(m.force_n)) and np.all(np.isfinite(m.deflection_m))


def test_input_flood_is_reported_and_harmless(rig):
    rig.rosout.clear()
    rig.vib.clear()
    end = time.monotonic() + 1.5
    sent = 0
    while time.monotonic() < end:
        for _ in range(50):
            rig.torque.publish(float64(RATED_TORQUE_N_M * (0.9 + 0.001 * (sent % 100))))
            sent += 1
        spin_for(rig.node, 0.01)
    rate = sent / 1.5
    assert rate > 1000, f"only {rate:.0f} msgs/s sent"

    def flood_warned():
        return any(m.level == 30 and "flood" in m.msg for m in rig.rosout.msgs)

    assert spin_until(rig.node, flood_warned, 5.0), [m.msg for m in rig.rosout.msgs][-5:]

    def flood_counted():
        vals, _ = latest_inputs(rig)
        return vals is not None and int(vals["flood_events"]) >= 1

    assert spin_until(rig.node, flood_counted, 5.0)
    # The node kept publishing without sample gaps during the flood.
    msgs = rig.vib.msgs
    assert len(msgs) > 20
    for a, b in zip(msgs, msgs[1:]):
        assert b.first_sample_index == a.first_sample_index + a.samples_per_channel

    # The flood state ends by itself once the flood is over: no further input is needed
    # (the diagnostics close the 1 s rate windows; it stuck until the next message before).
    def flood_over():
        vals, st = latest_inputs(rig)
        return st is not None and st.message != "input flood"

    assert spin_until(rig.node, flood_over, 4.0), latest_inputs(rig)
    rig.torque.publish(float64(RATED_TORQUE_N_M))
    spin_for(rig.node, 0.5)


def test_malformed_parameter_file_falls_back_with_warning(ros_venv, private_netns, rclpy_node, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from gearbox_twin_msgs.msg import VibrationBatch

    bad = tmp_path / "bad.yaml"
    bad.write_text("gearbox_twin:\n  ros__parameters:\n    publish: {vibration_batch_s: [1, 2\n")
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text(
        "gearbox_twin:\n  ros__parameters:\n    time_mode: warp\n    gearbox:\n      meshes:\n"
        "        sun_planet:\n          backlash_m: -5.0\n    unknown_thing: 3\n"
    )
    ns = unique_ns("badcfg")
    gb = NodeProcess(ns, params_file=str(bad), extra_args=["--params-file", str(wrong)])
    try:
        vib = Collector(rclpy_node, VibrationBatch, gb.topic("vibration"), keep=50)
        diag = Collector(rclpy_node, DiagnosticArray, "/diagnostics", keep=10)
        assert spin_until(rclpy_node, lambda: len(vib.msgs) >= 5, 20.0), gb.log_text()[-3000:]

        def warned_in_diag():
            for m in diag.msgs:
                vals, st = diag_values(m, ": configuration")
                if vals and st.hardware_id == gb.fq_name:
                    return level_of(st) == 1 and int(vals["startup_warnings"]) >= 4
            return False

        assert spin_until(rclpy_node, warned_in_diag, 5.0)
        log = gb.log_text()
        assert "not valid YAML" in log
        assert "time_mode" in log and "backlash" in log and "unknown_thing" in log
        # Defaults stand in for the refused entries.
        assert "time_mode realtime" in log
    finally:
        assert gb.stop() == 0
