"""rclpy decodes every message the node publishes, with the types built from msg/
(gearbox_twin_msgs) and the standard Jazzy packages, and the contents are consistent:
sizes match the counts, names match the model, stamps and indices run on without gaps."""

import math

import numpy as np
import pytest

from node_helpers import Collector, NodeProcess, spin_until, unique_ns, wait_for_node


@pytest.fixture(scope="module")
def received(ros_venv, private_netns):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from gearbox_twin_msgs.msg import (
        BearingForceBatch, ConditionFeatures, Energies, FaultState, LoadSharing, MeshForceBatch,
        VibrationBatch,
    )
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    ns = unique_ns("decode")
    gb = NodeProcess(ns)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("decode_probe", context=ctx)
    cols = {
        "vibration": Collector(node, VibrationBatch, gb.topic("vibration")),
        "mesh_forces": Collector(node, MeshForceBatch, gb.topic("mesh_forces")),
        "bearing_forces": Collector(node, BearingForceBatch, gb.topic("bearing_forces")),
        "load_sharing": Collector(node, LoadSharing, gb.topic("load_sharing")),
        "energies": Collector(node, Energies, gb.topic("energies")),
        "joint_states": Collector(node, JointState, gb.topic("joint_states")),
        "diagnostics": Collector(node, DiagnosticArray, "/diagnostics"),
        "features": Collector(node, ConditionFeatures, gb.topic("features")),
        # latched: transient local, depth 1
        "fault_state": Collector(node, FaultState, gb.topic("fault_state"), qos=QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL)),
    }
    assert wait_for_node(node, ns), gb.log_text()[-2000:]
    ok = spin_until(
        node,
        lambda: all(len(c.msgs) >= (1 if k == "fault_state" else 3) for k, c in cols.items())
        and len(cols["vibration"].msgs) >= 50,
        30.0,
    )
    out = {k: c.msgs for k, c in cols.items()}
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    assert gb.stop() == 0, gb.log_text()[-3000:]
    assert ok, {k: len(v) for k, v in out.items()}
    out["_fq"] = gb.fq_name
    return out


def test_vibration_batches(received):
    msgs = received["vibration"]
    for m in msgs:
        nch = len(m.channel_names)
        assert nch >= 1 and len(m.frame_ids) == nch and len(m.units) == nch
        # accelerometers in m/s^2, tachometer pulses dimensionless (or shaft angles in rad)
        for name, unit in zip(m.channel_names, m.units):
            assert unit == ("m/s^2" if name.startswith("acc") else unit) and unit in ("m/s^2", "1", "rad"), (name, unit)
        assert len(m.data) == nch * m.samples_per_channel
        assert m.sample_rate_hz == 51200.0
        assert np.all(np.isfinite(m.data))
    gaps = [(a.first_sample_index, b.first_sample_index) for a, b in zip(msgs, msgs[1:]) if b.first_sample_index != a.first_sample_index + a.samples_per_channel]
    assert not gaps, gaps[:5]
    # Stamps advance by the batch duration; the only exception allowed is a forward jump
    # (a documented "slip": the node re-anchored its clock after falling behind).
    jumps = 0
    for a, b in zip(msgs, msgs[1:]):
        dt = (b.header.stamp.sec - a.header.stamp.sec) + (b.header.stamp.nanosec - a.header.stamp.nanosec) * 1e-9
        expected = a.samples_per_channel / a.sample_rate_hz
        if abs(dt - expected) >= 1e-6:
            assert dt > expected, f"stamp went back or stalled: {dt} s vs {expected} s"
            jumps += 1
    assert jumps <= 1, f"{jumps} clock slips in {len(msgs)} batches"


def test_mesh_force_batches(received):
    msgs = received["mesh_forces"]
    for m in msgs:
        nm = len(m.mesh_names)
        assert nm == 20  # 5 planets x (sun, ring) x (left, right)
        assert len(m.force_n) == len(m.deflection_m) == len(m.contact_state) == nm * m.samples_per_mesh
        assert np.all(np.isfinite(m.force_n))
        assert set(m.contact_state) <= {0, 1, 2}
        assert m.sample_rate_hz == pytest.approx(5120.0)
    for a, b in zip(msgs, msgs[1:]):
        assert b.first_sample_index == a.first_sample_index + a.samples_per_mesh


