"""The real-time budget guard (docs/ros_node.md "Real-time budget"), from rclpy.

A run-time parameter change that makes the engine far more expensive (`gearbox.solver.substeps`
raised to 80: 80 Kutta–Merson steps per sample instead of 1, about 80 times the compute) is
accepted, with a WARN on /rosout that names the expected real-time factor from the node's
trial run; /diagnostics then reports the node behind real time with the cause (the engine's
compute per simulated second and its solver work), while the vibration data stay continuous
(no gap in first_sample_index). Setting it back clears the configuration warning. The
thresholds asserted are far from the measured values (an expected RTF of about 0.1 at 80
steps, against 1), so the machine's speed does not decide the outcome."""

import re

import pytest

from node_helpers import Collector, diag_values, level_of, reliable_qos, spin_for, spin_until, node_rig

from test_node_params import set_param


@pytest.fixture(scope="module")
def rig(ros_venv, private_netns):
    from diagnostic_msgs.msg import DiagnosticArray
    from gearbox_twin_msgs.msg import VibrationBatch
    from rcl_interfaces.msg import Log
    from rcl_interfaces.srv import SetParameters

    def endpoints(r):
        r.set = r.node.create_client(SetParameters, f"{r.gb.fq_name}/set_parameters")
        r.rosout = Collector(r.node, Log, "/rosout", qos=reliable_qos(100))
        r.diag = Collector(r.node, DiagnosticArray, "/diagnostics", keep=50)
        r.gaps = 0
        r.next = None
        r.batches = 0

        def cb(m):
            if r.next is not None and m.first_sample_index != r.next:
                r.gaps += 1
            r.next = m.first_sample_index + m.samples_per_channel
            r.batches += 1

        r.vib = r.node.create_subscription(VibrationBatch, r.gb.topic("vibration"), cb, reliable_qos(50))

    for r in node_rig("budget", "budget_probe", endpoints):
        assert spin_until(r.node, r.set.service_is_ready, 15.0), "set_parameters not ready"
        yield r


def latest(r, suffix):
    for m in reversed(r.diag.msgs):
        vals, st = diag_values(m, suffix)
        if st is not None:
            return vals, st
    return None, None


def test_an_expensive_change_is_announced_reported_and_keeps_data_continuous(rig):
    assert spin_until(rig.node, lambda: rig.batches >= 10, 20.0), "no vibration data"
    r = set_param(rig, "gearbox.solver.substeps", 80, timeout=20.0)
    assert r.successful, r.reason

    def warned():
        return any(m.level == 30 and "expected real-time factor" in m.msg for m in rig.rosout.msgs)

    assert spin_until(rig.node, warned, 10.0), [m.msg for m in rig.rosout.msgs][-5:]
    w = next(m.msg for m in rig.rosout.msgs if "expected real-time factor" in m.msg)
    expected = float(re.search(r"expected real-time factor ([0-9.]+)", w).group(1))
    print(f"\n[budget] WARN: {w}")
    assert 0.0 < expected < 0.6, w
    assert "gearbox.solver.substeps" in w, w

    # /diagnostics: behind real time, with the cause and the measured compute per sim. second
    def behind():
        vals, st = latest(rig, ": timing")
        return st is not None and "behind real time" in st.message and "compute per simulated second" in st.message

    gaps_before = rig.gaps
    assert spin_until(rig.node, behind, 15.0), [latest(rig, ": timing")[1]]
    vals, st = latest(rig, ": timing")
    print(f"[budget] timing: {st.message}")
    assert level_of(st) == 1  # WARN
    assert float(vals["compute_s_per_sim_s"]) > 1.5, vals
    assert float(vals["rhs_per_sample"]) >= 80 * 5 * 0.99, vals  # 80 Merson steps of 5 stages
    assert vals["behind_cause"] in st.message
    cvals, cst = latest(rig, ": configuration")
    assert level_of(cst) == 1 and "expected real-time factor" in cst.message, cst.message
    assert cvals["over_budget"] == cst.message

    # data continue without a gap while behind
    n = rig.batches
    spin_for(rig.node, 3.0)
    assert rig.batches > n, "no data while behind real time"
    assert rig.gaps == gaps_before == 0

    # back to the default: the trial keeps pace, the configuration warning clears
    r = set_param(rig, "gearbox.solver.substeps", 1, timeout=20.0)
    assert r.successful, r.reason

    def cleared():
        cvals, cst = latest(rig, ": configuration")
        return cst is not None and cvals["over_budget"] == ""

    assert spin_until(rig.node, cleared, 15.0), latest(rig, ": configuration")[1].message
    assert rig.gaps == 0