def test_bearing_force_batches(received):
    """Bearing loads in the batches of the mesh forces (same rate, same running index), with
    units, and the physics they carry: the moment of the planet bearings' tangential loads
    about the axis is the torque the fixed star carrier reacts, T_ring + T_sun =
    T (1 + Z_s / Z_r) (moment balance of the gear set, every planet's sun and ring force
    equal), T = 9840 N m: 13711 N m on the centre distance a = (Z_s + Z_p) m_n / (2 cos beta)
    = 158.3 mm of the default gearbox, to 1 % over the batches received (its vibration
    averages out)."""
    msgs = received["bearing_forces"]
    mesh_first = {m.first_sample_index: m.samples_per_mesh for m in received["mesh_forces"]}
    matched = 0
    for m in msgs:
        nr = len(m.row_names)
        assert nr == len(m.units) and nr >= 30
        assert len(m.load) == nr * m.samples_per_row
        assert np.all(np.isfinite(m.load))
        assert m.sample_rate_hz == pytest.approx(5120.0)
        for name, unit in zip(m.row_names, m.units):
            assert unit == ("N m" if name.endswith("_n_m") else "N"), (name, unit)
        if m.first_sample_index in mesh_first:
            assert mesh_first[m.first_sample_index] == m.samples_per_row
            matched += 1
    assert matched >= 1
    for a, b in zip(msgs, msgs[1:]):
        assert b.first_sample_index == a.first_sample_index + a.samples_per_row
    names = list(msgs[0].row_names)
    for p in range(1, 6):
        for side in ("left", "right"):
            for axis in ("radial", "tangential", "axial"):
                assert f"planet{p}_bearing_{side}_{axis}_n" in names
    assert "input_shaft_rz_n_m" in names
    cols = [i for i, n in enumerate(names) if n.endswith("_tangential_n") and "_bearing_" in n]
    assert len(cols) == 10
    load = np.concatenate([np.asarray(m.load).reshape(m.samples_per_row, len(names)) for m in msgs])
    a = (48 + 37) * 3.5e-3 / (2 * math.cos(math.radians(20.0)))
    reaction = abs(load[:, cols].sum(axis=1).mean()) * a
    assert reaction == pytest.approx(9840.0 * (1 + 48 / 122), rel=0.01), reaction


def test_load_sharing(received):
    for m in received["load_sharing"]:
        n = len(m.planet_names)
        assert n == 5
        for arr in (m.sun_left, m.sun_right, m.ring_left, m.ring_right, m.sun_left_mean, m.sun_right_mean, m.ring_left_mean, m.ring_right_mean):
            assert len(arr) == n and all(math.isfinite(x) for x in arr)
        assert m.window_s == pytest.approx(0.1)
        assert m.b_s == pytest.approx(max(m.sun_left))


def test_energies(received):
    for m in received["energies"]:
        assert len(m.body_names) == len(m.kinetic_energy_j) >= 7
        assert len(m.support_names) == len(m.support_strain_energy_j) >= 1
        assert len(m.mesh_names) == len(m.mesh_strain_energy_j) == 20
        assert all(x >= 0 and math.isfinite(x) for x in list(m.kinetic_energy_j) + list(m.support_strain_energy_j) + list(m.mesh_strain_energy_j))


def test_joint_states(received):
    for m in received["joint_states"]:
        assert "sun" in m.name and "ring" in m.name
        assert len(m.position) == len(m.velocity) == len(m.name)
        assert all(-math.pi - 1e-9 <= p <= math.pi + 1e-9 for p in m.position)
    sun = received["joint_states"][-1].name.index("sun")
    assert received["joint_states"][-1].velocity[sun] == pytest.approx(942.48, rel=0.01)


def test_diagnostics(received):
    mine = [m for m in received["diagnostics"] if any(s.hardware_id == received["_fq"] for s in m.status)]
    assert mine
    names = {s.name.rsplit(": ", 1)[1] for s in mine[-1].status}
    assert names == {"timing", "solver", "inputs", "configuration"}
    keys = {kv.key for s in mine[-1].status for kv in s.values}
    for k in ("real_time_factor", "lag_s", "overruns", "dropped_batches", "solver_failures", "input_speed_rad_s", "load_torque_n_m"):
        assert k in keys


def test_fault_state_and_features(received):
    # the default config injects no fault: the latched state lists none
    st = received["fault_state"][-1]
    assert list(st.faults) == [] and st.sim_time_s >= 0.0
    feats = received["features"]
    for m in feats:
        nch = len(m.channel_names)
        assert nch >= 1 and m.window_s > 0.0
        for arr in (m.rms, m.peak, m.crest_factor, m.kurtosis, m.sideband_energy_sun,
                    m.sideband_energy_planet, m.sideband_energy_ring):
            assert len(arr) == nch and all(math.isfinite(v) for v in arr)
        assert len(m.mesh_harmonic_amplitudes) == nch * m.mesh_harmonics
        nm = len(m.members)
        for arr in (m.fm0, m.fm4, m.residual_kurtosis):
            assert len(arr) == nch * nm and all(math.isfinite(v) for v in arr)
        assert len(m.revolutions) == nch * nm
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in feats]
    assert all(abs(b - a - feats[0].window_s) < 0.05 for a, b in zip(stamps, stamps[1:])), stamps
